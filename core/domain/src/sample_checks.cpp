#include "earmag/domain/sample_checks.h"

#include "earmag/domain/units.h"

#include <cmath>

namespace earmag::domain {

const char* check_mag_sample(const Eigen::Vector3d& field_ut, const SampleLimits& limits) {
  if (!field_ut.allFinite()) return "mag_not_finite";
  if (field_ut.cwiseAbs().maxCoeff() > limits.max_field_ut) return "mag_out_of_range";
  return nullptr;
}

const char* check_imu_sample(const Eigen::Vector3d& accel_mps2, const Eigen::Vector3d& gyro_radps,
                             const SampleLimits& limits) {
  if (!accel_mps2.allFinite() || !gyro_radps.allFinite()) return "imu_not_finite";
  if (accel_mps2.norm() > limits.max_accel_mps2 || gyro_radps.norm() > limits.max_gyro_radps)
    return "imu_out_of_range";
  if (accel_mps2.squaredNorm() == 0) return "imu_zero_accel";
  return nullptr;
}

double HeadingRules::min_forward_level() const { return std::cos(max_tilt_deg * kDegToRad); }

}  // namespace earmag::domain
