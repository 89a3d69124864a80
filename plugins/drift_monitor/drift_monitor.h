// The drift monitor: is each earbud's current calibration still right?
//
// Why: a calibration fitted at phone unlocks stops being right when the
// earbud's offsets change — back from the charging case re-magnetised (a
// jump), slow magnetisation (creep), a magnet next to the ear (an anomaly), or
// the radio/audio interference of §III-B. The heading stage marks headings
// invalid when this monitor says INVALID, and the fitter drops or refits, so
// a wrong calibration is never reported as a valid heading for long. The
// checks are the paper's §IV-C "calibration check and update" and its §VII
// remark that anomalies show up as gyro/magnetometer rotation discrepancies.
//
// How, per device and per calibration version (a new version starts VALID;
// only INVALID makes the heading stage invalidate headings, SUSPECT is a
// short probation that fusion down-weights):
//  - Gyro vs magnetometer between unlocks (yaw_consistency.h): sliding windows
//    of window_s, cut into blocks, compare the heading change of the heading
//    topic (valid or not) with the gyro's yaw about the estimated up axis,
//    bias removed. A window is *bad* when its largest block discrepancy
//    exceeds abs_threshold_deg + gyro_bias_allowance_dps·window_s +
//    rel_threshold·rotation (noise and residual bias set the absolute part,
//    gyro scale and calibration residuals the relative part); *good* when the
//    head turned at least min_rotation_deg and the discrepancy stayed within
//    good_fraction of that tolerance; neutral otherwise (a still head proves
//    nothing). suspect_windows bad windows in one episode make the calibration
//    SUSPECT; invalid_windows bad windows since the last good one, or
//    suspect_timeout_s of SUSPECT without a clearing turn, make it INVALID.
//  - Jumps: over short windows (jump_window_s) in which the gyro saw almost no
//    yaw (< jump_max_rotation_deg), a heading step of at least
//    jump_threshold_deg in jump_windows consecutive windows is INVALID at
//    once: an offset changed. So is a step of the calibrated field magnitude
//    of at least magnitude_step_ut (raw/mag with the calibration's offsets)
//    while the tilt also held (< magnitude_max_tilt_deg): it catches offset
//    jumps along the field, which barely move the heading until the head
//    turns, and the tilt gate keeps an imperfect 3-D calibration (an unfitted
//    z offset, whose |B| follows the tilt) from reading a nod as a step.
//  - Radio/audio (invalidate_on_audio_change): when audio starts or stops, or
//    the radio starts, the interference offset of §III-B (~10 µT, up to ~30°
//    of heading) moves over seconds; the calibration is INVALID (cause
//    HEALTH_CAUSE_RADIO, which the fitter does not take for moved offsets)
//    while streaming; no gyro window is judged meanwhile (the moving
//    interference offset is not drift). Once radio and audio have been quiet
//    for radio_recover_s the interference is gone but whatever happened
//    during streaming went unseen: still INVALID (RADIO), now unverified,
//    until an agreeing phone check or a continuous good gyro turn clears it,
//    or disagreeing ones condemn it (then with their cause, and the fitter
//    refits).
//    With an IDENTIFIED interference model (topic calibration/interference)
//    audio edges do not invalidate a verified calibration (one a continuous
//    agreeing turn of recover_span_deg or an agreeing phone check has
//    checked since its offsets were set): the heading stage subtracts the offset and
//    every check here judges the compensated field, streaming or not. An
//    unverified one is INVALID (RADIO, unverified) at the edge, lifted by the
//    first good turn (or an agreeing phone), as after streaming without a model:
//    more valid time must not mean more time on offsets nothing has checked.
//  - Field drift (field_drift_ut): the calibrated, compensated |B| and
//    vertical component (along the heading stage's up direction), averaged
//    over field_drift_window_s, against their own
//    values over the first interference-free field_baseline_s of the
//    calibration version. Either further than field_drift_ut for
//    field_drift_hold_s: INVALID (cause MAGNITUDE). A creep mostly across
//    the field barely moves |B| (|B + c| ~ |B| + c·B/|B|) but moves the
//    vertical component, and the heading, by its full size; this is the
//    check that sees it while the head keeps its heading. Only while the
//    field is free of interference (a model identified, or quiet for
//    radio_recover_s). Why relative, not against the phone's |B| at the
//    references: indoors the phone at arm's length and the bud in the ear
//    sit in fields several µT apart (BROAD trial 32: 43.8 vs 49.9 µT).
//  - No data for gap_invalid_s (the bud was in its charging case, whose
//    magnets re-magnetise it): INVALID until the phone confirms it; a shorter
//    gap of gap_suspect_s: SUSPECT.
//  - Phone vs earbud at each new accepted CalibrationReference: the phone's
//    heading against the circular mean of the device's facing heading around
//    the reference time, computed with the current calibration (headings of
//    an older version mean the fitter already moved on: no check). Beyond
//    phone_threshold_deg + residual_factor·residual_deg (a coarse calibration
//    is not condemned for its known residual) the calibration is INVALID;
//    within phone_confirm_deg + residual_factor·residual_deg it is confirmed
//    VALID — unless it is INVALID from a known offset change (gyro, jump,
//    magnitude, radio): a wrong offset's heading error depends on the
//    orientation and crosses zero, so one agreeing orientation proves little.
//  - Hysteresis back to VALID: from SUSPECT after recover_windows good windows
//    in one continuous run whose yaw spans recover_span_deg. A span is
//    demanded because where a wrong offset's heading error peaks its rate of
//    change is zero, so a short turn there agrees with the gyro although the
//    heading is wrong; even a long span only bounds how the error varies, not
//    its mean, which is why gyro evidence lifts INVALID only when
//    gyro_recovers_invalid is set. Otherwise INVALID ends with a new version
//    (the fitter refits) or, for gap and phone causes, an agreeing phone.
//
// Health is published on every change of state or version, with every phone
// verdict, and every publish_period_s (by the plugin's timer, tick()) for
// every device with a known calibration. Bad inputs (NaN, out of range, time
// going backwards, malformed device ids, stale versions) are rejected through
// the callback and counted, never used.
#pragma once

#include "earmag/messages.hpp"
#include "earmag/domain/heading_math.h"
#include "earmag/domain/yaw_consistency.h"
#include "earmag/domain/interference.h"
#include "earmag/domain/calibration_message.h"

#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::drift {

struct MonitorOptions {
  domain::YawConsistency::Options yaw;
  // Gyro vs magnetometer windows.
  double abs_threshold_deg = 5.0;
  double gyro_bias_allowance_dps = 0.75;
  double rel_threshold = 0.05;
  double min_rotation_deg = 15.0;
  double good_fraction = 0.4;
  uint32_t suspect_windows = 3;
  uint32_t invalid_windows = 6;
  // A PROVISIONAL calibration (one reference, or a restored prior) has no
  // second reference behind it: this many bad windows in one episode make it
  // INVALID at once (a bad first unlock must not cost silent error until the
  // next one).
  uint32_t provisional_invalid_windows = 1;
  // ... and one continuous turn of this much yaw, in good windows, confirms it
  // (CalibrationHealth.confirmed; the heading stage keeps trusting it): a wrong offset turns the magnetometer's
  // heading against the gyro's by up to twice its heading error over half a
  // circle, so agreement over 120 deg bounds that error by the windows'
  // tolerance. A constant heading bias is invisible to it, but one reference
  // has none apart from its offsets: its heading error is all offset error.
  double confirm_span_deg = 120.0;
  uint32_t recover_windows = 4;
  double suspect_timeout_s = 3.0;
  double recover_span_deg = 120.0;
  bool gyro_recovers_invalid = false;
  // Jumps.
  double jump_threshold_deg = 6.0;
  double jump_max_rotation_deg = 5.0;
  double magnitude_step_ut = 3.0;
  double magnitude_max_tilt_deg = 3.0;
  uint32_t jump_windows = 3;
  // Phone vs earbud at references.
  double phone_threshold_deg = 10.0;
  double phone_confirm_deg = 5.0;
  double residual_factor = 1.0;
  double reference_window_s = 0.5;  // headings within ±half of it around the reference time
  double history_s = 15.0;          // how long headings are kept for reference checks
  // Other.
  double gap_suspect_s = 3.0;
  double gap_invalid_s = 10.0;
  bool invalidate_on_audio_change = true;
  // Measure the gyro's yaw about the heading stage's up direction (topic
  // orientation, the orientation filter's tilt) while one is fresh, instead
  // of the own gravity estimate (yaw_consistency.h, set_up()).
  bool use_orientation = true;
  // Radio and audio quiet this long end an INVALID of the radio cause: the
  // interference offset has returned (paper §III-B: a gradual return while
  // the radio keeps sending, seconds).
  double radio_recover_s = 10.0;
  // Field drift against the version's own first field_baseline_s (0 turns it off).
  double field_drift_window_s = 4.0;
  double field_drift_hold_s = 3.0;
  double field_drift_ut = 2.5;
  double field_baseline_s = 20.0;
  double max_field_ut = 1000.0;
  double max_accel_mps2 = 160.0;
  double max_gyro_radps = 35.0;
  uint32_t max_devices = 1024;
  double device_idle_timeout_s = 600.0;
  uint32_t time_reset_after = 40;
};

class DriftMonitor {
 public:
  using Reject = std::function<void(const char* reason)>;
  DriftMonitor(MonitorOptions options, Reject reject);

  // now_ns is the host clock; every call may queue health messages (take_health).
  void on_imu(const msg::ImuBatch& batch, int64_t now_ns);
  void on_orientation(const msg::Orientation& o, int64_t now_ns);
  void on_mag(const msg::MagBatch& batch, int64_t now_ns);
  void on_heading(const msg::Heading& heading, int64_t now_ns);
  void on_calibration(const msg::Calibration& cal, int64_t now_ns);
  void on_reference(const msg::CalibrationReference& ref, int64_t now_ns);
  // The bud's radio/audio interference model: while IDENTIFIED, audio edges
  // do not invalidate (the heading stage subtracts the offset, and the gyro
  // and phone checks judge the compensated headings); it lifts a RADIO-cause
  // INVALID; withdrawn while the offset is present, it makes one.
  void on_interference(const msg::InterferenceModel& m, int64_t now_ns);
  // Periodic publication: queues the current health of every device with a calibration.
  void tick(int64_t now_ns);

  std::vector<msg::CalibrationHealth> take_health();

  // Current verdict on a device (VALID if unknown); for tests and diagnostics.
  msg::HealthState state(const std::string& device_id) const;
  size_t device_count() const { return devices_.size(); }
  // Calibrated-field records the field-drift check keeps for a device (tests).
  size_t field_records(const std::string& device) const;

 private:
  // kRadio: streaming now; kRadioUnverified: streaming over, the interference
  // gone, but anything that moved the offsets meanwhile went unseen.
  enum class Cause { kNone, kGyro, kJump, kMagnitude, kPhone, kGap, kRadio, kRadioUnverified };
  static msg::HealthCause health_cause(Cause c);
  struct HeadingRecord {
    int64_t t;
    double facing_deg;
    uint32_t version;
  };
  struct MagRecord {
    int64_t t;
    double magnitude_ut;
    uint32_t version;
    double vertical_ut;  // along the heading stage's up direction; NaN without a fresh one
  };
  // The calibrated |B| and vertical component of the newest samples of one
  // calibration version, with running sums: their means over the field-drift
  // window cost nothing per batch. add() keeps it to the window itself: the
  // check does not judge while the calibration is held INVALID, during
  // interference no model covers, or when it is off, and a window trimmed
  // only by the check grew by 100 records a second per bud meanwhile (an hour
  // of music without interference_fit: 11 MB a bud).
  struct FieldWindow {
    std::deque<MagRecord> records;
    double sum_b = 0, sum_v = 0;
    size_t n_v = 0;  // records with a vertical component
    void clear() {
      records.clear();
      sum_b = sum_v = 0;
      n_v = 0;
    }
    // Appends m and drops the records more than window_ns older than it.
    void add(const MagRecord& m, int64_t window_ns) {
      records.push_back(m);
      sum_b += m.magnitude_ut;
      if (std::isfinite(m.vertical_ut)) sum_v += m.vertical_ut, ++n_v;
      keep_from(m.t - window_ns);
    }
    void keep_from(int64_t t) {
      while (!records.empty() && records.front().t < t) {
        sum_b -= records.front().magnitude_ut;
        if (std::isfinite(records.front().vertical_ut)) sum_v -= records.front().vertical_ut, --n_v;
        records.pop_front();
      }
    }
  };
  struct Device {
    explicit Device(const domain::YawConsistency::Options& o) : yaw(o) {}
    domain::YawConsistency yaw;
    bool has_calibration = false;
    bool provisional = false;  // the calibration in force is PROVISIONAL
    bool confirmed = false;    // ... and this monitor confirmed it (sent once per version)
    uint32_t version = 0;
    // The newest calibration message taken, to tell a restarted fitter's
    // renumbering from a late duplicate (domain::order_of); none before the first.
    std::optional<domain::CalibrationStamp> last_calibration;
    double residual_deg = 0;
    domain::FieldCalibration field_cal;
    bool field_cal_known = false;
    msg::HealthState state = msg::HEALTH_VALID;
    Cause cause = Cause::kNone;
    float discrepancy_deg = 0;
    std::string reason = "new calibration";
    uint32_t bad_run = 0;          // bad windows in the current chain
    uint32_t bad_since_good = 0;   // bad windows since the last good one
    int64_t suspect_since_ns = 0;  // data time the gyro check made it SUSPECT
    uint32_t good_run = 0;
    uint32_t jump_run = 0;
    uint32_t magnitude_run = 0;
    int64_t last_bad_end_ns = INT64_MIN;
    double span_min = 0, span_max = 0;
    bool span_started = false;
    int64_t last_imu_ns = INT64_MIN;
    int64_t last_heading_ns = INT64_MIN;
    int64_t last_mag_ns = INT64_MIN;
    int64_t last_data_ns = 0;      // newest sample time of any stream
    int64_t last_seen_ns = 0;      // host clock
    uint32_t imu_backwards_run = 0;
    uint32_t heading_backwards_run = 0;
    uint32_t mag_backwards_run = 0;
    bool interference_known = false;
    bool audio_active = false;
    bool radio_active = false;
    int64_t quiet_since_ns = INT64_MIN;  // radio and audio both off since (sample time)
    domain::InterferenceModel interference;
    domain::InterferenceLevel interference_level;
    int64_t interference_switch_ns = INT64_MIN;  // headings up to this sample time are not judged
    // The offsets have been checked since they were set: a continuous
    // agreeing turn of recover_span_deg, or an agreeing phone (one
    // orientation only, but independent of the references fitted). Streaming
    // with a model needs it; a refit within 2 uT of the checked offsets keeps it.
    bool verified = false;
    Eigen::Vector3d verified_offset_ut = Eigen::Vector3d::Zero();
    // The version's own |B| and vertical component, learnt over its first
    // interference-free field_baseline_s, and since when they moved.
    Eigen::Vector3d up_body = Eigen::Vector3d::UnitZ();
    int64_t up_ns = INT64_MIN;
    uint32_t baseline_version = 0;
    double baseline_sum_b = 0, baseline_sum_v = 0;
    size_t baseline_n = 0;
    int64_t baseline_start_ns = INT64_MIN;
    bool baseline_done = false;
    double baseline_b_ut = 0, baseline_v_ut = 0;
    int64_t drift_bad_since_ns = INT64_MIN;
    uint64_t last_candidate_id = 0;
    bool any_reference = false;
    std::deque<HeadingRecord> history;
    std::deque<MagRecord> magnitudes;
    FieldWindow field_window;  // the field-drift check's window of the same records
  };

  Device* device(const std::string& id, int64_t now_ns);
  void adopt_version(const std::string& id, Device& d, uint32_t version, int64_t now_ns);
  void follow_radio_and_audio(const std::string& id, Device& d, const msg::MagBatch& batch, int64_t batch_ns,
                              int64_t now_ns);
  void take_mag_sample(Device& d, const msg::MagSample& s, const msg::MagBatch& batch);
  std::optional<double> facing_around(const Device& d, int64_t t_ns, bool* older_version) const;
  void judge_phone_check(const std::string& id, Device& d, double diff, int64_t now_ns);
  void judge_windows(const std::string& id, Device& d, int64_t now_ns);
  void judge_jump_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns);
  void expire_suspect(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns);
  void on_bad_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns);
  void on_good_window(const std::string& id, Device& d, const domain::YawWindow& w, int64_t now_ns);
  void on_neutral_window(Device& d, const domain::YawWindow& w);
  void set_state(const std::string& id, Device& d, msg::HealthState s, Cause cause, double discrepancy,
                 const std::string& reason, int64_t now_ns, bool announce = false);
  void queue(const std::string& id, const Device& d, int64_t now_ns);
  double magnitude_at(const Device& d, int64_t t, uint32_t version) const;
  void note_data(const std::string& id, Device& d, int64_t t, int64_t now_ns);
  // The window means of |B| and the vertical component (false when the window is too thin).
  bool field_means(Device& d, int64_t newest_ns, double* b, double* v) const;
  void judge_field_drift(const std::string& id, Device& d, int64_t newest_ns, int64_t now_ns);
  static void reset_evidence(Device& d);
  // Forgets the calibrated-field records (a new version, a clock reset, a compensation step).
  static void clear_field_records(Device& d);
  static void verify(Device& d);

  MonitorOptions o_;
  Reject reject_;
  std::map<std::string, Device> devices_;
  std::vector<msg::CalibrationHealth> out_;
};

}  // namespace earmag::drift
