#include "attitude.h"
#include "earmag/domain/units.h"

#include <Eigen/Geometry>

#include <cmath>

namespace earmag::heading {
namespace {

using domain::kRadToDeg;
using domain::kDegToRad;

bool fresh(int64_t sample_ns, int64_t imu_ns, double max_age_s) {
  return std::abs(static_cast<double>(sample_ns - imu_ns)) * 1e-9 <= max_age_s;
}

// Body -> world (north, west, up) from the up direction in the body frame and
// the heading of the body x axis: the level forward and left axes seen from
// the body, mapped onto their world directions.
Eigen::Quaterniond from_up_and_heading(const Eigen::Vector3d& up_body, double heading_deg) {
  const Eigen::Vector3d u = up_body.normalized();
  Eigen::Vector3d f = Eigen::Vector3d::UnitX() - u.x() * u;
  if (f.norm() < 1e-6) f = Eigen::Vector3d::UnitY() - u.y() * u;  // x vertical: any level axis
  f.normalize();
  Eigen::Matrix3d body, world;
  body << f, u.cross(f), u;
  const double p = heading_deg * kDegToRad;
  world << Eigen::Vector3d(std::cos(p), -std::sin(p), 0), Eigen::Vector3d(std::sin(p), std::cos(p), 0),
      Eigen::Vector3d::UnitZ();
  return Eigen::Quaterniond(world * body.transpose()).normalized();
}

// The per-sample compass: gravity from the accelerometer and gyro, the heading
// of each sample from that sample's field alone.
class CompassAttitude final : public Attitude {
 public:
  explicit CompassAttitude(const CompassOptions& o) : o_(o), gravity_(o.gravity) {}

  void imu(int64_t t_ns, const Eigen::Vector3d& accel, const Eigen::Vector3d& gyro) override {
    gravity_.update(accel, gyro, t_ns);
  }
  bool initialized() const override { return gravity_.initialized(); }
  int64_t last_imu_ns() const override { return gravity_.last_time_ns(); }

  AttitudeSample mag(int64_t t_ns, const Eigen::Vector3d& field, double max_age_s, double min_level,
                     bool /*learn: a per-sample compass keeps nothing of the field*/) override {
    AttitudeSample s;
    s.tilt_known = gravity_.initialized() && fresh(t_ns, gravity_.last_time_ns(), max_age_s);
    if (!s.tilt_known) return s;
    s.tilt = domain::tilt_compensated_heading(field, gravity_.up(), min_level);
    if (!s.tilt) return s;
    s.converged = true;
    s.mag_heading_deg = s.tilt->heading_deg;
    // 1σ: magnetometer noise over the horizontal field, and tilt error coupling
    // the vertical field into the horizontal (δψ ≈ δtilt · |B_v| / |B_h|),
    // larger while the head accelerates.
    const double horizontal = std::max(s.tilt->horizontal_ut, 1e-3);
    const double noise = std::atan(o_.mag_noise_ut / horizontal) * kRadToDeg;
    const double tilt_rad = o_.tilt_uncertainty_deg * kDegToRad + 0.5 * gravity_.accel_disagreement_rad();
    const double tilt = std::atan(tilt_rad * std::abs(s.tilt->vertical_ut) / horizontal) * kRadToDeg /
                        std::max(s.tilt->forward_level, 0.1);
    s.sigma_deg = std::hypot(noise, tilt);
    last_heading_deg_ = s.tilt->heading_deg;
    last_sigma_deg_ = s.sigma_deg;
    have_heading_ = true;
    return s;
  }

  void calibration_changed() override {}
  void restart() override {
    gravity_ = domain::GravityEstimator(o_.gravity);
    have_heading_ = false;
  }

  AttitudeState state() const override {
    AttitudeState st;
    st.body_to_world = from_up_and_heading(gravity_.up(), have_heading_ ? last_heading_deg_ : 0.0);
    st.tilt_known = gravity_.initialized();
    st.tilt_sigma_deg = o_.tilt_uncertainty_deg + 0.5 * gravity_.accel_disagreement_rad() * kRadToDeg;
    st.heading_sigma_deg = have_heading_ ? last_sigma_deg_ : 180.0;
    st.converged = have_heading_;
    st.mag_state = 3;  // MAG_FIELD_NOT_ESTIMATED
    return st;
  }

 private:
  CompassOptions o_;
  domain::GravityEstimator gravity_;
  bool have_heading_ = false;
  double last_heading_deg_ = 0, last_sigma_deg_ = 180;
};

// earmag's orientation filter: the heading follows the gyro and is corrected
// by the magnetometer slowly, around magnetic disturbances not at all.
class FilterAttitude final : public Attitude {
 public:
  explicit FilterAttitude(const domain::OrientationFilterOptions& o) : filter_(o) {}

  void imu(int64_t t_ns, const Eigen::Vector3d& accel, const Eigen::Vector3d& gyro) override {
    if (filter_.update_imu(t_ns, gyro, accel) != domain::FilterInput::kAccepted) return;
    have_imu_ = true;
  }
  bool initialized() const override { return have_imu_; }
  int64_t last_imu_ns() const override { return filter_.last_imu_ns(); }

  AttitudeSample mag(int64_t t_ns, const Eigen::Vector3d& field, double max_age_s, double min_level,
                     bool learn) override {
    AttitudeSample s;
    // A sample the filter cannot take (older than its IMU history, or before
    // any IMU) still gets a heading from the current state when the tilt is fresh.
    if (learn) filter_.update_mag(t_ns, field);
    Eigen::Quaterniond q6;
    // Past the newest IMU sample the filter extrapolates with its rate for at
    // most max_imu_gap_s: a sample further ahead waits for no heading.
    const double ahead_s = static_cast<double>(t_ns - filter_.last_imu_ns()) * 1e-9;
    s.tilt_known = have_imu_ && filter_.tilt_initialized() && fresh(t_ns, filter_.last_imu_ns(), max_age_s) &&
                   ahead_s <= filter_.options().max_imu_gap_s && filter_.orientation_6d_at(t_ns, &q6);
    if (!s.tilt_known) return s;
    s.tilt = domain::tilt_compensated_heading(field, q6.conjugate() * Eigen::Vector3d::UnitZ(), min_level);
    if (!s.tilt) return s;
    // The magnetometer's own heading: the field seen with the tilt when it was
    // measured (stamp − latency), the heading then carried to the stamp by the
    // gyro (applied to q6 of the stamp), so that a monitor comparing it with
    // the gyro sees no lag.
    const auto lag_ns = static_cast<int64_t>(std::llround(filter_.mag_latency_s() * 1e9));
    Eigen::Quaterniond q6m = q6;
    if (lag_ns != 0 && !filter_.orientation_6d_at(t_ns - lag_ns, &q6m)) q6m = q6;
    const double offset = domain::OrientationFilter::field_heading_offset_rad(q6m, field);
    s.mag_heading_deg =
        domain::OrientationFilter::heading_of(Eigen::Quaterniond(Eigen::AngleAxisd(offset, Eigen::Vector3d::UnitZ())) * q6);
    s.tilt->heading_deg = domain::OrientationFilter::heading_of(filter_.with_heading(q6));
    s.converged = filter_.heading_initialized();
    s.sigma_deg = filter_.heading_sigma_deg();
    s.field_anomaly = field_anomaly();
    return s;
  }

  void calibration_changed() override { filter_.restart_heading(); }
  // Keep the heading when the gyro carried it better than one magnetometer
  // heading would start it (its 1 sigma within mag_heading_noise_deg): after a
  // few seconds of coasting it is, after minutes it is not.
  void field_changed() override {
    if (filter_.heading_initialized() && filter_.heading_sigma_deg() <= filter_.options().mag_heading_noise_deg)
      filter_.relearn_field();
    else
      filter_.restart_heading();
  }
  void restart() override {
    filter_.reset();
    have_imu_ = false;
  }

  AttitudeState state() const override {
    AttitudeState st;
    st.body_to_world = filter_.orientation();
    st.tilt_known = filter_.tilt_initialized();
    st.tilt_sigma_deg = filter_.tilt_sigma_deg();
    st.heading_sigma_deg = filter_.heading_sigma_deg();
    st.converged = filter_.heading_initialized();
    st.mag_state = static_cast<int>(filter_.mag_state());
    st.field_anomaly = field_anomaly();
    st.mag_latency_s = filter_.mag_latency_s();
    st.gyro_bias_radps = filter_.gyro_bias_radps();
    st.at_rest = filter_.at_rest();
    return st;
  }

 private:
  // Disturbed for longer than the filter may coast: it re-converges on a field
  // that is not the one it learned.
  bool field_anomaly() const {
    return filter_.mag_disturbed() && filter_.mag_state() == domain::MagState::kReconverging &&
           filter_.mag_ref_norm_ut() > 0;
  }

  domain::OrientationFilter filter_;
  bool have_imu_ = false;
};

}  // namespace

std::unique_ptr<Attitude> make_compass_attitude(const CompassOptions& options) {
  return std::make_unique<CompassAttitude>(options);
}

std::unique_ptr<Attitude> make_filter_attitude(const domain::OrientationFilterOptions& options) {
  return std::make_unique<FilterAttitude>(options);
}

}  // namespace earmag::heading
