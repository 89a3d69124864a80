#include "heading_stage.h"
#include "util/idle_table.h"

#include <cmath>

namespace earmag::heading {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kDegToRad = M_PI / 180.0;

bool finite3(float a, float b, float c) {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
}

}  // namespace

bool is_valid_device_id(const std::string& id) {
  const auto slash = id.find('/');
  if (slash == std::string::npos || slash == 0) return false;
  const std::string side = id.substr(slash + 1);
  return side == "left" || side == "right";
}

HeadingStage::Device* HeadingStage::device(const std::string& id, int64_t now_ns) {
  auto it = devices_.find(id);
  if (it != devices_.end()) {
    it->second.last_seen_ns = now_ns;
    return &it->second;
  }
  if (!is_valid_device_id(id)) {
    reject_("bad_device_id");
    return nullptr;
  }
  if (!util::make_room(devices_, options_.max_devices, now_ns, options_.device_idle_timeout_s, reject_,
                       "too_many_devices", "device_evicted_idle"))
    return nullptr;
  Device& d = devices_.emplace(id, Device(options_.gravity)).first->second;
  d.last_seen_ns = now_ns;
  return &d;
}

bool HeadingStage::user_matches(const std::string& device_id, const std::string& user_id) {
  if (user_id.empty() || device_id.compare(0, user_id.size() + 1, user_id + "/") == 0) return true;
  reject_("user_mismatch");
  return false;
}

bool HeadingStage::plausible_time(int64_t sample_ns, int64_t now_ns) const {
  return std::abs(static_cast<double>(sample_ns - now_ns)) * 1e-9 <= options_.max_clock_skew_s;
}

void HeadingStage::on_imu(const msg::ImuBatch& batch, int64_t now_ns) {
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !user_matches(id, batch.user_id().to_string())) return;
  for (const auto& s : batch.samples()) {
    if (!finite3(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2()) ||
        !finite3(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps())) {
      reject_("imu_not_finite");
      continue;
    }
    const Eigen::Vector3d a(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2());
    const Eigen::Vector3d g(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps());
    if (a.norm() > options_.max_accel_mps2 || g.norm() > options_.max_gyro_radps) {
      reject_("imu_out_of_range");
      continue;
    }
    if (!plausible_time(s.sample_time_ns(), now_ns)) {
      reject_("imu_time_implausible");
      continue;
    }
    if (d->gravity.initialized() && s.sample_time_ns() <= d->gravity.last_time_ns()) {
      // A run of backward samples is the bridge's clock being reset, not noise.
      if (++d->imu_backwards_run < options_.time_reset_after) {
        reject_("imu_time_backwards");
        continue;
      }
      reject_("imu_time_reset");
      d->gravity = GravityEstimator(options_.gravity);
    }
    d->imu_backwards_run = 0;
    d->gravity.update(a, g, s.sample_time_ns());
  }
}

void HeadingStage::on_calibration(const msg::Calibration& cal, int64_t now_ns) {
  if (!finite3(cal.offset_x_ut(), cal.offset_y_ut(), cal.offset_z_ut()) ||
      !std::isfinite(cal.scale_ratio()) || cal.scale_ratio() < 0.5f || cal.scale_ratio() > 2.0f ||
      static_cast<uint32_t>(cal.state()) > msg::CALIBRATION_DROPPED) {
    reject_("calibration_invalid_values");
    return;
  }
  Device* d = device(cal.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  // Versions only grow per device; an older one is a late duplicate.
  if (d->calibration && cal.version() < d->calibration->version()) {
    reject_("calibration_stale_version");
    return;
  }
  d->calibration = cal;
}

void HeadingStage::on_health(const msg::CalibrationHealth& health, int64_t now_ns) {
  if (static_cast<uint32_t>(health.state()) > msg::HEALTH_INVALID) {
    reject_("health_invalid");
    return;
  }
  Device* d = device(health.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  d->health = health.state();
  d->health_version = health.calibration_version();
  d->health_discrepancy_deg = std::isfinite(health.discrepancy_deg()) ? std::abs(health.discrepancy_deg()) : 0.0;
}

std::vector<msg::Heading> HeadingStage::on_mag(const msg::MagBatch& batch, int64_t now_ns) {
  std::vector<msg::Heading> out;
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !user_matches(id, batch.user_id().to_string())) return out;
  out.reserve(batch.samples().size());
  for (const auto& s : batch.samples()) {
    if (!finite3(s.x_ut(), s.y_ut(), s.z_ut())) {
      reject_("mag_not_finite");
      continue;
    }
    if (std::abs(s.x_ut()) > options_.max_field_ut || std::abs(s.y_ut()) > options_.max_field_ut ||
        std::abs(s.z_ut()) > options_.max_field_ut) {
      reject_("mag_out_of_range");
      continue;
    }
    if (!plausible_time(s.sample_time_ns(), now_ns)) {
      reject_("mag_time_implausible");
      continue;
    }
    if (s.sample_time_ns() <= d->last_mag_ns) {
      if (++d->mag_backwards_run < options_.time_reset_after) {
        reject_("mag_time_backwards");
        continue;
      }
      reject_("mag_time_reset");
    }
    d->mag_backwards_run = 0;
    d->last_mag_ns = s.sample_time_ns();
    std::optional<TiltCompensated> tilt;
    out.push_back(make_heading(*d, batch, s, now_ns, &tilt));
    if (tilt) gate_field(*d, *tilt, out.back());
  }
  return out;
}

void HeadingStage::gate_field(Device& d, const TiltCompensated& tilt, msg::Heading& h) {
  if (!h.valid() || !d.calibration || options_.field_anomaly_ut <= 0) return;
  const Eigen::Vector3d offset(d.calibration->offset_x_ut(), d.calibration->offset_y_ut(),
                               d.calibration->offset_z_ut());
  const double b = std::hypot(tilt.horizontal_ut, tilt.vertical_ut);
  const double v = tilt.vertical_ut;
  const int64_t t = h.sample_time_ns();
  // A refit that moved the offsets little keeps what was learnt (else a
  // refit published just as a magnet arrives would learn the magnet).
  if (d.field_ref_version != d.calibration->version() && d.field_ref_ns != INT64_MIN &&
      (offset - d.field_ref_offset_ut).norm() < options_.field_anomaly_ut) {
    d.field_ref_version = d.calibration->version();
    d.field_ref_offset_ut = offset;
  }
  const bool relearn = d.anomaly_since_ns != INT64_MIN &&
                       static_cast<double>(t - d.anomaly_since_ns) * 1e-9 > options_.field_anomaly_relearn_s;
  if (d.field_ref_version != d.calibration->version() || d.field_ref_ns == INT64_MIN || relearn) {
    d.anomaly_since_ns = INT64_MIN;
    d.field_ref_version = d.calibration->version();
    d.field_ref_offset_ut = offset;
    d.field_ref_ut = b;
    d.vertical_ref_ut = v;
    d.field_ref_ns = t;
    return;
  }
  const double gate = std::max(options_.field_anomaly_ut, options_.field_anomaly_fraction * d.field_ref_ut);
  if (std::abs(b - d.field_ref_ut) > gate || std::abs(v - d.vertical_ref_ut) > gate) {
    if (d.anomaly_since_ns == INT64_MIN) d.anomaly_since_ns = t;
    h.valid(false);
    h.invalid_reason(msg::HEADING_FIELD_ANOMALY);
    reject_("heading_field_anomaly");
    return;
  }
  d.anomaly_since_ns = INT64_MIN;
  const double dt = std::max(0.0, static_cast<double>(t - d.field_ref_ns) * 1e-9);
  const double k = std::min(1.0, dt / std::max(options_.field_reference_tau_s, 1e-3));
  d.field_ref_ut += (b - d.field_ref_ut) * k;
  d.vertical_ref_ut += (v - d.vertical_ref_ut) * k;
  d.field_ref_ns = t;
}

msg::Heading HeadingStage::make_heading(const Device& d, const msg::MagBatch& batch, const msg::MagSample& s,
                                        int64_t now_ns, std::optional<TiltCompensated>* tilt) const {
  msg::Heading h;
  h.device_id(batch.device_id());
  const std::string device_id = batch.device_id().to_string();
  h.user_id(device_id.substr(0, device_id.find('/')));
  h.sample_time_ns(s.sample_time_ns());
  h.receive_time_ns(now_ns);
  h.valid(false);
  h.heading_deg(0.0f);
  h.uncertainty_deg(180.0f);

  FieldCalibration cal;
  if (d.calibration) {
    cal.offset_ut = {d.calibration->offset_x_ut(), d.calibration->offset_y_ut(),
                     d.calibration->offset_z_ut()};
    cal.scale_ratio = d.calibration->scale_ratio();
    h.calibration_version(d.calibration->version());
  }
  const bool gravity_fresh =
      d.gravity.initialized() &&
      std::abs(static_cast<double>(s.sample_time_ns() - d.gravity.last_time_ns())) * 1e-9 <=
          options_.max_gravity_age_s;
  if (!gravity_fresh) {
    h.invalid_reason(msg::HEADING_NO_GRAVITY);
    return h;
  }
  const Eigen::Vector3d field = apply_calibration(Eigen::Vector3d(s.x_ut(), s.y_ut(), s.z_ut()), cal);
  const double min_level = std::cos(options_.max_tilt_deg * kDegToRad);
  const auto tc = tilt_compensated_heading(field, d.gravity.up(), min_level);
  if (!tc) {
    h.invalid_reason(msg::HEADING_DEGENERATE_TILT);
    return h;
  }
  if (tilt != nullptr) *tilt = tc;
  // A double just below 360 can round up to 360.0f; keep [0, 360).
  float heading = static_cast<float>(tc->heading_deg);
  if (heading >= 360.0f) heading = 0.0f;
  h.heading_deg(heading);
  // The facing direction: the phone references it, fusion fuses it.
  const double offset = d.calibration && std::isfinite(d.calibration->facing_offset_deg())
                            ? d.calibration->facing_offset_deg() : 0.0;
  float facing = static_cast<float>(wrap_360(tc->heading_deg - offset));
  if (facing >= 360.0f) facing = 0.0f;
  h.facing_heading_deg(facing);
  h.pitch_deg(static_cast<float>(tc->pitch_deg));
  h.roll_deg(static_cast<float>(tc->roll_deg));

  // 1σ budget: calibration residual, magnetometer noise over the horizontal
  // field, and tilt error coupling the vertical field into the horizontal
  // (δψ ≈ δtilt · |B_v| / |B_h|), larger while the head accelerates.
  const double horizontal = std::max(tc->horizontal_ut, 1e-3);
  double cal_sigma = options_.default_calibration_uncertainty_deg;
  if (d.calibration && d.calibration->residual_deg() > 0 && std::isfinite(d.calibration->residual_deg()))
    cal_sigma = std::max<double>(d.calibration->residual_deg(), 0.1);
  const double noise_sigma = std::atan(options_.mag_noise_ut / horizontal) * kRadToDeg;
  const double tilt_rad = options_.tilt_uncertainty_deg * kDegToRad + 0.5 * d.gravity.accel_disagreement_rad();
  const double tilt_sigma =
      std::atan(tilt_rad * std::abs(tc->vertical_ut) / horizontal) * kRadToDeg / std::max(tc->forward_level, 0.1);
  double sigma = std::sqrt(cal_sigma * cal_sigma + noise_sigma * noise_sigma + tilt_sigma * tilt_sigma);
  // SUSPECT: the gyro or the phone disagreed by this much and nothing has
  // settled it yet; still a heading, but no better than that disagreement.
  if (d.calibration && d.health == msg::HEALTH_SUSPECT && d.health_version >= d.calibration->version())
    sigma = std::hypot(sigma, d.health_discrepancy_deg);
  h.uncertainty_deg(static_cast<float>(std::min(sigma, 180.0)));

  if (!d.calibration) {
    h.invalid_reason(msg::HEADING_NO_CALIBRATION);
  } else if (d.calibration->state() == msg::CALIBRATION_DROPPED) {
    h.invalid_reason(msg::HEADING_CALIBRATION_DROPPED);
  } else if (d.calibration->state() != msg::CALIBRATION_COMMITTED) {
    h.invalid_reason(msg::HEADING_CALIBRATION_PROVISIONAL);
  } else if (d.health == msg::HEALTH_INVALID && d.health_version >= d.calibration->version()) {
    // Health judged this calibration (or a newer one the stage has not seen yet).
    h.invalid_reason(msg::HEADING_HEALTH_INVALID);
  } else {
    h.invalid_reason(msg::HEADING_OK);
    h.valid(true);
  }
  return h;
}

}  // namespace earmag::heading
