// Raw samples as every consumer takes them: one sanitizer per sensor, each
// refusal a counter name (the stage passes it to ctx.reject), and the rules
// for when a sample may be headed at all.
//
// The heading stage applies these to every sample; `earmag eval`'s baselines
// apply the same ones, so a baseline is computed on exactly what the stage
// would have headed. The defaults are the heading plugin's parameter defaults.
#pragma once

#include <Eigen/Core>

namespace earmag::domain {

struct SampleLimits {
  double max_field_ut = 1000.0;   // a component beyond this is not a sensor reading
  double max_accel_mps2 = 160.0;  // 16 g: the usual accelerometer range
  double max_gyro_radps = 35.0;   // 2000 °/s
};

// nullptr when usable, else "mag_not_finite" or "mag_out_of_range".
const char* check_mag_sample(const Eigen::Vector3d& field_ut, const SampleLimits& limits);
// nullptr when usable, else "imu_not_finite", "imu_out_of_range" or
// "imu_zero_accel" (a sensor reporting nothing, not a free fall).
const char* check_imu_sample(const Eigen::Vector3d& accel_mps2, const Eigen::Vector3d& gyro_radps,
                             const SampleLimits& limits);

// When a heading is defined at all.
struct HeadingRules {
  double max_gravity_age_s = 0.5;  // an IMU sample at most this far from the magnetometer sample
  double max_tilt_deg = 75.0;      // x axis beyond this from level: heading undefined
  // |horizontal projection of the x axis| below which the heading is undefined.
  double min_forward_level() const;
};

}  // namespace earmag::domain
