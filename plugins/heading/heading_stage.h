// The heading stage: per-device state and the rules for valid headings.
//
// For every raw magnetometer sample of a device it applies the device's latest
// calibration and asks the device's attitude estimator (attitude.h: earmag's
// orientation filter for `heading`, the per-sample compass for
// `compass_heading`) for the heading at that sample. A heading is marked
// invalid (with its reason) when there is no calibration, when the
// calibration was DROPPED, when the drift monitor says the calibration is
// INVALID, when there is no recent gravity, when the x axis is too close to
// vertical for a heading to mean anything, while the filter has not settled
// (HEADING_CONVERGING), or when the field is disturbed: for the compass, the
// calibrated field's magnitude suddenly leaving its recent value (a magnet or
// steel near the head); for the filter, a disturbance longer than it may coast
// through on the gyro (HEADING_FIELD_ANOMALY). A SUSPECT verdict leaves
// headings valid with the verdict's discrepancy added to their uncertainty.
// Every IMU batch may also yield the device's orientation (at most one per
// orientation_period_s). Bad samples (NaN, out of range, time going
// backwards) are rejected and counted, never turned into headings.
// With an IDENTIFIED interference model (topic calibration/interference,
// earmag/domain/interference.h) the bud's radio/audio offset is subtracted
// from every raw sample before the calibration, its level followed from the
// batches' audio flags; the model's residual, scaled by the level, is added
// to the heading's uncertainty. Without one nothing is subtracted (the drift
// monitor then holds headings INVALID while the offset is present).
//
// Kept apart from the plugin glue so the rules are unit-tested directly.
#pragma once

#include "earmag/messages.hpp"
#include "attitude.h"
#include "earmag/domain/heading_math.h"
#include "earmag/domain/interference.h"
#include "earmag/domain/sample_checks.h"

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace earmag::heading {

struct StageOptions {
  enum class Estimator { kFilter, kCompass };
  Estimator estimator = Estimator::kFilter;
  domain::OrientationFilterOptions filter;       // kFilter
  CompassOptions compass;                        // kCompass
  domain::HeadingRules rules;                    // gravity age, tilt: when a heading is defined
  domain::SampleLimits limits;                   // which raw samples are readings
  double default_calibration_uncertainty_deg = 2.0;
  // Headings from a usable PROVISIONAL calibration (one reference, a restored
  // prior) are valid for this long from its first sample, then invalid
  // (HEADING_CALIBRATION_PROVISIONAL) until the fitter commits it at a
  // second reference, or the drift monitor confirms it by a long turn
  // (CalibrationHealth.confirmed; it stays valid then). Nothing can tell a bad
  // first reference before one of those: this bounds what it may cost.
  // 0: valid until then.
  double provisional_valid_s = 5.0;
  // A new calibration whose offsets moved by more than this (or a first one)
  // changes the corrected field: the filter learns it anew instead of coasting
  // through it as a disturbance. A refit that moves them less keeps its state.
  double filter_restart_offset_ut = 2.0;
  double orientation_period_s = 0.1;             // at most one orientation per device per this
  uint32_t max_devices = 1024;
  double device_idle_timeout_s = 600;            // a full table evicts devices silent this long
  double max_clock_skew_s = 600;                 // sample time this far from the host clock: implausible
  uint32_t time_reset_after = 40;                // this many samples in a row going backwards: a clock reset
  // (compass only: the filter detects disturbances itself and coasts through them)
  // The calibrated |B| and its vertical component stay the Earth's while the
  // offsets hold; a magnet or steel near the head changes them at once (the
  // drift monitor needs a second or so to see the heading jump). A heading
  // whose |B| or vertical component is further than max(field_anomaly_ut,
  // field_anomaly_fraction · recent |B|) from its recent value (an average
  // over field_reference_tau_s of valid samples) is invalid,
  // HEADING_FIELD_ANOMALY. 0 turns the gate off.
  double field_anomaly_ut = 8.0;
  double field_anomaly_fraction = 0.15;
  double field_reference_tau_s = 10.0;
  // An anomaly that lasts this long is the new normal (a bud re-magnetised
  // along its field, a long stay by steel): the reference is learnt anew, and
  // the drift monitor and the phone judge the calibration from there.
  double field_anomaly_relearn_s = 30.0;
};

class HeadingStage {
 public:
  using Reject = std::function<void(const char* reason)>;
  HeadingStage(StageOptions options, Reject reject)
      : options_(options), reject_(std::move(reject)) {}

  // now_ns is the host clock (ctx.now_ns()): sample times are checked against it.
  // The device's orientation after the batch, when one is due.
  std::optional<msg::Orientation> on_imu(const msg::ImuBatch& batch, int64_t now_ns);
  void on_calibration(const msg::Calibration& cal, int64_t now_ns);
  void on_health(const msg::CalibrationHealth& health, int64_t now_ns);
  void on_interference(const msg::InterferenceModel& model, int64_t now_ns);
  // Headings for every accepted sample of the batch, in order, appended to out
  // (the plugin passes its reused HeadingBatch's sequence: no allocation per batch).
  void on_mag(const msg::MagBatch& batch, int64_t now_ns, std::vector<msg::Heading>& out);
  std::vector<msg::Heading> on_mag(const msg::MagBatch& batch, int64_t now_ns) {
    std::vector<msg::Heading> out;
    on_mag(batch, now_ns, out);
    return out;
  }

  size_t device_count() const { return devices_.size(); }

 private:
  struct Device {
    std::unique_ptr<Attitude> attitude;
    std::optional<msg::Calibration> calibration;
    int64_t last_orientation_ns = INT64_MIN;  // sample time of the last orientation published
    msg::HealthState health = msg::HEALTH_VALID;
    uint32_t health_version = 0;
    double health_discrepancy_deg = 0;  // of the latest verdict, |deg|
    int64_t last_mag_ns = INT64_MIN;
    int64_t last_seen_ns = 0;       // host clock
    uint32_t mag_backwards_run = 0;
    uint32_t imu_backwards_run = 0;
    // Recent calibrated |B| and vertical component of valid headings, for the
    // calibration version they were learnt under.
    double field_ref_ut = 0;
    double vertical_ref_ut = 0;
    Eigen::Vector3d field_ref_offset_ut = Eigen::Vector3d::Zero();  // the offsets they were learnt with
    uint32_t field_ref_version = 0;
    int64_t field_ref_ns = INT64_MIN;
    int64_t anomaly_since_ns = INT64_MIN;  // first sample of the current anomaly
    // A usable PROVISIONAL calibration: the first sample headed with it, and
    // whether provisional_valid_s have passed since (its headings then wait
    // for a commit).
    int64_t provisional_since_ns = INT64_MIN;
    bool provisional_expired = false;
    bool provisional_confirmed = false;  // the drift monitor confirmed this version (CalibrationHealth.confirmed)
    domain::InterferenceModel interference;
    uint32_t interference_version = 0;
    domain::InterferenceLevel interference_level;
    double interference_sigma_deg = 0;  // of the newest sample
  };
  Device* device(const std::string& id, int64_t now_ns);
  // Accepts a batch's user id (filled from the device id when empty).
  bool user_matches(const std::string& device_id, const std::string& user_id);
  bool plausible_time(int64_t sample_ns, int64_t now_ns) const;
  std::unique_ptr<Attitude> make_attitude() const;
  // tilt (when not null) receives the calibrated field's tilt-compensated
  // parts, set whenever the heading has a value.
  msg::Heading make_heading(Device& d, const msg::MagBatch& batch, const msg::MagSample& s,
                            int64_t now_ns, std::optional<domain::TiltCompensated>* tilt);
  // Why a heading of d with this attitude is not valid (HEADING_OK if it is).
  msg::HeadingInvalidReason validity(const Device& d, const AttitudeSample& a) const;
  double calibration_sigma_deg(const Device& d) const;
  // A PROVISIONAL calibration its fitter vouches for (Calibration.usable): headings valid, marked provisional.
  static bool usable_provisional(const Device& d);
  static bool held_invalid(const Device& d);
  // The uncertainty a heading of d is published with (Heading and Orientation alike).
  double heading_sigma_deg(const Device& d, double estimator_sigma_deg) const;
  void restart_timeline(Device& d);
  msg::Orientation make_orientation(const Device& d, const std::string& id, int64_t now_ns) const;
  // Marks h invalid (HEADING_FIELD_ANOMALY) when its calibrated |B| or
  // vertical component (from tilt) is far from the recent value, and
  // otherwise folds it into that value.
  void gate_field(Device& d, const domain::TiltCompensated& tilt, msg::Heading& h);

  StageOptions options_;
  Reject reject_;
  std::map<std::string, Device> devices_;
};


}  // namespace earmag::heading
