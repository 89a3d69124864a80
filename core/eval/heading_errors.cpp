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

void TruthSeries::add(int64_t t_ns, double heading_deg, bool scored) {
  if (!std::isfinite(heading_deg)) return;
  if (!points_.empty() && t_ns <= points_.back().t_ns) return;
  points_.push_back(Point{t_ns, heading_deg, scored});
}

std::optional<double> TruthSeries::at(int64_t t_ns) const {
  const auto m = match(t_ns);
  if (!m) return std::nullopt;
  return m->heading_deg;
}

std::optional<TruthMatch> TruthSeries::match(int64_t t_ns) const {
  auto it = std::lower_bound(points_.begin(), points_.end(), t_ns,
                             [](const Point& p, int64_t t) { return p.t_ns < t; });
  if (it != points_.end() && it->t_ns == t_ns) return TruthMatch{it->heading_deg, it->scored};
  if (it == points_.begin() || it == points_.end()) return std::nullopt;
  const Point& b = *it;
  const Point& a = *(it - 1);
  if (b.t_ns - a.t_ns > max_gap_ns_) return std::nullopt;
  const double f = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  double h = a.heading_deg + f * wrap180(b.heading_deg - a.heading_deg);  // the short way round
  h = std::fmod(h, 360.0);
  if (h < 0) h += 360.0;
  if (h >= 360.0) h = 0.0;  // a tiny negative plus 360 can round up to 360
  return TruthMatch{h, a.scored && b.scored};
}

void TruthSeries::forget_before(int64_t t_ns) {
  auto it = std::lower_bound(points_.begin(), points_.end(), t_ns,
                             [](const Point& p, int64_t t) { return p.t_ns < t; });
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
  // Nearest rank: the smallest error at least 95 % of the samples do not exceed
  // (rank ceil(0.95 n), counted in integers so 0.95 · n cannot round up a rank).
  const size_t k = (95 * v.size() + 99) / 100 - 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  s.p95_deg = v[k];
  s.max_deg = *std::max_element(v.begin(), v.end());
  return s;
}

}  // namespace earmag::eval
