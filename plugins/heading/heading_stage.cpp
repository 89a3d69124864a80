#include "heading_stage.h"
#include "earmag/domain/units.h"
#include "earmag/domain/interference_message.h"
#include "earmag/domain/calibration_message.h"
#include "earmag/domain/attitude_frames.h"
#include "earmag/domain/ids.h"
#include "earmag/domain/sample_checks.h"
#include "util/idle_table.h"

#include <algorithm>

#include <Eigen/Geometry>

#include <cmath>

namespace earmag::heading {
namespace {

using domain::kDegToRad;

bool finite3(float a, float b, float c) {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
}

}  // namespace

HeadingStage::Device* HeadingStage::device(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(devices_, id, domain::is_valid_device_id(id), now_ns,
                             {options_.max_devices, options_.device_idle_timeout_s, "bad_device_id",
                              "too_many_devices", "device_evicted_idle"},
                             reject_, [this] {
                               Device d;
                               d.attitude = make_attitude();
                               return d;
                             });
}

void HeadingStage::restart_timeline(Device& d) {
  // The device's clock restarted: every time kept belongs to the old timeline,
  // whichever stream noticed first (the other's next samples are then new, not backwards).
  d.attitude->restart();
  d.last_mag_ns = INT64_MIN;
  d.last_orientation_ns = INT64_MIN;
  d.mag_backwards_run = d.imu_backwards_run = 0;
  d.field_ref_ns = INT64_MIN;
  d.anomaly_since_ns = INT64_MIN;
}

std::unique_ptr<Attitude> HeadingStage::make_attitude() const {
  return options_.estimator == StageOptions::Estimator::kFilter ? make_filter_attitude(options_.filter)
                                                                 : make_compass_attitude(options_.compass);
}

bool HeadingStage::user_matches(const std::string& device_id, const std::string& user_id) {
  if (domain::user_matches_device(device_id, user_id)) return true;
  reject_("user_mismatch");
  return false;
}

bool HeadingStage::plausible_time(int64_t sample_ns, int64_t now_ns) const {
  return domain::plausible_time(sample_ns, now_ns, options_.max_clock_skew_s);
}

std::optional<msg::Orientation> HeadingStage::on_imu(const msg::ImuBatch& batch, int64_t now_ns) {
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !user_matches(id, batch.user_id().to_string())) return std::nullopt;
  bool took = false;
  for (const auto& s : batch.samples()) {
    const Eigen::Vector3d a(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2());
    const Eigen::Vector3d g(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps());
    if (const char* why = domain::check_imu_sample(a, g, options_.limits)) {
      reject_(why);
      continue;
    }
    if (!plausible_time(s.sample_time_ns(), now_ns)) {
      reject_("imu_time_implausible");
      continue;
    }
    if (d->attitude->initialized() && s.sample_time_ns() <= d->attitude->last_imu_ns()) {
      // A run of backward samples is the bridge's clock being reset, not noise.
      if (++d->imu_backwards_run < options_.time_reset_after) {
        reject_("imu_time_backwards");
        continue;
      }
      reject_("imu_time_reset");
      restart_timeline(*d);
    }
    d->imu_backwards_run = 0;
    d->attitude->imu(s.sample_time_ns(), a, g);
    took = true;
  }
  if (!took) return std::nullopt;
  const int64_t t = d->attitude->last_imu_ns();
  if (d->last_orientation_ns != INT64_MIN &&
      static_cast<double>(t - d->last_orientation_ns) * 1e-9 < options_.orientation_period_s)
    return std::nullopt;
  d->last_orientation_ns = t;
  return make_orientation(*d, id, now_ns);
}

msg::Orientation HeadingStage::make_orientation(const Device& d, const std::string& id, int64_t now_ns) const {
  const AttitudeState st = d.attitude->state();
  msg::Orientation o;
  o.device_id(id);
  o.user_id(id.substr(0, id.find('/')));
  o.sample_time_ns(d.attitude->last_imu_ns());
  o.receive_time_ns(now_ns);
  const Eigen::Quaterniond& q = st.body_to_world;
  o.qw(static_cast<float>(q.w()));
  o.qx(static_cast<float>(q.x()));
  o.qy(static_cast<float>(q.y()));
  o.qz(static_cast<float>(q.z()));
  const Eigen::Vector3d up = domain::up_in_body(q);
  const Eigen::Vector3d x = q * Eigen::Vector3d::UnitX();
  o.heading_deg(static_cast<float>(domain::OrientationFilter::heading_of(q)));
  if (o.heading_deg() >= 360.0f) o.heading_deg(0.0f);
  o.pitch_deg(static_cast<float>(domain::pitch_deg_of(up)));
  o.roll_deg(static_cast<float>(domain::roll_deg_of(up)));
  o.tilt_sigma_deg(static_cast<float>(std::min(st.tilt_sigma_deg, 180.0)));
  o.tilt_valid(st.tilt_known);
  AttitudeSample a;
  a.tilt_known = st.tilt_known;
  a.converged = st.converged;
  a.field_anomaly = st.field_anomaly;
  const double level = std::hypot(x.x(), x.y());
  if (level >= options_.rules.min_forward_level()) a.tilt = domain::TiltCompensated{};
  const msg::HeadingInvalidReason reason = validity(d, a);
  o.heading_valid(reason == msg::HEADING_OK);
  o.invalid_reason(reason);
  o.heading_sigma_deg(static_cast<float>(heading_sigma_deg(d, st.heading_sigma_deg)));
  o.calibration_version(d.calibration ? d.calibration->version() : 0u);
  o.mag_state(static_cast<msg::MagFieldState>(st.mag_state));
  o.mag_latency_ms(static_cast<float>(st.mag_latency_s * 1e3));
  o.gyro_bias_x_radps(static_cast<float>(st.gyro_bias_radps.x()));
  o.gyro_bias_y_radps(static_cast<float>(st.gyro_bias_radps.y()));
  o.gyro_bias_z_radps(static_cast<float>(st.gyro_bias_radps.z()));
  o.at_rest(st.at_rest);
  return o;
}

void HeadingStage::on_calibration(const msg::Calibration& cal, int64_t now_ns) {
  if (!finite3(cal.offset_x_ut(), cal.offset_y_ut(), cal.offset_z_ut()) ||
      !std::isfinite(cal.scale_ratio()) || cal.scale_ratio() < 0.5f || cal.scale_ratio() > 2.0f ||
      static_cast<uint32_t>(cal.state()) > msg::CALIBRATION_DROPPED || !std::isfinite(cal.heading_sigma_deg()) ||
      cal.heading_sigma_deg() < 0.0f || cal.heading_sigma_deg() > 180.0f) {
    reject_("calibration_invalid_values");
    return;
  }
  Device* d = device(cal.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  // An older one is a late duplicate; a renumbered one a restarted fitter (domain::order_of).
  if (d->calibration && domain::order_of(cal, *d->calibration) == domain::CalibrationOrder::kStale) {
    reject_("calibration_stale_version");
    return;
  }
  if (d->calibration && domain::renumbered(cal, *d->calibration)) {
    // Verdicts on the old numbering say nothing about the new: start as with no verdict.
    d->health = msg::HEALTH_VALID;
    d->health_version = 0;
  }
  const Eigen::Vector3d offset(cal.offset_x_ut(), cal.offset_y_ut(), cal.offset_z_ut());
  const bool moved = !d->calibration ||
                     (offset - Eigen::Vector3d(d->calibration->offset_x_ut(), d->calibration->offset_y_ut(),
                                               d->calibration->offset_z_ut()))
                             .norm() > options_.filter_restart_offset_ut ||
                     std::abs(cal.scale_ratio() - d->calibration->scale_ratio()) > 0.02f;
  // A field learned while the drift monitor held the calibration INVALID is
  // not the Earth's: the next calibration starts the field afresh too.
  const bool was_invalid = d->calibration && d->health == msg::HEALTH_INVALID &&
                           d->health_version >= d->calibration->version();
  if (moved || (was_invalid && cal.version() != d->calibration->version())) d->attitude->calibration_changed();
  if (!d->calibration || cal.version() != d->calibration->version()) {
    d->provisional_since_ns = INT64_MIN;
    d->provisional_expired = false;
    d->provisional_confirmed = false;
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
  // INVALID lifted for the same calibration (a phone or gyro check cleared
  // it, the interference model applies again): the filter did not learn the
  // field meanwhile; it learns it anew and keeps a heading the gyro carried well.
  if (held_invalid(*d) && health.state() != msg::HEALTH_INVALID) d->attitude->field_changed();
  d->health = health.state();
  d->health_version = health.calibration_version();
  if (health.confirmed() && health.state() == msg::HEALTH_VALID && d->calibration &&
      health.calibration_version() == d->calibration->version())
    d->provisional_confirmed = true;
  d->health_discrepancy_deg = std::isfinite(health.discrepancy_deg()) ? std::abs(health.discrepancy_deg()) : 0.0;
}

void HeadingStage::on_interference(const msg::InterferenceModel& m, int64_t now_ns) {
  domain::InterferenceModel model;
  if (const char* why = domain::read_interference_model(m, &model)) {
    reject_(why);
    return;
  }
  Device* d = device(m.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  // One publisher per device on a keep-last topic: the newest message is the
  // model, whatever its version (a fitter restarted without its state counts from 1).
  if (m.version() == d->interference_version && d->interference.identified == model.identified) return;
  // A change of what is subtracted now is a step of the corrected field, not
  // of the heading: the filter learns the field anew instead of coasting
  // through it, and keeps a heading the gyro carried well.
  const Eigen::Vector3d before = d->interference_level.offset_ut(d->interference);
  const Eigen::Vector3d after = d->interference_level.offset_ut(model);
  if ((after - before).norm() > options_.filter_restart_offset_ut) d->attitude->field_changed();
  d->interference = model;
  d->interference_version = m.version();
}

void HeadingStage::on_mag(const msg::MagBatch& batch, int64_t now_ns, std::vector<msg::Heading>& out) {
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !user_matches(id, batch.user_id().to_string())) return;
  out.reserve(out.size() + batch.samples().size());
  const double volume = batch.audio_volume();
  if (batch.audio_active() && !(std::isfinite(volume) && volume >= 0.0 && volume <= 1.0))
    reject_("mag_volume_out_of_range");  // headed with the last good volume
  for (const auto& s : batch.samples()) {
    if (const char* why = domain::check_mag_sample(Eigen::Vector3d(s.x_ut(), s.y_ut(), s.z_ut()), options_.limits)) {
      reject_(why);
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
      restart_timeline(*d);
    }
    d->mag_backwards_run = 0;
    d->last_mag_ns = s.sample_time_ns();
    d->interference_level.advance(s.sample_time_ns(), batch.audio_active(), volume, d->interference);
    std::optional<domain::TiltCompensated> tilt;
    out.push_back(make_heading(*d, batch, s, now_ns, &tilt));
    if (tilt) gate_field(*d, *tilt, out.back());
  }
}

void HeadingStage::gate_field(Device& d, const domain::TiltCompensated& tilt, msg::Heading& h) {
  if (options_.estimator != StageOptions::Estimator::kCompass) return;  // the filter coasts instead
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

double HeadingStage::heading_sigma_deg(const Device& d, double estimator_sigma_deg) const {
  // 1σ: the calibration's residual and the estimator's own (noise, tilt,
  // coasting on the gyro).
  double sigma = std::hypot(calibration_sigma_deg(d), estimator_sigma_deg, d.interference_sigma_deg);
  // SUSPECT: the gyro or the phone disagreed by this much and nothing has
  // settled it yet; still a heading, but no better than that disagreement.
  if (d.calibration && d.health == msg::HEALTH_SUSPECT && d.health_version >= d.calibration->version())
    sigma = std::hypot(sigma, d.health_discrepancy_deg);
  return std::min(sigma, 180.0);
}

double HeadingStage::calibration_sigma_deg(const Device& d) const {
  // The fitter's own sigma when it gives one (a provisional calibration from
  // one reference: the phone's, the tilt's and the field's uncertainty), else
  // the references' residual.
  if (d.calibration && d.calibration->heading_sigma_deg() > 0) return d.calibration->heading_sigma_deg();
  if (d.calibration && d.calibration->residual_deg() > 0 && std::isfinite(d.calibration->residual_deg()))
    return std::max<double>(d.calibration->residual_deg(), 0.1);
  return options_.default_calibration_uncertainty_deg;
}

// Health judged this calibration (or a newer one the stage has not seen yet) INVALID.
bool HeadingStage::held_invalid(const Device& d) {
  return d.calibration && d.health == msg::HEALTH_INVALID && d.health_version >= d.calibration->version();
}

bool HeadingStage::usable_provisional(const Device& d) {
  return d.calibration && domain::usable_provisional(*d.calibration);
}

msg::HeadingInvalidReason HeadingStage::validity(const Device& d, const AttitudeSample& a) const {
  if (!a.tilt_known) return msg::HEADING_NO_GRAVITY;
  if (!a.tilt) return msg::HEADING_DEGENERATE_TILT;
  if (!d.calibration) return msg::HEADING_NO_CALIBRATION;
  if (d.calibration->state() == msg::CALIBRATION_DROPPED) return msg::HEADING_CALIBRATION_DROPPED;
  if (!domain::headings_may_use(*d.calibration) || (usable_provisional(d) && d.provisional_expired))
    return msg::HEADING_CALIBRATION_PROVISIONAL;
  if (held_invalid(d)) return msg::HEADING_HEALTH_INVALID;
  if (!a.converged) return msg::HEADING_CONVERGING;
  if (a.field_anomaly) return msg::HEADING_FIELD_ANOMALY;
  return msg::HEADING_OK;
}

msg::Heading HeadingStage::make_heading(Device& d, const msg::MagBatch& batch, const msg::MagSample& s,
                                        int64_t now_ns, std::optional<domain::TiltCompensated>* tilt) {
  msg::Heading h;
  h.device_id(batch.device_id());
  const std::string device_id = batch.device_id().to_string();
  h.user_id(device_id.substr(0, device_id.find('/')));
  h.sample_time_ns(s.sample_time_ns());
  h.receive_time_ns(now_ns);
  h.valid(false);
  h.heading_deg(0.0f);
  h.uncertainty_deg(180.0f);

  domain::FieldCalibration cal;
  if (d.calibration) {
    cal = domain::field_calibration_of(*d.calibration);
    h.calibration_version(d.calibration->version());
  }
  if (usable_provisional(d)) {
    if (d.provisional_since_ns == INT64_MIN) d.provisional_since_ns = s.sample_time_ns();
    d.provisional_expired = !d.provisional_confirmed && options_.provisional_valid_s > 0 &&
                            static_cast<double>(s.sample_time_ns() - d.provisional_since_ns) * 1e-9 >
                                options_.provisional_valid_s;
  }
  const Eigen::Vector3d raw =
      Eigen::Vector3d(s.x_ut(), s.y_ut(), s.z_ut()) - d.interference_level.offset_ut(d.interference);
  const Eigen::Vector3d field = domain::apply_calibration(raw, cal);
  // A field the drift monitor holds wrong (an audio edge before the model
  // applies, a magnet, a jump) is not learned: the heading coasts on the gyro.
  const bool learn = !held_invalid(d);
  const AttitudeSample a = d.attitude->mag(s.sample_time_ns(), field, options_.rules.max_gravity_age_s,
                                           options_.rules.min_forward_level(), learn);
  const msg::HeadingInvalidReason reason = validity(d, a);
  h.invalid_reason(reason);
  if (!a.tilt_known || !a.tilt) return h;
  const domain::TiltCompensated& tc = *a.tilt;
  if (tilt != nullptr) *tilt = tc;
  // What the interference model may leave, as heading: its residual at this level.
  d.interference_sigma_deg =
      d.interference.identified
          ? std::atan2(d.interference.residual_ut * d.interference_level.level(), std::max(tc.horizontal_ut, 1.0)) /
                kDegToRad
          : 0.0;
  // A double just below 360 can round up to 360.0f; keep [0, 360).
  auto deg360 = [](double v) {
    const float f = static_cast<float>(v);
    return f >= 360.0f ? 0.0f : f;
  };
  h.heading_deg(deg360(tc.heading_deg));
  h.mag_heading_deg(deg360(a.mag_heading_deg));
  // The facing direction: the phone references it, fusion fuses it.
  const double offset = d.calibration && std::isfinite(d.calibration->facing_offset_deg())
                            ? d.calibration->facing_offset_deg() : 0.0;
  h.facing_heading_deg(deg360(domain::wrap_360(tc.heading_deg - offset)));
  h.pitch_deg(static_cast<float>(tc.pitch_deg));
  h.roll_deg(static_cast<float>(tc.roll_deg));

  h.uncertainty_deg(static_cast<float>(heading_sigma_deg(d, a.sigma_deg)));
  h.valid(reason == msg::HEADING_OK);
  h.provisional(h.valid() && usable_provisional(d));
  return h;
}

}  // namespace earmag::heading
