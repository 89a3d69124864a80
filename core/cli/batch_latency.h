// Latency from a packet's publication to the outputs it caused.
//
// A bridge publishes one batch per radio packet at the time of its last
// sample (earmag bench gateway runs the simulator with no radio latency). The
// heading stage turns a batch into one Heading per sample in one call, all
// stamped with the same receive_time_ns (the stage's clock at that call):
// Headings of one device with equal receive_time_ns are one batch, and the
// newest sample in it is the batch's end, published when the batch was. So:
//   heading latency   arrival of the batch end's Heading − its sample time
//   stage latency     the stage's receive_time_ns − that sample time
//   fused latency     arrival of the FusedHeading for that sample time − it
// with no batching delay in any of them, and however many batches a backed-up
// queue flushes at once (each is measured on its own). Thread-compatible: the
// caller locks.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace earmag::cli {

class BatchLatency {
 public:
  void on_heading(const std::string& device, const std::string& user, int64_t sample_time_ns,
                  int64_t stage_time_ns, int64_t arrival_ns);
  void on_fused(const std::string& user, int64_t sample_time_ns, int64_t arrival_ns);
  // Closes every open batch.
  void finish();

  // Milliseconds, one per batch (fused: per batch whose end has a fused output).
  const std::vector<double>& heading_ms() const { return heading_ms_; }
  const std::vector<double>& stage_ms() const { return stage_ms_; }
  const std::vector<double>& fused_ms() const { return fused_ms_; }

 private:
  struct Batch {
    std::string user;
    int64_t stage_time_ns = 0;
    int64_t end_sample_ns = 0;
    int64_t end_arrival_ns = 0;
    bool open = false;
  };
  struct UserTimes {
    std::map<int64_t, int64_t> fused_arrival;  // fused sample time -> arrival, not yet matched
    std::map<int64_t, bool> ends_waiting;       // batch ends without their fused output yet
  };
  void close(Batch& b);
  static void forget_older(UserTimes& u, int64_t now_sample_ns);

  std::map<std::string, Batch> open_;  // by device
  std::map<std::string, UserTimes> users_;
  std::vector<double> heading_ms_, stage_ms_, fused_ms_;
};

// The p-quantile (0..1) by nearest rank; NaN for no values.
double nearest_rank(std::vector<double> values, double p);

}  // namespace earmag::cli
