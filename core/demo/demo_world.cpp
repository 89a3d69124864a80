#include "demo/demo_world.h"

#include <Eigen/Geometry>

#include <cmath>

namespace earmag::demo {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kG = 9.80665;
// Noise levels of a consumer magnetometer and IMU (LIS3MDL-class: ~0.3 µT rms
// at 80 Hz; LSM6DS-class: ~0.002 rad/s and ~0.02 m/s² rms).
constexpr double kMagNoiseUt = 0.3;
constexpr double kGyroNoise = 0.002;
constexpr double kAccelNoise = 0.02;

Eigen::Matrix3d rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

double wrap(double deg) {
  double w = std::fmod(deg, 360.0);
  return w < 0 ? w + 360.0 : w;
}

double heading_of(const Eigen::Matrix3d& body_to_world) {
  const Eigen::Vector3d x = body_to_world.col(0);
  return wrap(std::atan2(-x.y(), x.x()) / kDeg);  // east is -y in a north-west-up frame
}

}  // namespace

DemoWorld::DemoWorld(std::string user, double horizontal_ut, double vertical_ut, uint64_t seed)
    : user_(std::move(user)), field_world_ut_(horizontal_ut, 0.0, vertical_ut), rng_(seed) {
  // Mountings: each bud sits a little rolled outwards and turned, as in an ear.
  buds_[0] = DemoBud{user_ + "/left", rz(5 * kDeg) * rx(-10 * kDeg), {32.0, -18.0, 25.0}, 0.97};
  buds_[1] = DemoBud{user_ + "/right", rz(-4 * kDeg) * rx(12 * kDeg) * ry(3 * kDeg),
                     {-21.0, 27.0, -15.0}, 1.03};
}

Eigen::Matrix3d DemoWorld::head_rotation(double t) const {
  // Slow large yaw swings with a faster small oscillation (looking around),
  // head dips (pitch) and a little roll.
  const double yaw = 30 + 70 * std::sin(2 * M_PI * t / 16.0) + 8 * std::sin(2 * M_PI * t / 2.7);
  const double pitch_up = -5 + 12 * std::sin(2 * M_PI * t / 9.0);
  const double roll_right = 6 * std::sin(2 * M_PI * t / 11.0);
  return rz(-yaw * kDeg) * ry(-pitch_up * kDeg) * rx(roll_right * kDeg);
}

Eigen::Matrix3d DemoWorld::bud_rotation(int bud, double t) const {
  return head_rotation(t) * buds_[static_cast<size_t>(bud)].mount;
}

double DemoWorld::true_heading_deg(int bud, double t) const { return heading_of(bud_rotation(bud, t)); }
double DemoWorld::head_heading_deg(double t) const { return heading_of(head_rotation(t)); }

msg::MagSample DemoWorld::mag_sample(int bud, double t, int64_t stamp_ns) {
  const DemoBud& b = buds_[static_cast<size_t>(bud)];
  const Eigen::Vector3d body = bud_rotation(bud, t).transpose() * field_world_ut_;
  const Eigen::Vector3d raw(body.x() + b.offset_ut.x() + kMagNoiseUt * unit_(rng_),
                            b.gain_y * body.y() + b.offset_ut.y() + kMagNoiseUt * unit_(rng_),
                            body.z() + b.offset_ut.z() + kMagNoiseUt * unit_(rng_));
  msg::MagSample s;
  s.sample_time_ns(stamp_ns);
  s.x_ut(static_cast<float>(raw.x()));
  s.y_ut(static_cast<float>(raw.y()));
  s.z_ut(static_cast<float>(raw.z()));
  return s;
}

msg::ImuSample DemoWorld::imu_sample(int bud, double t, int64_t stamp_ns) {
  const Eigen::Matrix3d r = bud_rotation(bud, t);
  const Eigen::Vector3d accel = r.transpose() * Eigen::Vector3d(0, 0, kG);  // specific force at rest
  // Body rate from the trajectory: R(t)^T dR/dt = [ω]x, by central differences.
  const double h = 1e-4;
  const Eigen::Matrix3d omega = r.transpose() * (bud_rotation(bud, t + h) - bud_rotation(bud, t - h)) / (2 * h);
  const Eigen::Vector3d w(omega(2, 1), omega(0, 2), omega(1, 0));
  msg::ImuSample s;
  s.sample_time_ns(stamp_ns);
  s.accel_x_mps2(static_cast<float>(accel.x() + kAccelNoise * unit_(rng_)));
  s.accel_y_mps2(static_cast<float>(accel.y() + kAccelNoise * unit_(rng_)));
  s.accel_z_mps2(static_cast<float>(accel.z() + kAccelNoise * unit_(rng_)));
  s.gyro_x_radps(static_cast<float>(w.x() + kGyroNoise * unit_(rng_)));
  s.gyro_y_radps(static_cast<float>(w.y() + kGyroNoise * unit_(rng_)));
  s.gyro_z_radps(static_cast<float>(w.z() + kGyroNoise * unit_(rng_)));
  return s;
}

msg::Calibration DemoWorld::true_calibration(int bud, uint32_t version, int64_t stamp_ns) const {
  const DemoBud& b = buds_[static_cast<size_t>(bud)];
  msg::Calibration c;
  c.device_id(b.device_id);
  c.sample_time_ns(stamp_ns);
  c.receive_time_ns(stamp_ns);
  c.version(version);
  c.state(msg::CALIBRATION_COMMITTED);
  c.offset_x_ut(static_cast<float>(b.offset_ut.x()));
  c.offset_y_ut(static_cast<float>(b.offset_ut.y()));
  c.offset_z_ut(static_cast<float>(b.offset_ut.z()));
  c.scale_ratio(static_cast<float>(1.0 / b.gain_y));
  c.scale_ratio_estimated(true);
  c.residual_deg(0.5f);
  c.reference_count(0);
  c.heading_spread_deg(0.0f);
  c.fitter("demo-truth");
  c.reason("the demo's true sensor model (no fitter in this run)");
  return c;
}

double DemoWorld::uncalibrated_heading_deg(const msg::MagSample& raw, const Eigen::Matrix3d& r) {
  // The same tilt compensation as the heading stage, with the true tilt and
  // no offsets: the error left is the calibration's.
  const Eigen::Vector3d up = r.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d m(raw.x_ut(), raw.y_ut(), raw.z_ut());
  const Eigen::Vector3d f = (Eigen::Vector3d::UnitX() - up.x() * up).normalized();
  const Eigen::Vector3d l = up.cross(f);
  const Eigen::Vector3d hm = m - m.dot(up) * up;
  return wrap(std::atan2(hm.dot(l), hm.dot(f)) / kDeg);
}

}  // namespace earmag::demo
