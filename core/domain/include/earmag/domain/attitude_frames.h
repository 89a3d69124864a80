// Reading an attitude a heading stage published (topic orientation: a unit
// quaternion body -> world, x north, y west, z up): one definition of what is
// a usable quaternion and of the body's up direction, for every stage that
// takes its tilt from it (reference_checks, drift_monitor) and for the stage
// that writes it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::domain {

enum class QuaternionCheck { kUnit, kNotFinite, kNotUnit };

// A quaternion off unit length by more than 1 % is not a rotation someone meant
// (float rounding of a published one stays far below).
inline QuaternionCheck check_unit_quaternion(double w, double x, double y, double z) {
  if (!std::isfinite(w) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
    return QuaternionCheck::kNotFinite;
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  return std::abs(n - 1.0) > 1e-2 ? QuaternionCheck::kNotUnit : QuaternionCheck::kUnit;
}

// World up seen from the body (unit): the inverse rotation of (0, 0, 1).
inline Eigen::Vector3d up_in_body(const Eigen::Quaterniond& body_to_world) {
  return body_to_world.normalized().conjugate() * Eigen::Vector3d::UnitZ();
}

// Pitch (nose up positive) and roll (right ear down positive) of a body whose
// up direction is `up` (unit), degrees: the heading stage's convention.
inline double pitch_deg_of(const Eigen::Vector3d& up) {
  return std::asin(std::clamp(up.x(), -1.0, 1.0)) * 180.0 / M_PI;
}
inline double roll_deg_of(const Eigen::Vector3d& up) { return std::atan2(up.y(), up.z()) * 180.0 / M_PI; }

}  // namespace earmag::domain
