#include "cli/batch_latency.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earmag::cli {
namespace {
constexpr double kMs = 1e-6;
// Matches are looked for within this much sample time; older entries go.
constexpr int64_t kMatchWindowNs = 5'000'000'000;
}  // namespace

void BatchLatency::forget_older(UserTimes& u, int64_t now_sample_ns) {
  const int64_t horizon = now_sample_ns - kMatchWindowNs;
  u.fused_arrival.erase(u.fused_arrival.begin(), u.fused_arrival.lower_bound(horizon));
  u.ends_waiting.erase(u.ends_waiting.begin(), u.ends_waiting.lower_bound(horizon));
}

void BatchLatency::close(Batch& b) {
  if (!b.open) return;
  b.open = false;
  heading_ms_.push_back(static_cast<double>(b.end_arrival_ns - b.end_sample_ns) * kMs);
  stage_ms_.push_back(static_cast<double>(b.stage_time_ns - b.end_sample_ns) * kMs);
  UserTimes& u = users_[b.user];
  auto f = u.fused_arrival.find(b.end_sample_ns);
  if (f != u.fused_arrival.end()) {
    fused_ms_.push_back(static_cast<double>(f->second - b.end_sample_ns) * kMs);
    u.fused_arrival.erase(f);
  } else {
    u.ends_waiting[b.end_sample_ns] = true;
  }
  forget_older(u, b.end_sample_ns);
}

void BatchLatency::on_heading(const std::string& device, const std::string& user, int64_t sample_time_ns,
                              int64_t stage_time_ns, int64_t arrival_ns) {
  Batch& b = open_[device];
  if (b.open && b.stage_time_ns != stage_time_ns) close(b);
  if (!b.open) {
    b = Batch{user, stage_time_ns, sample_time_ns, arrival_ns, true};
    return;
  }
  if (sample_time_ns > b.end_sample_ns) {
    b.end_sample_ns = sample_time_ns;
    b.end_arrival_ns = arrival_ns;
  }
}

void BatchLatency::on_fused(const std::string& user, int64_t sample_time_ns, int64_t arrival_ns) {
  UserTimes& u = users_[user];
  auto w = u.ends_waiting.find(sample_time_ns);
  if (w != u.ends_waiting.end()) {
    fused_ms_.push_back(static_cast<double>(arrival_ns - sample_time_ns) * kMs);
    u.ends_waiting.erase(w);
    return;
  }
  u.fused_arrival.emplace(sample_time_ns, arrival_ns);
  forget_older(u, sample_time_ns);
}

void BatchLatency::finish() {
  for (auto& [device, b] : open_) close(b);
}

double nearest_rank(std::vector<double> values, double p) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const auto rank = static_cast<size_t>(std::ceil(p * static_cast<double>(values.size())));
  return values[std::clamp<size_t>(rank, 1, values.size()) - 1];
}

}  // namespace earmag::cli
