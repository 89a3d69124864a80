#include "earbud_window.h"
#include "earmag/domain/units.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace earmag::reference_checks {
namespace {

using domain::kRadToDeg;
// Pairwise distances grow with the square of the points; beyond this many
// smoothed points, every k-th is used (the smoothing already averages over
// the ones skipped).
constexpr size_t kMaxChangePoints = 256;

template <typename P>
std::pair<typename std::deque<P>::const_iterator, typename std::deque<P>::const_iterator> in_window(
    const std::deque<P>& d, int64_t start_ns, int64_t end_ns) {
  auto first = std::lower_bound(d.begin(), d.end(), start_ns, [](const P& p, int64_t t) { return p.time_ns < t; });
  auto last = std::upper_bound(first, d.end(), end_ns, [](int64_t t, const P& p) { return t < p.time_ns; });
  return {first, last};
}

struct Vec {
  double x, y, z;
};

double dist(const Vec& a, const Vec& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

}  // namespace

namespace {

// The window's field smoothed by a boxcar over [t - s/2, t + s/2), within the
// window, by a sliding sum (the samples are in time order). Points whose
// boxcar would reach past the window's samples average a partial period of
// any tone and look like motion, so only fully covered points are kept (all
// points when the window is shorter than the boxcar).
std::vector<Vec> smoothed_field(const std::vector<MagPoint>& m, double smoothing_s) {
  const auto half = static_cast<int64_t>(smoothing_s * 0.5e9);
  std::vector<Vec> smooth, inner;
  smooth.reserve(m.size());
  size_t lo = 0, hi = 0;
  Vec sum{0, 0, 0};
  for (size_t i = 0; i < m.size(); ++i) {
    while (hi < m.size() && m[hi].time_ns < m[i].time_ns + std::max<int64_t>(half, 1)) {
      sum.x += m[hi].x_ut;
      sum.y += m[hi].y_ut;
      sum.z += m[hi].z_ut;
      ++hi;
    }
    while (m[lo].time_ns < m[i].time_ns - half) {
      sum.x -= m[lo].x_ut;
      sum.y -= m[lo].y_ut;
      sum.z -= m[lo].z_ut;
      ++lo;
    }
    const double k = static_cast<double>(hi - lo);
    smooth.push_back({sum.x / k, sum.y / k, sum.z / k});
    if (m[i].time_ns - half >= m.front().time_ns && m[i].time_ns + half <= m.back().time_ns)
      inner.push_back(smooth.back());
  }
  if (!inner.empty()) smooth.swap(inner);
  return smooth;
}

// The magnetometer's part: count, mean, spread, radio, and how far the
// smoothed field moved (and the heading change that explains it).
void summarize_field(const std::vector<MagPoint>& m, double smoothing_s, double horizontal_ut, WindowSummary& w) {
  for (const MagPoint& p : m) {
    w.mean_field_ut[0] += p.x_ut;
    w.mean_field_ut[1] += p.y_ut;
    w.mean_field_ut[2] += p.z_ut;
    w.radio_active = w.radio_active || p.radio;
  }
  const double n = static_cast<double>(m.size());
  for (double& v : w.mean_field_ut) v /= n;
  double ss = 0;
  const Vec mean{w.mean_field_ut[0], w.mean_field_ut[1], w.mean_field_ut[2]};
  for (const MagPoint& p : m) {
    const double d = dist(Vec{p.x_ut, p.y_ut, p.z_ut}, mean);
    ss += d * d;
  }
  w.field_spread_ut = std::sqrt(ss / n);
  const std::vector<Vec> smooth = smoothed_field(m, smoothing_s);
  const size_t stride = (smooth.size() + kMaxChangePoints - 1) / kMaxChangePoints;
  for (size_t i = 0; i < smooth.size(); i += stride)
    for (size_t j = i + stride; j < smooth.size(); j += stride)
      w.field_change_ut = std::max(w.field_change_ut, dist(smooth[i], smooth[j]));
  if (horizontal_ut > 0) {
    w.mag_heading_change_deg = 2.0 * std::asin(std::min(1.0, w.field_change_ut / (2.0 * horizontal_ut))) * kRadToDeg;
  } else {
    // No horizontal field (at a magnetic pole) means no heading at all.
    w.mag_heading_change_deg = w.field_change_ut > 0 ? 180.0 : 0.0;
  }
}

}  // namespace

WindowSummary summarize(const SampleRing<MagPoint>& mag, const SampleRing<ImuPoint>& imu, int64_t start_ns,
                        int64_t end_ns, double smoothing_s, double horizontal_ut) {
  WindowSummary w;
  const auto [mf, ml] = in_window(mag.samples(), start_ns, end_ns);
  const std::vector<MagPoint> m(mf, ml);
  w.mag_count = static_cast<uint32_t>(m.size());
  if (!m.empty()) summarize_field(m, smoothing_s, horizontal_ut, w);
  const auto [imf, iml] = in_window(imu.samples(), start_ns, end_ns);
  for (auto it = imf; it != iml; ++it) {
    w.mean_accel_mps2[0] += it->ax_mps2;
    w.mean_accel_mps2[1] += it->ay_mps2;
    w.mean_accel_mps2[2] += it->az_mps2;
    w.max_gyro_radps = std::max<double>(w.max_gyro_radps, it->gyro_radps);
    ++w.imu_count;
  }
  if (w.imu_count > 0)
    for (double& v : w.mean_accel_mps2) v /= static_cast<double>(w.imu_count);
  return w;
}

}  // namespace earmag::reference_checks
