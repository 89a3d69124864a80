// The template's stage logic: a smoothed heading per device.
//
// Why a stage like this: an app that turns a heading into audio (spatial
// sound, a guide's voice from a direction) wants it free of the sample-to-sample
// jitter a 9D filter still leaves, without a lag it cannot bound. This stage is
// a first-order low-pass of the heading's unit vector on the circle (so 359°
// and 1° average to 0°, not 180°), time constant tau: after a step it covers
// 63 % in tau; a sample more than max_gap_s after the previous one, an invalid
// heading, or a new calibration restarts it.
//
// Units: degrees, seconds; times are UNIX ns (Heading.sample_time_ns).
// Bad input is refused with a counter name and never reaches the filter.
#pragma once

#include "earmag/messages.hpp"

#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace smoother {

struct Options {
  double time_constant_s = 0.5;  // > 0
  double max_gap_s = 2.0;        // > 0
  int max_devices = 1024;        // a bound on state: devices beyond it are refused
};

class HeadingSmoother {
 public:
  explicit HeadingSmoother(const Options& o) : opt_(o) {}

  // The smoothed heading for h, or nullopt with *reject set to why h is
  // refused ("non_finite_heading", "time_backwards", "bad_device_id", "too_many_devices").
  // An invalid h passes through (invalid) and restarts its device's filter.
  std::optional<earmag::msg::Heading> update(const earmag::msg::Heading& h, const char** reject);

  size_t devices() const { return state_.size(); }

 private:
  struct State {
    double c = 1, s = 0;  // the filtered unit vector of the heading
    int64_t t_ns = 0;
    uint32_t calibration_version = 0;
    bool running = false;
  };
  Options opt_;
  std::map<std::string, State> state_;
};

}  // namespace smoother
