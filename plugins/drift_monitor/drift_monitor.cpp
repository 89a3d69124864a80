#include "drift_monitor.h"
#include "earmag/domain/units.h"
#include "earmag/domain/interference_message.h"
#include "earmag/domain/calibration_message.h"
#include "earmag/domain/attitude_frames.h"

#include <Eigen/Geometry>
#include "util/idle_table.h"

#include "earmag/domain/ids.h"
#include "earmag/domain/sample_checks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdarg>
#include <cstdio>

namespace earmag::drift {
namespace {

using domain::kDegToRad;
using domain::kRadToDeg;

bool finite3(float a, float b, float c) {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
}

// A change of the interference compensation this large is a step of the
// compensated field (the noise is ~0.5 µT); headings this long after the
// newest raw sample may still have been computed with the old one (the
// heading stage applies a model from its next sample; messages in flight).
constexpr double kInterferenceStepUt = 1.0;
// A new calibration whose offsets moved further than this from the verified ones is unverified.
constexpr double kVerifiedMoveUt = 2.0;
constexpr double kInterferenceSwitchGraceS = 0.5;

int64_t seconds_to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

// A reason string; the attribute lets the compiler check every format.
__attribute__((format(printf, 1, 2))) std::string format(const char* fmt, ...) {
  char buf[128];  // the IDL bound of CalibrationHealth.reason
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Headings the heading stage computed with a calibration: the ones that say
// something about that calibration, valid or not.
bool judges_calibration(msg::HeadingInvalidReason r) {
  return r == msg::HEADING_OK || r == msg::HEADING_HEALTH_INVALID ||
         r == msg::HEADING_CALIBRATION_PROVISIONAL || r == msg::HEADING_FIELD_ANOMALY ||
         r == msg::HEADING_CONVERGING;
}

}  // namespace

DriftMonitor::DriftMonitor(MonitorOptions options, Reject reject)
    : o_(options), reject_(std::move(reject)) {}

DriftMonitor::Device* DriftMonitor::device(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(devices_, id, domain::is_valid_device_id(id), now_ns,
                             {o_.max_devices, o_.device_idle_timeout_s, "bad_device_id", "too_many_devices",
                              "device_evicted_idle"},
                             reject_, [this] { return Device(o_.yaw); });
}

void DriftMonitor::note_data(const std::string& id, Device& d, int64_t t, int64_t now_ns) {
  const double gap_s = d.last_data_ns != 0 ? static_cast<double>(t - d.last_data_ns) * 1e-9 : 0.0;
  d.last_data_ns = std::max(d.last_data_ns, t);
  if (!d.has_calibration) {
    // Nothing to judge yet, but the fitter is collecting references: those
    // from before a stay in the case may describe offsets the case's magnets
    // have since changed, and only this stage sees the stream stop.
    if (o_.gap_invalid_s > 0 && gap_s >= o_.gap_invalid_s) {
      set_state(id, d, msg::HEALTH_INVALID, Cause::kGap, 0.0,
                format("no data for %.0f s (charging case?): older references may be outdated", gap_s), now_ns,
                true);
      reject_("gap_before_calibration");
    }
    return;
  }
  if (d.cause == Cause::kPhone) return;
  // Buds go silent in their charging case, whose magnets re-magnetise them:
  // what comes back is unverified until the gyro or the phone confirms it.
  if (o_.gap_invalid_s > 0 && gap_s >= o_.gap_invalid_s) {
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_INVALID, Cause::kGap, 0.0,
              format("no data for %.0f s (charging case?): unverified", gap_s), now_ns);
  } else if (o_.gap_suspect_s > 0 && gap_s >= o_.gap_suspect_s && d.state == msg::HEALTH_VALID) {
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_SUSPECT, Cause::kGap, 0.0,
              format("no data for %.1f s: unverified", gap_s), now_ns);
  }
}

void DriftMonitor::verify(Device& d) {
  if (!d.field_cal_known) return;
  d.verified = true;
  d.verified_offset_ut = d.field_cal.offset_ut;
}

void DriftMonitor::clear_field_records(Device& d) {
  d.magnitudes.clear();
  d.field_window.clear();
}

void DriftMonitor::reset_evidence(Device& d) {
  d.bad_run = d.good_run = d.jump_run = d.magnitude_run = d.bad_since_good = 0;
  d.last_bad_end_ns = INT64_MIN;
  d.span_started = false;
}

void DriftMonitor::on_orientation(const msg::Orientation& o, int64_t /*now_ns*/) {
  if (!o.tilt_valid()) return;
  if (domain::check_unit_quaternion(o.qw(), o.qx(), o.qy(), o.qz()) != domain::QuaternionCheck::kUnit) {
    reject_("orientation_invalid");
    return;
  }
  auto it = devices_.find(o.device_id().to_string());
  if (it == devices_.end()) return;  // its IMU will bring it; an attitude alone judges nothing
  const Eigen::Vector3d up = domain::up_in_body(Eigen::Quaterniond(o.qw(), o.qx(), o.qy(), o.qz()));
  it->second.up_body = up;
  it->second.up_ns = o.sample_time_ns();
  if (o_.use_orientation) it->second.yaw.set_up(o.sample_time_ns(), up);
}

void DriftMonitor::on_imu(const msg::ImuBatch& batch, int64_t now_ns) {
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  for (const auto& s : batch.samples()) {
    if (!finite3(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2()) ||
        !finite3(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps())) {
      reject_("imu_not_finite");
      continue;
    }
    const Eigen::Vector3d a(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2());
    const Eigen::Vector3d g(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps());
    if (a.norm() > o_.max_accel_mps2 || g.norm() > o_.max_gyro_radps) {
      reject_("imu_out_of_range");
      continue;
    }
    if (s.sample_time_ns() <= d->last_imu_ns) {
      // A long run of backward samples is the bridge's clock being reset.
      if (++d->imu_backwards_run < o_.time_reset_after) {
        reject_("imu_time_backwards");
        continue;
      }
      reject_("imu_time_reset");
      d->yaw = domain::YawConsistency(o_.yaw);
    }
    d->imu_backwards_run = 0;
    d->last_imu_ns = s.sample_time_ns();
    note_data(id, *d, s.sample_time_ns(), now_ns);
    d->yaw.add_imu(a, g, s.sample_time_ns());
  }
  judge_windows(id, *d, now_ns);
}

void DriftMonitor::on_mag(const msg::MagBatch& batch, int64_t now_ns) {
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  const bool quiet = !batch.audio_active() && !batch.radio_active();
  const int64_t batch_ns = batch.samples().empty() ? now_ns : batch.samples().back().sample_time_ns();
  follow_radio_and_audio(id, *d, batch, batch_ns, now_ns);
  for (const auto& s : batch.samples()) take_mag_sample(*d, s, batch);
  // Headings follow their magnetometer samples within a few packets.
  while (!d->magnitudes.empty() && d->magnitudes.back().t - d->magnitudes.front().t > seconds_to_ns(5.0))
    d->magnitudes.pop_front();
  const bool interference_free =
      d->interference.identified ||
      (quiet && static_cast<double>(batch_ns - d->quiet_since_ns) * 1e-9 >= o_.radio_recover_s);
  if (interference_free) {
    judge_field_drift(id, *d, batch_ns, now_ns);
  } else {
    d->drift_bad_since_ns = INT64_MIN;
  }
}

// The batch's radio and audio state: a long quiet ends a radio verdict (the
// calibration is then unverified), and an audio or radio edge invalidates a
// calibration the interference model cannot yet vouch for.
void DriftMonitor::follow_radio_and_audio(const std::string& id, Device& d, const msg::MagBatch& batch,
                                          int64_t batch_ns, int64_t now_ns) {
  const bool audio_changed = d.interference_known && batch.audio_active() != d.audio_active;
  const bool radio_started = d.interference_known && batch.radio_active() && !d.radio_active;
  const bool quiet = !batch.audio_active() && !batch.radio_active();
  if (!quiet) d.quiet_since_ns = INT64_MIN;
  else if (d.quiet_since_ns == INT64_MIN) d.quiet_since_ns = batch_ns;
  d.interference_known = true;
  d.audio_active = batch.audio_active();
  d.radio_active = batch.radio_active();
  if (d.state == msg::HEALTH_INVALID && d.cause == Cause::kRadio && quiet &&
      static_cast<double>(batch_ns - d.quiet_since_ns) * 1e-9 >= o_.radio_recover_s) {
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_INVALID, Cause::kRadioUnverified, 0.0,
              format("radio and audio quiet for %.0f s: unverified until phone or gyro agree", o_.radio_recover_s),
              now_ns, true);
  }
  if (!(o_.invalidate_on_audio_change && (audio_changed || radio_started) && d.has_calibration &&
        d.cause != Cause::kPhone))
    return;
  if (!d.interference.identified) {
    // Streaming moves the offsets by ~10 uT, building up over seconds and
    // returning as slowly after (paper §III-B): up to ~30 deg of heading. A
    // calibration fitted in the other radio state is wrong until verified.
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_INVALID, Cause::kRadio, 0.0,
              audio_changed ? (batch.audio_active() ? "audio started: interference offset changing"
                                                    : "audio stopped: interference offset changing")
                            : "radio started: interference offset changing",
              now_ns);
  } else if (!d.verified && d.state != msg::HEALTH_INVALID) {
    // Compensated, but nothing has checked this calibration over a turn or
    // against the phone yet: streaming waits for that (the compensated field
    // is judged meanwhile, so a good turn or an agreeing phone lifts it).
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_INVALID, Cause::kRadioUnverified, 0.0,
              "audio changed: compensated, but the calibration is unverified until phone or gyro agree", now_ns);
  }
}

// One magnetometer sample: checked, in time order, the interference level
// advanced, and (with a calibration) its calibrated |B| and vertical
// component recorded for the field checks.
void DriftMonitor::take_mag_sample(Device& d, const msg::MagSample& s, const msg::MagBatch& batch) {
  const Eigen::Vector3d raw(s.x_ut(), s.y_ut(), s.z_ut());
  domain::SampleLimits limits;
  limits.max_field_ut = o_.max_field_ut;
  if (const char* why = domain::check_mag_sample(raw, limits)) {
    reject_(why);
    return;
  }
  if (s.sample_time_ns() <= d.last_mag_ns) {
    if (++d.mag_backwards_run < o_.time_reset_after) {
      reject_("mag_time_backwards");
      return;
    }
    reject_("mag_time_reset");
    clear_field_records(d);
  }
  d.mag_backwards_run = 0;
  d.last_mag_ns = s.sample_time_ns();
  d.interference_level.advance(s.sample_time_ns(), batch.audio_active(), batch.audio_volume(), d.interference);
  if (!d.field_cal_known) return;
  const Eigen::Vector3d c =
      domain::apply_calibration(raw - d.interference_level.offset_ut(d.interference), d.field_cal);
  const bool up_fresh = d.up_ns != INT64_MIN && std::abs(static_cast<double>(s.sample_time_ns() - d.up_ns)) * 1e-9 < 0.5;
  const MagRecord record{s.sample_time_ns(), c.norm(), d.version,
                         up_fresh ? c.dot(d.up_body) : std::numeric_limits<double>::quiet_NaN()};
  d.magnitudes.push_back(record);
  d.field_window.add(record, seconds_to_ns(o_.field_drift_window_s));
}

size_t DriftMonitor::field_records(const std::string& device) const {
  auto it = devices_.find(device);
  return it == devices_.end() ? 0 : it->second.field_window.records.size();
}

bool DriftMonitor::field_means(Device& d, int64_t newest_ns, double* b, double* v) const {
  FieldWindow& w = d.field_window;
  w.keep_from(newest_ns - seconds_to_ns(o_.field_drift_window_s));
  const size_t n = w.records.size();
  // A window mostly covered, so a gap or a version change does not judge on a few samples.
  if (n < 10 || static_cast<double>(newest_ns - w.records.front().t) * 1e-9 < 0.8 * o_.field_drift_window_s)
    return false;
  *b = w.sum_b / static_cast<double>(n);
  *v = w.n_v * 10 >= n * 9 ? w.sum_v / static_cast<double>(w.n_v) : std::numeric_limits<double>::quiet_NaN();
  return true;
}

void DriftMonitor::judge_field_drift(const std::string& id, Device& d, int64_t newest_ns, int64_t now_ns) {
  if (o_.field_drift_ut <= 0 || !d.field_cal_known) return;
  if (d.baseline_version != d.version) {
    d.baseline_version = d.version;
    d.baseline_sum_b = d.baseline_sum_v = 0;
    d.baseline_n = 0;
    d.baseline_start_ns = INT64_MIN;
    d.baseline_done = false;
    d.drift_bad_since_ns = INT64_MIN;
  }
  if (d.state == msg::HEALTH_INVALID) return;
  double b = 0, v = 0;
  if (!field_means(d, newest_ns, &b, &v) || !std::isfinite(v)) return;
  if (!d.baseline_done) {
    if (d.baseline_start_ns == INT64_MIN) d.baseline_start_ns = newest_ns;
    d.baseline_sum_b += b;
    d.baseline_sum_v += v;
    ++d.baseline_n;
    if (static_cast<double>(newest_ns - d.baseline_start_ns) * 1e-9 >= o_.field_baseline_s) {
      d.baseline_b_ut = d.baseline_sum_b / static_cast<double>(d.baseline_n);
      d.baseline_v_ut = d.baseline_sum_v / static_cast<double>(d.baseline_n);
      d.baseline_done = true;
    }
    return;
  }
  const double db = b - d.baseline_b_ut, dv = v - d.baseline_v_ut;
  if (std::abs(db) <= o_.field_drift_ut && std::abs(dv) <= o_.field_drift_ut) {
    d.drift_bad_since_ns = INT64_MIN;
    return;
  }
  if (d.drift_bad_since_ns == INT64_MIN) d.drift_bad_since_ns = newest_ns;
  if (static_cast<double>(newest_ns - d.drift_bad_since_ns) * 1e-9 < o_.field_drift_hold_s) return;
  reset_evidence(d);
  set_state(id, d, msg::HEALTH_INVALID, Cause::kMagnitude, 0.0,
            format("calibrated field moved by %+.1f uT in |B| and %+.1f uT vertically since this calibration began",
                   db, dv),
            now_ns);
}

double DriftMonitor::magnitude_at(const Device& d, int64_t t, uint32_t version) const {
  auto it = std::lower_bound(d.magnitudes.begin(), d.magnitudes.end(), t,
                             [](const MagRecord& r, int64_t x) { return r.t < x; });
  // The heading stage keeps the magnetometer sample's time, so the match is exact;
  // a magnitude under another calibration version would fake a step.
  if (it == d.magnitudes.end() || it->t != t || it->version != version) return -1.0;
  return it->magnitude_ut;
}

void DriftMonitor::on_heading(const msg::Heading& h, int64_t now_ns) {
  const std::string id = h.device_id().to_string();
  if (!std::isfinite(h.heading_deg()) || !std::isfinite(h.facing_heading_deg()) ||
      !std::isfinite(h.mag_heading_deg())) {
    reject_("heading_not_finite");
    return;
  }
  if (h.heading_deg() < 0.0f || h.heading_deg() >= 360.0f || h.facing_heading_deg() < 0.0f ||
      h.facing_heading_deg() >= 360.0f || h.mag_heading_deg() < 0.0f || h.mag_heading_deg() >= 360.0f) {
    reject_("heading_out_of_range");
    return;
  }
  if (static_cast<uint32_t>(h.invalid_reason()) > msg::HEADING_CONVERGING) {
    reject_("heading_bad_reason");
    return;
  }
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  const int64_t t = h.sample_time_ns();
  if (t <= d->last_heading_ns) {
    if (++d->heading_backwards_run < o_.time_reset_after) {
      reject_("heading_time_backwards");
      return;
    }
    reject_("heading_time_reset");
    d->history.clear();
    d->yaw.reset_series();
  }
  d->heading_backwards_run = 0;
  d->last_heading_ns = t;
  note_data(id, *d, t, now_ns);
  if (!judges_calibration(h.invalid_reason()) || h.calibration_version() == 0) return;
  // Headings around a change of the interference compensation may be either side of it.
  if (t <= d->interference_switch_ns) return;
  if (h.calibration_version() > d->version) {
    // The heading stage already uses a calibration this monitor has not seen
    // (it joined late or the calibration sample is still in flight).
    adopt_version(id, *d, h.calibration_version(), now_ns);
  } else if (h.calibration_version() < d->version) {
    return;  // computed with a superseded calibration: says nothing about the current one
  }
  // The phone judges the calibration, so it is compared with the magnetometer's
  // own facing heading: the filter's may be coasting on the gyro past a wrong
  // offset and agree with the phone although the calibration is wrong.
  const double mounting = domain::angle_diff_deg(h.heading_deg(), h.facing_heading_deg());
  d->history.push_back({t, static_cast<float>(domain::wrap_360(h.mag_heading_deg() - mounting)),
                        h.calibration_version()});
  while (!d->history.empty() && t - d->history.front().t > seconds_to_ns(o_.history_s))
    d->history.pop_front();
  // The magnetometer's own heading: the filter's heading_deg follows the gyro,
  // which is what this check compares the magnetometer with.
  d->yaw.add_heading(t, h.mag_heading_deg(), magnitude_at(*d, t, d->version));
  judge_windows(id, *d, now_ns);
}

void DriftMonitor::on_calibration(const msg::Calibration& cal, int64_t now_ns) {
  if (!finite3(cal.offset_x_ut(), cal.offset_y_ut(), cal.offset_z_ut()) ||
      !std::isfinite(cal.scale_ratio()) || cal.scale_ratio() < 0.5f || cal.scale_ratio() > 2.0f ||
      static_cast<uint32_t>(cal.state()) > msg::CALIBRATION_DROPPED || cal.version() == 0) {
    reject_("calibration_invalid_values");
    return;
  }
  const std::string id = cal.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  // A fitter restarted without its state numbers afresh and is taken; otherwise
  // older than the version held (perhaps learnt from a heading) is stale.
  const domain::CalibrationStamp stamp = domain::stamp_of(cal);
  const bool renumbered = d->last_calibration && domain::renumbered(stamp, *d->last_calibration);
  const bool stale = d->has_calibration && !renumbered &&
                     (cal.version() < d->version ||
                      (d->last_calibration &&
                       domain::order_of(stamp, *d->last_calibration) == domain::CalibrationOrder::kStale));
  if (stale) {
    reject_("calibration_stale_version");
    return;
  }
  d->last_calibration = stamp;
  d->residual_deg = std::isfinite(cal.residual_deg()) ? std::max(0.0f, cal.residual_deg()) : 0.0;
  d->provisional = cal.state() == msg::CALIBRATION_PROVISIONAL;
  d->field_cal = domain::field_calibration_of(cal);
  // A refit that moved the offsets little keeps what verified them.
  if (d->verified && (d->field_cal.offset_ut - d->verified_offset_ut).norm() > kVerifiedMoveUt) d->verified = false;
  if (!d->has_calibration || cal.version() > d->version || renumbered) {
    clear_field_records(*d);
    adopt_version(id, *d, cal.version(), now_ns);
  }
  d->field_cal_known = true;
}

void DriftMonitor::on_interference(const msg::InterferenceModel& m, int64_t now_ns) {
  domain::InterferenceModel model;
  if (const char* why = domain::read_interference_model(m, &model)) {
    reject_(why);
    return;
  }
  const std::string id = m.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  const bool was = d->interference.identified;
  const Eigen::Vector3d before = d->interference_level.offset_ut(d->interference);
  d->interference = model;
  if ((d->interference_level.offset_ut(model) - before).norm() > kInterferenceStepUt) {
    // The compensated field steps here: headings and magnitudes either side
    // of it would fake a jump. The series restarts after the headings that
    // may still carry the old compensation.
    clear_field_records(*d);
    d->history.clear();
    d->yaw.reset_series();
    reset_evidence(*d);
    if (d->last_mag_ns != INT64_MIN) d->interference_switch_ns = d->last_mag_ns + seconds_to_ns(kInterferenceSwitchGraceS);
  }
  if (!d->has_calibration) return;
  const bool radio_cause = d->cause == Cause::kRadio || d->cause == Cause::kRadioUnverified;
  if (model.identified && d->state == msg::HEALTH_INVALID && radio_cause) {
    reset_evidence(*d);
    if (d->verified)
      set_state(id, *d, msg::HEALTH_VALID, Cause::kNone, 0.0, "interference model identified: compensated", now_ns);
    else
      set_state(id, *d, msg::HEALTH_INVALID, Cause::kRadioUnverified, 0.0,
                "interference model identified: compensated, unverified until phone or gyro agree", now_ns, true);
  } else if (was && !model.identified && o_.invalidate_on_audio_change && d->cause != Cause::kPhone &&
             (d->interference_level.audio_active() || d->interference_level.level() > 0.05)) {
    reset_evidence(*d);
    set_state(id, *d, msg::HEALTH_INVALID, Cause::kRadio, 0.0,
              "interference model withdrawn while the offset is present", now_ns);
  }
}

void DriftMonitor::adopt_version(const std::string& id, Device& d, uint32_t version, int64_t now_ns) {
  d.has_calibration = true;
  d.version = version;
  d.confirmed = false;
  // Offsets are known only from the calibration sample of this version (the
  // caller sets them); a version learnt from a heading has none yet.
  d.field_cal_known = false;
  d.state = msg::HEALTH_VALID;
  d.cause = Cause::kNone;
  d.discrepancy_deg = 0;
  d.reason = "new calibration version";
  reset_evidence(d);
  d.yaw.reset_series();
  d.history.clear();
  clear_field_records(d);
  queue(id, d, now_ns);
}

void DriftMonitor::on_reference(const msg::CalibrationReference& ref, int64_t now_ns) {
  if (!ref.accepted()) return;  // the data checks refused it: nothing to compare
  if (!std::isfinite(ref.phone_heading_deg()) || ref.phone_heading_deg() < 0.0f ||
      ref.phone_heading_deg() >= 360.0f) {
    reject_("reference_invalid_values");
    return;
  }
  const std::string id = ref.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  if (d->any_reference && ref.candidate_id() == d->last_candidate_id) {
    reject_("reference_duplicate");
    return;
  }
  d->any_reference = true;
  d->last_candidate_id = ref.candidate_id();
  if (!d->has_calibration) return;  // nothing to judge yet; the fitter uses it

  bool older_version = false;
  const std::optional<double> earbud = facing_around(*d, ref.sample_time_ns(), &older_version);
  if (!earbud) {
    // Headings of an older version around the reference: the fitter has
    // already moved on (likely using this very reference), nothing to check.
    if (!older_version) reject_("reference_without_heading");
    return;
  }
  judge_phone_check(id, *d, domain::angle_diff_deg(*earbud, ref.phone_heading_deg()), now_ns);
}

// The bud's facing heading around t (reference_window_s): the circular mean of
// this calibration version's headings, nullopt when there are none
// (*older_version: there were some of an older one).
std::optional<double> DriftMonitor::facing_around(const Device& d, int64_t t_ns, bool* older_version) const {
  const int64_t half = seconds_to_ns(o_.reference_window_s / 2);
  double s = 0, c = 0;
  uint32_t n = 0;
  for (const auto& r : d.history) {
    if (r.t < t_ns - half || r.t > t_ns + half) continue;
    if (r.version != d.version) {
      *older_version = true;
      continue;
    }
    s += std::sin(r.facing_deg * kDegToRad);
    c += std::cos(r.facing_deg * kDegToRad);
    ++n;
  }
  if (n == 0) return std::nullopt;
  return domain::wrap_360(std::atan2(s, c) * kRadToDeg);
}

// The phone's heading against the bud's: far off condemns the calibration,
// close confirms what may be confirmed by one orientation.
void DriftMonitor::judge_phone_check(const std::string& id, Device& d, double diff, int64_t now_ns) {
  const double limit = o_.phone_threshold_deg + o_.residual_factor * d.residual_deg;
  const double confirm = o_.phone_confirm_deg + o_.residual_factor * d.residual_deg;
  if (std::abs(diff) > limit) {
    // Already INVALID from a known offset change: keep that cause, so a later
    // agreeing phone check cannot clear what the gyro or the radio showed.
    const bool keep = d.state == msg::HEALTH_INVALID && d.cause != Cause::kGap &&
                      d.cause != Cause::kPhone && d.cause != Cause::kNone &&
                      d.cause != Cause::kRadioUnverified;
    reset_evidence(d);
    set_state(id, d, msg::HEALTH_INVALID, keep ? d.cause : Cause::kPhone, diff,
              format("phone check: earbud %.1f deg from the phone (limit %.1f)", diff, limit), now_ns,
              true);
  } else if (std::abs(diff) <= confirm) {
    // One orientation confirms what was merely unverified (a gap) or what the
    // phone itself condemned. It cannot clear a known change of the offsets
    // (the gyro saw it, or the radio switched): a wrong offset's heading error
    // depends on the orientation and crosses zero, so the phone can agree at
    // one heading while others are far off.
    const bool clears = d.state != msg::HEALTH_INVALID || d.cause == Cause::kGap ||
                        d.cause == Cause::kPhone || d.cause == Cause::kRadioUnverified;
    if (clears) {
      reset_evidence(d);
      verify(d);
      set_state(id, d, msg::HEALTH_VALID, Cause::kNone, diff,
                format("phone check agrees: %.1f deg (limit %.1f)", diff, confirm), now_ns, true);
    }
  }
}

void DriftMonitor::judge_windows(const std::string& id, Device& d, int64_t now_ns) {
  for (const domain::YawWindow& w : d.yaw.take_windows()) {
    if (!d.has_calibration) continue;
    // The interference offset moves while streaming: not evidence about drift.
    if (d.state == msg::HEALTH_INVALID && d.cause == Cause::kRadio) continue;
    if (w.short_window) {
      judge_jump_window(id, d, w, now_ns);
      continue;
    }
    expire_suspect(id, d, w, now_ns);
    // Judged on the largest block discrepancy and rotation inside the window,
    // not just its ends: a turn out and back can end where it started.
    const double tolerance = o_.abs_threshold_deg + o_.gyro_bias_allowance_dps * w.length_s +
                             o_.rel_threshold * w.max_rotation_deg;
    const double disc = std::abs(w.max_discrepancy_deg);
    if (disc > tolerance)
      on_bad_window(id, d, w, now_ns);
    else if (w.max_rotation_deg >= o_.min_rotation_deg && disc <= o_.good_fraction * tolerance)
      on_good_window(id, d, w, now_ns);
    else
      on_neutral_window(d, w);
  }
}

// A short window: a step of the heading or of |B| the gyro did not turn for.
void DriftMonitor::judge_jump_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns) {
  // A jump is a step the gyro did not turn for. Walking keeps the head
  // nodding (a long gyro path) without turning it, so the heading step is
  // gated on yaw; the magnitude step also on tilt, because an imperfect
  // 3-D calibration (an unfitted z offset) makes |B| follow the tilt.
  const bool no_turn = w.max_rotation_deg < o_.jump_max_rotation_deg;
  const bool still = no_turn && w.max_tilt_deg < o_.magnitude_max_tilt_deg;
  d.jump_run = no_turn && std::abs(w.discrepancy_deg) >= o_.jump_threshold_deg ? d.jump_run + 1 : 0;
  d.magnitude_run = still && w.has_magnitude && o_.magnitude_step_ut > 0 &&
                            std::abs(w.magnitude_change_ut) >= o_.magnitude_step_ut
                        ? d.magnitude_run + 1
                        : 0;
  if (d.jump_run >= o_.jump_windows) {
    d.good_run = 0;
    d.span_started = false;
    set_state(id, d, msg::HEALTH_INVALID, Cause::kJump, w.discrepancy_deg,
              format("heading jumped %.1f deg with %.1f deg of gyro yaw", w.discrepancy_deg,
                     w.gyro_change_deg),
              now_ns);
  } else if (d.magnitude_run >= o_.jump_windows) {
    d.good_run = 0;
    d.span_started = false;
    set_state(id, d, msg::HEALTH_INVALID, Cause::kMagnitude, w.discrepancy_deg,
              format("field magnitude stepped %.1f uT with %.1f deg of tilt", w.magnitude_change_ut,
                     w.max_tilt_deg),
              now_ns);
  }
}

// SUSPECT for longer than suspect_timeout_s without a turn that clears it.
void DriftMonitor::expire_suspect(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns) {
  if (d.state == msg::HEALTH_SUSPECT && d.cause == Cause::kGyro && o_.suspect_timeout_s > 0 &&
      w.end_ns - d.suspect_since_ns >= seconds_to_ns(o_.suspect_timeout_s)) {
    // Probation over without a turn that clears it: a heading that drifted
    // against a still gyro stays wrong while the head keeps still.
    set_state(id, d, msg::HEALTH_INVALID, Cause::kGyro, d.discrepancy_deg,
              format("suspect for %.0f s without confirmation (%.1f deg)", o_.suspect_timeout_s,
                     d.discrepancy_deg),
              now_ns);
  }
}

// Gyro and magnetometer disagree beyond the tolerance: SUSPECT, then INVALID.
void DriftMonitor::on_bad_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns) {
  // Bad windows form one episode unless a whole window length passed without one.
  if (d.last_bad_end_ns != INT64_MIN && w.end_ns - d.last_bad_end_ns > seconds_to_ns(w.length_s))
    d.bad_run = 0;
  d.last_bad_end_ns = w.end_ns;
  ++d.bad_run;
  ++d.bad_since_good;
  d.good_run = 0;
  d.span_started = false;
  const std::string why = format("gyro and magnetometer disagree by %.1f deg over %.1f deg of rotation",
                                 w.max_discrepancy_deg, w.max_rotation_deg);
  if (d.state == msg::HEALTH_VALID && d.bad_run >= o_.suspect_windows) {
    d.suspect_since_ns = w.end_ns;
    set_state(id, d, msg::HEALTH_SUSPECT, Cause::kGyro, w.max_discrepancy_deg, why, now_ns);
  }
  // Once suspect, bad windows add up until a good one: a wrong offset
  // shows only while the head moves, in separate bursts.
  if (d.state == msg::HEALTH_SUSPECT && d.bad_since_good >= o_.invalid_windows)
    set_state(id, d, msg::HEALTH_INVALID, Cause::kGyro, w.max_discrepancy_deg, why, now_ns);
  if (d.provisional && d.state != msg::HEALTH_INVALID && d.bad_run >= o_.provisional_invalid_windows)
    set_state(id, d, msg::HEALTH_INVALID, Cause::kGyro, w.max_discrepancy_deg, "provisional: " + why, now_ns);
  // INVALID because unverified (a gap) or condemned at one orientation (the
  // phone) and now the gyro sees the offsets wrong too: no single phone
  // agreement may clear that any more.
  if (d.state == msg::HEALTH_INVALID &&
      (d.cause == Cause::kGap || d.cause == Cause::kPhone || d.cause == Cause::kRadioUnverified) &&
      d.bad_run >= o_.suspect_windows)
    set_state(id, d, msg::HEALTH_INVALID, Cause::kGyro, w.max_discrepancy_deg, why, now_ns);
}

// They agree over a turn: the span of agreeing yaw grows; it verifies,
// confirms (a provisional calibration) or recovers the device.
void DriftMonitor::on_good_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns) {
  d.bad_run = 0;
  d.bad_since_good = 0;
  ++d.good_run;
  const double a = w.yaw_deg - w.gyro_change_deg, b = w.yaw_deg;
  if (!d.span_started) {
    d.span_min = std::min(a, b);
    d.span_max = std::max(a, b);
    d.span_started = true;
  } else {
    d.span_min = std::min({d.span_min, a, b});
    d.span_max = std::max({d.span_max, a, b});
  }
  if (d.good_run >= o_.recover_windows && d.span_max - d.span_min >= o_.recover_span_deg) verify(d);
  if (d.state == msg::HEALTH_VALID) {
    d.discrepancy_deg = static_cast<float>(w.max_discrepancy_deg);
    if (d.provisional && !d.confirmed && d.good_run >= o_.recover_windows &&
        d.span_max - d.span_min >= o_.confirm_span_deg) {
      d.confirmed = true;
      set_state(id, d, msg::HEALTH_VALID, Cause::kNone, w.max_discrepancy_deg,
                format("confirmed: gyro and magnetometer agree over %.0f deg of yaw", d.span_max - d.span_min),
                now_ns, true);
    }
  } else if ((d.state == msg::HEALTH_SUSPECT || d.cause == Cause::kRadioUnverified ||
              (o_.gyro_recovers_invalid && d.cause != Cause::kPhone)) &&
             d.good_run >= o_.recover_windows && d.span_max - d.span_min >= o_.recover_span_deg) {
    set_state(id, d, msg::HEALTH_VALID, Cause::kNone, w.max_discrepancy_deg,
              format("gyro and magnetometer agree again over %.0f deg of yaw", d.span_max - d.span_min),
              now_ns);
  }
}

// Neither: too little rotation to tell, or between the good and bad bounds.
void DriftMonitor::on_neutral_window(Device& d, const domain::YawWindow& w) {
  // Proof of a right calibration must be one continuous turn: spans
  // pieced together from separate small turns can all sit where a wrong
  // offset's error is flat.
  d.good_run = 0;
  d.span_started = false;
  if (d.state == msg::HEALTH_VALID) d.discrepancy_deg = static_cast<float>(w.max_discrepancy_deg);
}

void DriftMonitor::set_state(const std::string& id, Device& d, msg::HealthState s, Cause cause,
                             double discrepancy, const std::string& reason, int64_t now_ns,
                             bool announce) {
  const bool changed = s != d.state;
  d.state = s;
  d.cause = cause;
  d.discrepancy_deg = static_cast<float>(discrepancy);
  d.reason = reason;
  if (changed || announce) queue(id, d, now_ns);
}

msg::HealthCause DriftMonitor::health_cause(Cause c) {
  switch (c) {
    case Cause::kNone: return msg::HEALTH_CAUSE_NONE;
    case Cause::kGyro: return msg::HEALTH_CAUSE_GYRO;
    case Cause::kJump: return msg::HEALTH_CAUSE_JUMP;
    case Cause::kMagnitude: return msg::HEALTH_CAUSE_MAGNITUDE;
    case Cause::kPhone: return msg::HEALTH_CAUSE_PHONE;
    case Cause::kGap: return msg::HEALTH_CAUSE_GAP;
    case Cause::kRadio:
    case Cause::kRadioUnverified: return msg::HEALTH_CAUSE_RADIO;
  }
  return msg::HEALTH_CAUSE_NONE;
}

void DriftMonitor::queue(const std::string& id, const Device& d, int64_t now_ns) {
  msg::CalibrationHealth h;
  h.device_id(id);
  h.sample_time_ns(d.last_data_ns);
  h.receive_time_ns(now_ns);
  h.state(d.state);
  h.calibration_version(d.version);
  h.discrepancy_deg(d.discrepancy_deg);
  h.reason(d.reason.substr(0, 128));
  h.cause(health_cause(d.cause));
  h.confirmed(d.confirmed && d.state == msg::HEALTH_VALID);
  out_.push_back(std::move(h));
}

void DriftMonitor::tick(int64_t now_ns) {
  for (auto& [id, d] : devices_) {
    if (!d.has_calibration) continue;
    if (static_cast<double>(now_ns - d.last_seen_ns) * 1e-9 > o_.device_idle_timeout_s) continue;
    queue(id, d, now_ns);
  }
}

std::vector<msg::CalibrationHealth> DriftMonitor::take_health() {
  std::vector<msg::CalibrationHealth> out;
  out.swap(out_);
  return out;
}

msg::HealthState DriftMonitor::state(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? msg::HEALTH_VALID : it->second.state;
}

}  // namespace earmag::drift
