#include "window_gravity.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::reference_checks {
namespace {

Eigen::Vector3d gyro(const ImuPoint& p) { return {p.gx_radps, p.gy_radps, p.gz_radps}; }
Eigen::Vector3d accel(const ImuPoint& p) { return {p.ax_mps2, p.ay_mps2, p.az_mps2}; }

// Rotation by the vector theta (axis · angle, rad).
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& theta) {
  const double a = theta.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, theta / a).toRotationMatrix();
}

}  // namespace

WindowGravity window_gravity(const SampleRing<ImuPoint>& imu, int64_t center_ns, double half_window_s,
                             double max_gap_s) {
  WindowGravity g;
  const auto& s = imu.samples();
  if (s.empty()) return g;
  const auto half = static_cast<int64_t>(half_window_s * 1e9);
  const auto max_gap = static_cast<int64_t>(max_gap_s * 1e9);
  // The sample nearest the centre is the frame everything is carried into.
  auto it = std::lower_bound(s.begin(), s.end(), center_ns,
                             [](const ImuPoint& p, int64_t t) { return p.time_ns < t; });
  if (it == s.end() || (it != s.begin() && center_ns - (it - 1)->time_ns < it->time_ns - center_ns)) --it;
  const size_t c = static_cast<size_t>(it - s.begin());
  // The centre's frame must be the reference's own: not across a gap from it.
  if (std::llabs(s[c].time_ns - center_ns) > std::min(half, max_gap)) return g;

  Eigen::Vector3d sum = accel(s[c]);
  uint32_t n = 1;
  int64_t first_ns = s[c].time_ns, last_ns = s[c].time_ns;
  // Forward: C_{i+1} = C_i · exp(ω dt), ω the mean rate over the step.
  Eigen::Matrix3d to_center = Eigen::Matrix3d::Identity();
  for (size_t i = c; i + 1 < s.size(); ++i) {
    const int64_t dt_ns = s[i + 1].time_ns - s[i].time_ns;
    if (dt_ns > max_gap || s[i + 1].time_ns - center_ns > half) break;
    const double dt = static_cast<double>(dt_ns) * 1e-9;
    to_center = to_center * exp_so3(0.5 * (gyro(s[i]) + gyro(s[i + 1])) * dt);
    sum += to_center * accel(s[i + 1]);
    ++n;
    last_ns = s[i + 1].time_ns;
  }
  // Backward: C_{i-1} = C_i · exp(−ω dt).
  to_center.setIdentity();
  for (size_t i = c; i > 0; --i) {
    const int64_t dt_ns = s[i].time_ns - s[i - 1].time_ns;
    if (dt_ns > max_gap || center_ns - s[i - 1].time_ns > half) break;
    const double dt = static_cast<double>(dt_ns) * 1e-9;
    to_center = to_center * exp_so3(-0.5 * (gyro(s[i]) + gyro(s[i - 1])) * dt);
    sum += to_center * accel(s[i - 1]);
    ++n;
    first_ns = s[i - 1].time_ns;
  }
  const Eigen::Vector3d mean = sum / static_cast<double>(n);
  for (int k = 0; k < 3; ++k) g.up_mps2[k] = mean[k];
  g.samples = n;
  g.span_s = static_cast<double>(last_ns - first_ns) * 1e-9;
  return g;
}

}  // namespace earmag::reference_checks
