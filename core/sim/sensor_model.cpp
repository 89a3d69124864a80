#include "sim/sensor_model.h"

#include "sim/frames.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {
namespace {

Eigen::Vector3d to_eigen(const Vec3& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

double quantise(double v, double lsb) { return lsb > 0.0 ? std::round(v / lsb) * lsb : v; }

}  // namespace

BudSpec draw_bud_spec(const BudParams& buds, const BudSide& side, const InterferenceParams& interference,
                      const ImuParams& imu, Rng& rng) {
  BudSpec s;
  const double roll = rng.uniform(side.roll_deg.min, side.roll_deg.max);
  const double pitch = rng.uniform(side.pitch_deg.min, side.pitch_deg.max);
  const double yaw = rng.uniform(side.yaw_deg.min, side.yaw_deg.max);
  s.mount = rotation_hpr(yaw, pitch, roll);

  const Eigen::Vector3d offset_dir = random_unit_vector(rng);
  const double offset_size = rng.uniform(buds.hard_iron_ut.min, buds.hard_iron_ut.max);
  s.hard_iron_ut = side.offset_ut ? to_eigen(*side.offset_ut) : Eigen::Vector3d(offset_size * offset_dir);

  const double sx = 1.0 + rng.uniform(-buds.scale_tolerance, buds.scale_tolerance);
  const double ry = 1.0 + rng.uniform(-buds.scale_ratio_max, buds.scale_ratio_max);
  const double rz = 1.0 + rng.uniform(-buds.scale_ratio_max, buds.scale_ratio_max);
  s.scale = side.scale ? to_eigen(*side.scale) : Eigen::Vector3d(sx, sx * ry, sx * rz);

  Eigen::Matrix3d cross = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) cross(i, j) = rng.uniform(-buds.cross_axis_max, buds.cross_axis_max);
  s.gain = s.scale.asDiagonal() * cross;

  s.radio_offset_ut = interference.offset_ut * random_unit_vector(rng);
  s.tone_direction = random_unit_vector(rng);
  s.tone_phase_rad = rng.uniform(0.0, 2.0 * M_PI);
  for (int i = 0; i < 3; ++i) s.gyro_bias_radps[i] = rng.normal(imu.gyro_bias_dps) * kDegToRad;
  // Appended after every draw above: a seed's offsets, gains and biases are
  // the ones it gave before the latency existed.
  s.mag_latency_s = rng.uniform(buds.mag_latency_ms.min, buds.mag_latency_ms.max) * 1e-3;
  // Appended after the latency, for the same reason.
  const double spread = interference.tau_spread;
  s.build_tau_factor = 1.0 + spread * rng.uniform(-1.0, 1.0);
  s.recover_tau_factor = 1.0 + spread * rng.uniform(-1.0, 1.0);
  const Eigen::Vector3d call_dir = random_unit_vector(rng);
  const Eigen::Vector3d volume_dir = random_unit_vector(rng);
  s.call_offset_ut = interference.call_own_offset ? Eigen::Vector3d(interference.offset_ut * call_dir) : s.radio_offset_ut;
  s.volume_offset_ut = interference.volume_offset_ut * volume_dir;
  for (int p = 1; p < interference.players; ++p) s.player_offset_ut.push_back(interference.offset_ut * random_unit_vector(rng));
  return s;
}

BudSensor::BudSensor(BudSpec spec, const MagParams& mag, const ImuParams& imu,
                     const InterferenceParams& interference, const HeadMotion& head, const RadioAudio& radio,
                     DriftTimeline drift, const Eigen::Vector3d& field_world_ut,
                     const VibrationTimeline& vibration, WavePackets own_vibration)
    : spec_(std::move(spec)),
      mag_(mag),
      interference_(interference),
      // White noise over the noise bandwidth: sigma = density * sqrt(bandwidth).
      gyro_sigma_radps_(imu.gyro_noise_density_dps_rthz * std::sqrt(imu.noise_bandwidth_hz) * kDegToRad),
      accel_sigma_mps2_(imu.accel_noise_density_ug_rthz * 1e-6 * kStandardGravityMps2 *
                        std::sqrt(imu.noise_bandwidth_hz)),
      gyro_lsb_radps_(imu.gyro_lsb_dps * kDegToRad),
      accel_lsb_mps2_(imu.accel_lsb_mg * 1e-3 * kStandardGravityMps2),
      head_(head),
      radio_(radio),
      drift_(std::move(drift)),
      field_world_ut_(field_world_ut),
      vibration_(vibration),
      own_vibration_(std::move(own_vibration)) {
  const double build = interference.build_tau_s * spec_.build_tau_factor;
  const double recover = interference.recover_tau_s * spec_.recover_tau_factor;
  const auto spans = radio.spans();
  using T = InterferenceParams::Transient;
  // Each shape is a sum of first-order levels whose weights add to 1 (the same plateau).
  const std::vector<std::pair<double, double>> shape =
      interference.transient == T::kTwoTimeConstants ? std::vector<std::pair<double, double>>{{0.6, 1.0}, {0.4, 4.0}}
      : interference.transient == T::kOvershoot      ? std::vector<std::pair<double, double>>{{1.3, 1.0}, {-0.3, 3.0}}
                                                     : std::vector<std::pair<double, double>>{{1.0, 1.0}};
  for (const auto& [weight, stretch] : shape)
    level_parts_.emplace_back(weight, LevelTimeline(spans, build * stretch, recover * stretch));
}

double BudSensor::interference_level(double t_s) const {
  double x = 0.0;
  for (const auto& [weight, level] : level_parts_) x += weight * level.at(t_s);
  return x;
}

Eigen::Vector3d BudSensor::interference_ut(double t_s) const {
  const RadioAudio::Session* s = radio_.session_at(t_s);
  if (s == nullptr) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d& plateau =
      s->kind == AudioKind::kCall ? spec_.call_offset_ut
      : s->player > 0 && static_cast<size_t>(s->player) <= spec_.player_offset_ut.size()
          ? spec_.player_offset_ut[static_cast<size_t>(s->player - 1)]
          : spec_.radio_offset_ut;
  Eigen::Vector3d full = plateau;
  if (interference_.volume_offset_ut > 0.0)
    full += std::pow(std::clamp(s->volume, 0.0, 1.0), interference_.volume_exponent) * spec_.volume_offset_ut;
  return interference_level(t_s) * full;
}

Eigen::Vector3d BudSensor::true_offset_ut(double t_s) const {
  return spec_.hard_iron_ut + drift_.offset_ut(t_s) + interference_ut(t_s);
}

msg::MagSample BudSensor::mag_sample(double t_s, int64_t stamp_ns, Rng& noise) const {
  // What the sensor saw L earlier (nothing exists before the run's start).
  const double measured_s = std::max(0.0, t_s - spec_.mag_latency_s);
  const HeadPose pose = head_.pose(measured_s);
  const Eigen::Vector3d field_body = bud_to_world(pose).transpose() * field_world_ut_;
  const RadioAudioState radio = radio_.state(measured_s);
  Eigen::Vector3d raw = spec_.gain * field_body + spec_.hard_iron_ut + drift_.offset_ut(measured_s) +
                        interference_ut(measured_s);
  if (radio.tone_gain > 0.0) {
    raw += interference_.tone_ut * radio.tone_gain *
           std::sin(2.0 * M_PI * radio.tone_hz * radio.tone_time_s + spec_.tone_phase_rad) * spec_.tone_direction;
  }
  // Independent noise sources add in variance.
  const double wide = radio.radio_active ? interference_.wideband_noise_ut : 0.0;
  const double sxy = std::sqrt(mag_.noise_xy_ut * mag_.noise_xy_ut + wide * wide);
  const double sz = std::sqrt(mag_.noise_z_ut * mag_.noise_z_ut + wide * wide);
  // One statement per draw: the order of the draws is part of the output.
  const double nx = noise.normal(sxy);
  const double ny = noise.normal(sxy);
  const double nz = noise.normal(sz);
  raw += Eigen::Vector3d(nx, ny, nz);

  msg::MagSample s;
  s.sample_time_ns(stamp_ns);
  const auto out = [this](double v) {
    return static_cast<float>(std::clamp(quantise(v, mag_.lsb_ut), -mag_.range_ut, mag_.range_ut));
  };
  s.x_ut(out(raw.x()));
  s.y_ut(out(raw.y()));
  s.z_ut(out(raw.z()));
  return s;
}

msg::ImuSample BudSensor::imu_sample(double t_s, int64_t stamp_ns, Rng& noise) const {
  const HeadPose pose = head_.pose(t_s);
  const Eigen::Matrix3d r = bud_to_world(pose);
  Eigen::Vector3d rate_head = pose.rate_body_radps;
  Eigen::Vector3d force_world = pose.accel_world_mps2 + Eigen::Vector3d(0.0, 0.0, kStandardGravityMps2);
  // Only inside an episode: outside, the arithmetic is exactly that of a run
  // without vibration (not even a + 0 is added).
  const bool shaking = vibration_.active(t_s);
  if (shaking) {
    rate_head += vibration_.rate_head_radps(t_s);
    force_world += vibration_.accel_world_mps2(t_s);
  }
  // The bud turns with the head: its rate is the head's, in the bud frame.
  const Eigen::Vector3d gyro = spec_.mount.transpose() * rate_head + spec_.gyro_bias_radps;
  Eigen::Vector3d accel = r.transpose() * force_world;
  if (shaking) accel += own_vibration_.at(t_s);
  msg::ImuSample s;
  s.sample_time_ns(stamp_ns);
  const auto g = [&](double v) { return static_cast<float>(quantise(v + noise.normal(gyro_sigma_radps_), gyro_lsb_radps_)); };
  const auto a = [&](double v) { return static_cast<float>(quantise(v + noise.normal(accel_sigma_mps2_), accel_lsb_mps2_)); };
  s.accel_x_mps2(a(accel.x()));
  s.accel_y_mps2(a(accel.y()));
  s.accel_z_mps2(a(accel.z()));
  s.gyro_x_radps(g(gyro.x()));
  s.gyro_y_radps(g(gyro.y()));
  s.gyro_z_radps(g(gyro.z()));
  return s;
}

}  // namespace earmag::sim
