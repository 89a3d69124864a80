// The picture behind docs/simulation.md: one bud's raw and true heading, its
// raw magnetometer y axis with radio activity shaded, and the rolling error
// of the uncalibrated and oracle headings (the paper's Fig. 2, 8 and 10).
#pragma once

#include "sim/simulator.h"
#include "util/result.h"

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace earmag::cli {

class SimPlot {
 public:
  // Plots device (e.g. "u0/left") over the first window_s seconds.
  SimPlot(std::string device, double window_s) : device_(std::move(device)), window_s_(window_s) {}
  void observe(const sim::OutMessage& m);
  Status write(const std::string& path, const std::string& title) const;

 private:
  struct Truth {
    double heading_deg, qw, qx, qy, qz;
    double offset[3], scale[3];
  };
  std::string device_;
  double window_s_;
  int64_t t0_ = -1;
  bool have_truth_ = false;
  Truth truth_{};
  uint64_t mag_count_ = 0;
  std::vector<double> t_, true_, uncal_, oracle_, raw_y_;
  std::vector<std::pair<double, double>> radio_;
  double radio_since_ = -1;
};

}  // namespace earmag::cli
