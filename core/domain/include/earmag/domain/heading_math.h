// Heading and field math: calibration applied to a raw field, the
// tilt-compensated heading, the gravity estimate of the compass. Free of any
// plugin or DDS code; used by the heading stage, the fitters, the monitors,
// eval and the CLI.
//
// Frames: earbud body frame x forward, y left, z up (FLU). The accelerometer
// measures specific force, so at rest it reads +g along the body's up
// direction. Heading is clockwise from magnetic north, degrees in [0, 360).
#pragma once

#include "earmag/domain/units.h"

#include <Eigen/Core>

#include <cstdint>
#include <optional>

namespace earmag::domain {

// Hard-iron offsets (µT) and the paper's scale ratio R = S_y/S_x, applied as
// diag(1, R, 1) · (raw − offset).
struct FieldCalibration {
  Eigen::Vector3d offset_ut = Eigen::Vector3d::Zero();
  double scale_ratio = 1.0;
};
Eigen::Vector3d apply_calibration(const Eigen::Vector3d& raw_ut, const FieldCalibration& cal);

struct TiltCompensated {
  double heading_deg;      // [0, 360)
  double pitch_deg;        // nose up positive
  double roll_deg;         // right ear down positive
  double horizontal_ut;    // |field projected on the horizontal plane|
  double vertical_ut;      // field component along up (negative when it points down)
  double forward_level;    // |horizontal projection of the x axis|, 1 when level, 0 when vertical
};

// Heading of the body x axis from a calibrated field and the up direction
// (any non-zero length; the accelerometer's specific force works). Returns
// nullopt if up is zero or not finite, or if the x axis is within
// min_forward_level of vertical (heading undefined).
std::optional<TiltCompensated> tilt_compensated_heading(const Eigen::Vector3d& field_ut,
                                                        const Eigen::Vector3d& up,
                                                        double min_forward_level);

// Estimates the up direction in the body frame from the IMU: the gyro
// propagates it (a world-fixed vector seen from a rotating body turns by −ω×v),
// the accelerometer pulls it back with time constant tau whenever the
// measured specific force is close to g (not during steps or taps).
class GravityEstimator {
 public:
  struct Options {
    double time_constant_s = 0.5;
    double accel_tolerance_mps2 = 1.5;
    bool use_gyro = true;
    double max_gap_s = 0.25;  // a longer gap restarts from the accelerometer
  };
  explicit GravityEstimator(Options o) : o_(o) {}

  // accel in m/s², gyro in rad/s, t in ns (must increase; the caller checks).
  void update(const Eigen::Vector3d& accel_mps2, const Eigen::Vector3d& gyro_radps, int64_t t_ns);
  bool initialized() const { return initialized_; }
  const Eigen::Vector3d& up() const { return up_; }  // unit
  int64_t last_time_ns() const { return last_ns_; }
  // Angle between the latest accelerometer direction and the estimate, rad:
  // how much the head is accelerating, used for the heading's uncertainty.
  double accel_disagreement_rad() const { return disagreement_; }

 private:
  Options o_;
  bool initialized_ = false;
  Eigen::Vector3d up_ = Eigen::Vector3d::UnitZ();
  int64_t last_ns_ = 0;
  double disagreement_ = 0;
};

}  // namespace earmag::domain
