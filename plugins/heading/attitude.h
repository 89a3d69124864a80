// What a heading is made from: one earbud's attitude, by either of the two
// estimators the heading slot offers.
//
// Why two: the `heading` plugin runs earmag's orientation filter
// (earmag/domain/orientation_filter.h: gyro strapdown, tilt from the
// accelerometer, heading from the magnetometer with disturbance coasting and
// an online magnetometer latency); `compass_heading` keeps the per-sample
// tilt-compensated compass as the baseline it is measured against (issue 11).
// Both share the heading stage's input checks and validity rules
// (heading_stage.h); only the attitude differs, so it sits behind this
// interface and the stage holds one per device.
//
// How: the stage feeds every accepted IMU sample (time increasing, checked by
// the stage) to imu(), and every accepted magnetometer sample, already
// calibrated, to mag(), which says what the estimator knows at that sample's
// time. calibration_changed() tells the estimator that the calibration moved
// the field (the filter then learns the new field instead of coasting through
// it as a disturbance); field_changed() that the corrected field may have
// stepped while the heading did not (the filter keeps a heading the gyro
// carried well and learns only the field). restart() forgets everything (a
// clock reset).
//
// Units: ns, µT, m/s², rad/s, degrees. Body frame FLU.
#pragma once

#include "earmag/domain/orientation_filter.h"
#include "earmag/domain/heading_math.h"

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <optional>

namespace earmag::heading {

// The estimator's view of one magnetometer sample.
struct AttitudeSample {
  bool tilt_known = false;   // gravity known and no older than max_gravity_age_s
  bool converged = false;    // heading settled (always true for the compass)
  // The calibrated field tilt-compensated with the estimator's tilt at the
  // sample (pitch, roll, the field's horizontal and vertical parts);
  // heading_deg replaced by the estimator's heading. nullopt: the x axis is
  // too close to vertical for a heading.
  std::optional<domain::TiltCompensated> tilt;
  double mag_heading_deg = 0;  // the magnetometer's own heading (no gyro), [0, 360)
  double sigma_deg = 180;      // the estimator's 1σ, calibration error excluded
  bool field_anomaly = false;  // disturbed for longer than the estimator may coast through it
};

// The attitude at the newest IMU sample, for the orientation topic.
struct AttitudeState {
  Eigen::Quaterniond body_to_world = Eigen::Quaterniond::Identity();  // north, west, up
  bool tilt_known = false;
  double tilt_sigma_deg = 180;
  double heading_sigma_deg = 180;  // calibration error excluded
  bool converged = false;
  bool field_anomaly = false;      // as AttitudeSample::field_anomaly
  int mag_state = 3;               // msg::MagFieldState
  double mag_latency_s = 0;
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  bool at_rest = false;
};

struct CompassOptions {
  domain::GravityEstimator::Options gravity;
  double mag_noise_ut = 0.4;           // 1σ white noise of the magnetometer
  double tilt_uncertainty_deg = 1.0;   // 1σ of the gravity estimate when still
};

class Attitude {
 public:
  virtual ~Attitude() = default;
  virtual void imu(int64_t t_ns, const Eigen::Vector3d& accel_mps2, const Eigen::Vector3d& gyro_radps) = 0;
  virtual bool initialized() const = 0;  // an IMU sample was taken
  virtual int64_t last_imu_ns() const = 0;
  // max_gravity_age_s and min_forward_level: the stage's rules for a usable tilt.
  // learn false: the field is known to be wrong (the drift monitor holds the
  // calibration INVALID): the estimator reports from it but learns nothing from
  // it, so the heading coasts on the gyro instead of following it.
  virtual AttitudeSample mag(int64_t t_ns, const Eigen::Vector3d& field_ut, double max_gravity_age_s,
                             double min_forward_level, bool learn = true) = 0;
  virtual void calibration_changed() = 0;
  // The corrected field may have stepped but the heading did not (an interference
  // model applied, an INVALID verdict lifted): keep a heading the gyro carried
  // well, learn the field anew.
  virtual void field_changed() { calibration_changed(); }
  virtual void restart() = 0;
  virtual AttitudeState state() const = 0;
};

std::unique_ptr<Attitude> make_compass_attitude(const CompassOptions& options);
std::unique_ptr<Attitude> make_filter_attitude(const domain::OrientationFilterOptions& options);

}  // namespace earmag::heading
