#include "earmag/domain/heading_math.h"

#include "earmag/domain/attitude_frames.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::domain {


Eigen::Vector3d apply_calibration(const Eigen::Vector3d& raw_ut, const FieldCalibration& cal) {
  Eigen::Vector3d m = raw_ut - cal.offset_ut;
  m.y() *= cal.scale_ratio;
  return m;
}

std::optional<TiltCompensated> tilt_compensated_heading(const Eigen::Vector3d& field_ut,
                                                        const Eigen::Vector3d& up,
                                                        double min_forward_level) {
  const double n = up.norm();
  if (!std::isfinite(n) || n < 1e-9 || !field_ut.allFinite()) return std::nullopt;
  const Eigen::Vector3d u = up / n;
  // Level frame seen from the body: forward = x projected on the horizontal
  // plane, left = up × forward (FLU again, but level).
  Eigen::Vector3d f = Eigen::Vector3d::UnitX() - u.x() * u;
  const double level = f.norm();
  if (level < min_forward_level) return std::nullopt;
  f /= level;
  const Eigen::Vector3d l = u.cross(f);
  const double vertical = field_ut.dot(u);
  const Eigen::Vector3d h = field_ut - vertical * u;
  TiltCompensated out;
  // The field's horizontal part points north; seen in the level FLU frame of a
  // body facing heading ψ it is (cos ψ, sin ψ)·|h|, so ψ = atan2(h·l, h·f).
  out.heading_deg = wrap_360(std::atan2(h.dot(l), h.dot(f)) * kRadToDeg);
  out.pitch_deg = domain::pitch_deg_of(u);
  out.roll_deg = domain::roll_deg_of(u);
  out.horizontal_ut = h.norm();
  out.vertical_ut = vertical;
  out.forward_level = level;
  return out;
}

void GravityEstimator::update(const Eigen::Vector3d& accel, const Eigen::Vector3d& gyro,
                              int64_t t_ns) {
  const double a = accel.norm();
  const bool accel_usable = a > 1e-6 && std::abs(a - kStandardGravity) <= o_.accel_tolerance_mps2;
  const double dt = initialized_ ? static_cast<double>(t_ns - last_ns_) * 1e-9 : 0.0;
  if (!initialized_ || dt > o_.max_gap_s) {
    if (a > 1e-6) {
      up_ = accel / a;
      initialized_ = true;
      disagreement_ = 0;
    }
    last_ns_ = t_ns;
    return;
  }
  if (o_.use_gyro && dt > 0) {
    // Exact rotation for the step: the world-fixed vector turns by −ω·dt.
    const double w = gyro.norm();
    if (w * dt > 1e-12) up_ = Eigen::AngleAxisd(-w * dt, gyro / w) * up_;
  }
  if (a > 1e-6) {
    const Eigen::Vector3d measured = accel / a;
    disagreement_ = std::acos(std::clamp(measured.dot(up_), -1.0, 1.0));
    if (accel_usable) {
      // Without the gyro the accelerometer is all there is: follow it faster.
      const double tau = o_.use_gyro ? o_.time_constant_s : o_.time_constant_s * 0.25;
      const double alpha = dt / (tau + dt);
      up_ = ((1.0 - alpha) * up_ + alpha * measured).normalized();
    }
  }
  last_ns_ = t_ns;
}

}  // namespace earmag::domain
