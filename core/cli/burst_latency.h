// Latency from a packet's publication to the outputs it caused.
//
// A bridge publishes one batch per radio packet at the time of its last
// sample (earmag bench gateway runs the simulator with no radio latency), and
// a stage turns the batch into one output per sample, all at once. Outputs of
// one key (device or user) that arrive within gap_ns of each other are one
// burst; the burst's newest sample was published when the batch was, so
// arrival - sample_time of that sample is the time from publication to the
// application, with no batching delay in it. Thread-compatible: callers lock.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace earmag::cli {

class BurstLatency {
 public:
  explicit BurstLatency(int64_t gap_ns = 2'000'000) : gap_ns_(gap_ns) {}

  void on_output(const std::string& key, int64_t sample_time_ns, int64_t arrival_ns);
  // Closes every open burst.
  void finish();
  // One latency per burst, milliseconds, in the order bursts closed.
  const std::vector<double>& latencies_ms() const { return latencies_ms_; }

 private:
  struct Burst {
    int64_t last_arrival_ns = 0;
    double best_ms = 0;
    bool open = false;
  };
  void close(Burst& b);
  int64_t gap_ns_;
  std::map<std::string, Burst> bursts_;
  std::vector<double> latencies_ms_;
};

// The p-quantile (0..1) by nearest rank; NaN for no values.
double nearest_rank(std::vector<double> values, double p);

}  // namespace earmag::cli
