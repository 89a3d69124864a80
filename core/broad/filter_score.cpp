#include "broad/filter_score.h"

#include "broad/frames.h"
#include "sim/frames.h"

#include <algorithm>
#include <cmath>

namespace earmag::broad {
namespace {

bool scored(const TrialRow& r) {
  return r.moving && r.has_truth && std::fabs(x_elevation_deg(r.q_truth)) <= 45.0;
}

}  // namespace

FilterScore score_orientation_filter(const Trial& trial, const domain::OrientationFilterOptions& options,
                                     const FeedOptions& feed) {
  domain::OrientationFilter f(options);
  FilterScore s;
  double se = 0, sum = 0, tilt_se = 0;
  size_t within = 0;
  const auto rows = static_cast<long>(trial.rows.size());
  const long imu_every = std::max(1, feed.imu_every), mag_every = std::max(1, feed.mag_every);
  for (long i = 0; i < rows; ++i) {
    const TrialRow& r = trial.rows[static_cast<size_t>(i)];
    const auto t_ns = static_cast<int64_t>(std::llround(r.t_s * 1e9));
    if (i % imu_every != 0) continue;  // scored where the IMU is fed
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
    for (long q = std::max(0L, i + 1 - imu_every); q <= i; ++q) gyro += trial.rows[static_cast<size_t>(q)].gyr_radps;
    f.update_imu(t_ns, gyro / static_cast<double>(std::min(imu_every, i + 1)), r.acc_mps2);
    const long j = std::clamp(i + feed.mag_shift, 0L, rows - 1);
    if (i % mag_every == 0) f.update_mag(t_ns, trial.rows[static_cast<size_t>(j)].mag_ut);
    if (!scored(r)) continue;
    // The filter's world is north-west-up; the x axis' heading is the same in either frame.
    const double e = sim::wrap180(f.heading_deg() - heading_deg(r.q_truth));
    se += e * e;
    sum += e;
    within += std::fabs(e) <= 3.0 * f.heading_sigma_deg();
    const Eigen::Vector3d up_est = f.orientation().conjugate() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d up_true = up_in_sensor(r.q_truth);
    const double te = std::atan2(up_est.cross(up_true).norm(), up_est.dot(up_true)) * kDegPerRad;
    tilt_se += te * te;
    ++s.scored;
  }
  if (s.scored > 0) {
    const double n = static_cast<double>(s.scored);
    s.rmse_deg = std::sqrt(se / n);
    s.mean_deg = sum / n;
    s.within_3sigma = static_cast<double>(within) / n;
    s.tilt_rmse_deg = std::sqrt(tilt_se / n);
  }
  s.latency_ms = f.mag_latency_s() * 1e3;
  return s;
}

}  // namespace earmag::broad
