#include "cli/burst_latency.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earmag::cli {

void BurstLatency::close(Burst& b) {
  if (b.open) latencies_ms_.push_back(b.best_ms);
  b.open = false;
}

void BurstLatency::on_output(const std::string& key, int64_t sample_time_ns, int64_t arrival_ns) {
  Burst& b = bursts_[key];
  if (b.open && arrival_ns - b.last_arrival_ns > gap_ns_) close(b);
  const double ms = static_cast<double>(arrival_ns - sample_time_ns) * 1e-6;
  b.best_ms = b.open ? std::min(b.best_ms, ms) : ms;
  b.open = true;
  b.last_arrival_ns = arrival_ns;
}

void BurstLatency::finish() {
  for (auto& [key, b] : bursts_) close(b);
}

double nearest_rank(std::vector<double> values, double p) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const auto rank = static_cast<size_t>(std::ceil(p * static_cast<double>(values.size())));
  return values[std::clamp<size_t>(rank, 1, values.size()) - 1];
}

}  // namespace earmag::cli
