#include "eval/heading_errors.h"

#include <algorithm>
#include <cmath>

namespace earmag::eval {
namespace {

double wrap180(double d) {
  d = std::fmod(d, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

constexpr double kSilentErrorDeg = 10.0;  // evaluation protocol: "silent error"

}  // namespace

void TruthSeries::add(int64_t t_ns, double heading_deg) {
  if (!std::isfinite(heading_deg)) return;
  if (!points_.empty() && t_ns <= points_.back().first) return;
  points_.emplace_back(t_ns, heading_deg);
}

std::optional<double> TruthSeries::at(int64_t t_ns) const {
  auto it = std::lower_bound(points_.begin(), points_.end(), t_ns,
                             [](const auto& p, int64_t t) { return p.first < t; });
  if (it != points_.end() && it->first == t_ns) return it->second;
  if (it == points_.begin() || it == points_.end()) return std::nullopt;
  const auto& b = *it;
  const auto& a = *(it - 1);
  if (b.first - a.first > max_gap_ns_) return std::nullopt;
  const double f = static_cast<double>(t_ns - a.first) / static_cast<double>(b.first - a.first);
  double h = a.second + f * wrap180(b.second - a.second);  // the short way round
  h = std::fmod(h, 360.0);
  return h < 0 ? h + 360.0 : h;
}

void TruthSeries::forget_before(int64_t t_ns) {
  auto it = std::lower_bound(points_.begin(), points_.end(), t_ns,
                             [](const auto& p, int64_t t) { return p.first < t; });
  if (it != points_.begin()) --it;  // keep one point before, for interpolation
  points_.erase(points_.begin(), it);
}

void ErrorAccumulator::add(int64_t t_ns, double error_deg, bool valid) {
  if (!start_ns_ || t_ns < *start_ns_ || !std::isfinite(error_deg)) return;
  const double e = std::abs(wrap180(error_deg));
  ++samples_;
  if (valid) {
    abs_valid_.push_back(e);
    if (e > kSilentErrorDeg) ++silent_;
  }
}

ErrorSummary ErrorAccumulator::summary() const {
  ErrorSummary s;
  s.samples = samples_;
  s.valid = abs_valid_.size();
  if (samples_ > 0) s.silent_error_fraction = static_cast<double>(silent_) / static_cast<double>(samples_);
  if (abs_valid_.empty()) return s;
  std::vector<double> v = abs_valid_;
  double sum = 0, sq = 0;
  for (double e : v) {
    sum += e;
    sq += e * e;
  }
  s.mean_abs_deg = sum / static_cast<double>(v.size());
  s.rmse_deg = std::sqrt(sq / static_cast<double>(v.size()));
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  s.p95_deg = v[k];
  s.max_deg = *std::max_element(v.begin(), v.end());
  return s;
}

}  // namespace earmag::eval
