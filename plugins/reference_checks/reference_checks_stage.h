// The data checks: an alignment candidate, checked against each earbud's data,
// becomes one calibration reference per earbud — accepted, or rejected with
// the reason.
//
// Why: the fitter trusts every accepted reference as "at this moment the bud
// faced the phone's heading" (paper eq. 2). A reference taken in a magnetic
// anomaly, with the phone in landscape, or while the head turned is off by
// tens of degrees and would bend the fit, so §IV-C checks each one before it
// is stored. Rejected references are published too, with the reason and a
// sentence for a person, so an evaluation can compare the verdicts with ground
// truth and an operator can see why a user never gets calibrated.
//
// How: raw magnetometer and IMU samples are kept per device in bounded ring
// buffers (earbud_window.h). A candidate names a user and a window; for each
// earbud of that user seen so far ("<user>/left", "<user>/right") the verdict
// is given as soon as the bud's samples reach the end of the window, or, for a
// bud whose samples do not, timeout_s after the candidate arrived (host clock)
// with what is there. (The up direction's span takes what has arrived by then
// past the window: the span before it is what cancels a walk's steps.) The checks, in this order (the first failure is the
// reason; later failures are listed in the detail):
//   1. field magnitude: the phone's mean |B| within field_tolerance (relative)
//      of the World Magnetic Model's total intensity at the gateway's location
//      -> REJECT_FIELD_MAGNITUDE (a magnetic anomaly bends the phone's north);
//   2. portrait: the phone's mean gravity (phone frame: x right, y up the
//      screen, z out of it) has its in-screen direction within
//      max_screen_roll_deg of +y; beyond that |g_x| dominates (landscape, its
//      heading is 90° off) or the phone is upside down; a phone lying flat
//      (tilt beyond max_flat_tilt_deg) cannot show which way is up the screen
//      -> REJECT_LANDSCAPE;
//   3. phone accuracy: a reported accuracy (negative = unknown, passes) above
//      max_phone_accuracy_deg -> REJECT_PHONE_ACCURACY; and the phone heading's
//      spread over the window above max_phone_spread_deg -> also
//      REJECT_PHONE_ACCURACY: the phone moved within the window, so no single
//      phone heading describes it. (HEAD_MOVEMENT is kept for what the
//      earbuds show, so the counters tell "the phone moved" from "the head
//      moved".)
//   4. data present: no earbud samples reaching into the window, a window
//      older than the buffer, or a gap in a stream spanning the whole window
//      (the bud in its charging case) -> REJECT_STALE; some, but fewer than
//      min_mag_samples magnetometer or min_imu_samples IMU samples in it ->
//      REJECT_TOO_FEW_SAMPLES;
//   5. head still: the bud's largest |gyro| below max_gyro_radps AND its
//      magnetometer heading change below max_mag_heading_change_deg ->
//      otherwise REJECT_HEAD_MOVEMENT. The defaults (0.5 rad/s, 20°) pass a
//      walking head bob (about 0.2 rad/s; with sway and radio noise the field
//      changes by up to ~11° equivalent in the simulator's wild presets) and
//      catch a head turn (30° in 0.5 s peaks near 2 rad/s; the simulator's
//      head-turn unlocks show ≥ 2.1 rad/s and ≥ 34°);
//   6. radio/audio: any sample of the window taken with radio or audio active
//      and not compensated by an identified interference model at least
//      interference_settle_s after the last audio edge (then it is as good
//      as a quiet one)
//      (paper §III: the radio offsets the field): policy "reject" ->
//      REJECT_RADIO_ACTIVE, "flag" -> accepted with radio_active = true,
//      "accept" -> accepted as if quiet.
// An ill-formed candidate (non-finite or out-of-range values, an inverted or
// over-long window, a zero id or sample count) with a well-formed user id gets
// REJECT_INVALID_INPUT references for the user's buds.
//
// Every rejected input is counted (ctx.reject) under its own name, and every
// rejected reference under "reference_<reason>", e.g. "reference_landscape".
#pragma once

#include "earmag/domain/interference.h"

#include "earbud_window.h"
#include "window_gravity.h"
#include "earmag/messages.hpp"
#include "util/result.h"

#include <deque>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace earmag::reference_checks {

enum class RadioPolicy { kReject, kAccept, kFlag };

// The Earth's field the phone should measure at the gateway, from WMM2025.
struct ExpectedField {
  double total_ut = 0;
  double horizontal_ut = 0;
};

class FieldReference {
 public:
  // decimal_year 0: evaluate at each candidate's own time (extrapolating the
  // secular variation past the model's validity, a fraction of a percent per
  // year, far inside the tolerance). Otherwise a fixed date, which must be
  // within WMM2025's validity. Errors name what is wrong.
  static Result<FieldReference> create(double latitude_deg, double longitude_deg, double altitude_km,
                                       double decimal_year);
  Result<ExpectedField> at(int64_t time_ns) const;

 private:
  FieldReference() = default;
  double latitude_deg_ = 0, longitude_deg_ = 0, altitude_km_ = 0, decimal_year_ = 0;
  ExpectedField fixed_;
};


struct StageOptions {
  double field_tolerance = 0.25;           // |phone |B| − F| / F at most
  double max_screen_roll_deg = 45.0;       // portrait: in-screen gravity within this of +y
  double max_flat_tilt_deg = 80.0;         // beyond this the phone lies flat: orientation unknown
  double max_phone_accuracy_deg = 15.0;    // a reported accuracy above this is too poor
  double max_phone_spread_deg = 5.0;       // phone heading circular std over the window
  uint32_t min_mag_samples = 8;
  uint32_t min_imu_samples = 5;
  double max_gyro_radps = 0.5;
  double max_mag_heading_change_deg = 20.0;
  double mag_smoothing_s = 0.05;
  RadioPolicy radio_policy = RadioPolicy::kReject;
  // A streaming sample compensated by an identified interference model counts
  // as quiet this long after audio started or stopped (the transient settled).
  double interference_settle_s = 10.0;
  // The up direction of a reference: the accelerometer over up to this long
  // either side of the candidate's time (what has arrived), rotated into one
  // body frame by the gyro (window_gravity.h); an IMU gap longer than
  // gravity_max_gap_s ends it.
  double gravity_half_window_s = 2.0;
  double gravity_max_gap_s = 0.25;
  // Preferred to that: the heading stage's own attitude (topic orientation,
  // the orientation filter's tilt) at the candidate's time, interpolated
  // between two orientations at most orientation_max_gap_s apart; without one
  // there, the span above. While a bud's orientations flow (one arrived within
  // orientation_live_s of now, host clock), its references wait for one past
  // the reference's time (or the timeout), so that a gateway whose heading
  // stage runs in another process judges exactly as one that runs it here.
  // Arrival, not sample time: a loaded heading host lags in sample time, yet
  // its orientations flow.
  bool use_orientation = true;
  double orientation_live_s = 2.0;
  double orientation_max_gap_s = 0.25;
  SampleRing<UpPoint>::Options up_buffer{10.0, 256, 40};
  double timeout_s = 2.0;                  // after the candidate arrived, host clock
  double max_window_s = 5.0;               // a longer candidate window is ill-formed
  SampleRing<MagPoint>::Options mag_buffer{10.0, 2048, 40};
  SampleRing<ImuPoint>::Options imu_buffer{10.0, 2048, 40};
  uint32_t max_devices = 1024;
  double device_idle_timeout_s = 600;      // a bud silent this long gets no more references; a full
                                           // device or user table lets one silent this long make room
  uint32_t max_users = 1024;
  uint32_t max_pending_per_user = 16;
  uint32_t recent_candidates = 64;         // per user, remembered to drop redeliveries
  double max_field_ut = 1000.0;            // per component
  double max_accel_mps2 = 160.0;           // 16 g
  double max_gyro_range_radps = 35.0;      // 2000 deg/s
  double max_clock_skew_s = 600.0;
};

class ReferenceChecksStage {
 public:
  using Reject = std::function<void(const char* reason)>;
  ReferenceChecksStage(StageOptions options, FieldReference field, Reject reject)
      : o_(options), field_(std::move(field)), reject_(std::move(reject)) {}

  // Each returns the references that became due, in order.
  std::vector<msg::CalibrationReference> on_mag(const msg::MagBatch& b, int64_t now_ns);
  std::vector<msg::CalibrationReference> on_imu(const msg::ImuBatch& b, int64_t now_ns);
  // Keeps the bud's up direction; a reference that waited for it becomes due.
  std::vector<msg::CalibrationReference> on_orientation(const msg::Orientation& o, int64_t now_ns);
  // The bud's radio/audio interference model: while IDENTIFIED, and until the
  // bud's first committed calibration, samples taken while streaming are
  // compensated and count as quiet ones (an unlock during music is a
  // reference like one in silence, so the first commit does not wait for
  // quiet). Why not after: a transient of a shape the model does not know
  // (an overshoot) leaves its plateau off by a few percent, about 1 uT, which
  // compensated references would carry into every refit; and after a drop
  // (the offsets moved, maybe still moving) the cleanest references are
  // worth the wait. Quiet references carry neither.
  void on_interference(const msg::InterferenceModel& m, int64_t now_ns);
  // Whether the bud has a committed calibration (topic calibration).
  void on_calibration(const msg::Calibration& c, int64_t now_ns);
  std::vector<msg::CalibrationReference> on_candidate(const msg::AlignmentCandidate& c, int64_t now_ns);
  std::vector<msg::CalibrationReference> tick(int64_t now_ns);

  size_t device_count() const { return devices_.size(); }
  size_t mag_buffered(const std::string& device) const;
  size_t imu_buffered(const std::string& device) const;
  size_t pending(const std::string& user) const;

 private:
  struct Device {
    explicit Device(const StageOptions& o) : mag(o.mag_buffer), imu(o.imu_buffer), up(o.up_buffer) {}
    SampleRing<MagPoint> mag;
    SampleRing<ImuPoint> imu;
    SampleRing<UpPoint> up;
    int64_t up_arrived_ns = INT64_MIN;  // host clock of the newest orientation: whether they flow
    domain::InterferenceModel interference;
    domain::InterferenceLevel interference_level;
    bool committed = false;             // a COMMITTED calibration was published (ever, for this bud)
    int64_t last_seen_ns = 0;  // host clock
  };
  struct Pending {
    msg::AlignmentCandidate candidate;
    ExpectedField field;
    int64_t deadline_ns = 0;  // host clock
    bool done[2] = {false, false};  // left, right
  };
  struct User {
    std::deque<uint64_t> recent_ids;
    std::vector<Pending> pending;
    int64_t last_seen_ns = 0;
  };

  Device* device(const std::string& id, int64_t now_ns);
  User* user(const std::string& id, int64_t now_ns);
  // The user's buds present and not idle, as (side index, id, device).
  std::vector<std::pair<int, std::string>> buds_of(const std::string& user, int64_t now_ns) const;
  bool batch_ids_ok(const std::string& device_id, const std::string& user_id);
  // Gives verdicts for this device on the user's pending candidates it now covers.
  void serve(const std::string& device_id, int64_t now_ns, std::vector<msg::CalibrationReference>& out);
  msg::CalibrationReference judge(const Pending& p, const std::string& device_id, const Device& d,
                                  int64_t now_ns);
  msg::CalibrationReference invalid(const msg::AlignmentCandidate& c, const std::string& device_id,
                                    const std::string& why, int64_t now_ns);
  void count(const msg::CalibrationReference& r);
  // The heading stage's up direction of d at t (unit), when two orientations
  // at most orientation_max_gap_s apart bracket it.
  bool orientation_up(const Device& d, int64_t t_ns, double up[3]) const;

  StageOptions o_;
  FieldReference field_;
  Reject reject_;
  std::map<std::string, Device> devices_;
  std::map<std::string, User> users_;
};

// "<user>/<left|right>" with a well-formed user id; side 0 left, 1 right, −1 otherwise.
int device_side(const std::string& device_id);
// Why a candidate is ill-formed, or an empty string.
std::string candidate_problem(const msg::AlignmentCandidate& c, double max_window_s, double max_clock_skew_s,
                              int64_t now_ns);

}  // namespace earmag::reference_checks
