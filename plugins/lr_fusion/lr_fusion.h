// Left/right fusion: one heading per user from the two earbuds.
//
// Why: both buds sit on one head, so they measure the same facing direction
// with independent magnetometers, offsets and calibrations. Averaging them
// shrinks the noise, and comparing them exposes the case the paper's §VII
// leaves open: one bud in a magnetic anomaly (a magnet at one ear, a bad
// calibration on one side) while the other is fine. Which one is wrong is
// told by the gyro: a bud whose heading changes no longer match its own
// gyro-integrated yaw is the suspect, the one that still matches is trusted.
//
// How, per user ("<user>/left", "<user>/right"):
//  - Each side keeps its latest heading (the user's facing direction,
//    Heading.facing_heading_deg), the drift monitor's health for its
//    calibration version (a newer calibration than the verdict is VALID), and
//    a gyro-agreement tracker (drift_monitor/yaw_consistency.h) fed with its
//    raw/imu and headings: a window whose heading change disagrees with the
//    gyro beyond gyro_abs_threshold_deg + gyro_bias_allowance_dps·window +
//    gyro_rel_threshold·rotation marks the side inconsistent for
//    gyro_memory_s; a side with recent windows and no bad one is consistent.
//  - On every heading (at most one output per min_period_s per user) the
//    sides usable at that time are fused: a valid heading no older than
//    max_skew_s from the triggering one, health not INVALID, not flagged.
//    The fused heading is the circular weighted mean with weights 1/σ²
//    (σ = uncertainty_deg, at least min_uncertainty_deg), a SUSPECT side's
//    weight multiplied by suspect_weight; its uncertainty combines 1/Σw with
//    the weighted spread of the sides, so two disagreeing buds do not claim
//    more certainty than either. One usable side: that side alone
//    (left_used/right_used say which); none: valid = false.
//  - disagreement_deg is the wrapped |L − R| of the two sides' valid headings
//    when both are present (health aside), −1 otherwise.
//  - Flagging: when L − R (less the learnt bias below) stays beyond
//    flag_threshold_deg for flag_persist_s, the side that is inconsistent with
//    its gyro while the other is consistent is flagged (flagged_device) and
//    left out of the fused value. When both agree with their gyros (a
//    constant offset on one side is invisible to gyros) or neither does,
//    nothing is flagged: fusion cannot tell which is right and says so only
//    through disagreement_deg and the uncertainty. A flag ends when the sides
//    agree within unflag_threshold_deg for unflag_persist_s, or when the
//    flagged bud gets a new calibration version.
//
// Mounting yaw: each bud's x axis sits a few degrees off the head's facing
// direction. The fitter estimates that per bud (Calibration.facing_offset_deg,
// fitted against the phone, which the user faces) and the heading stage
// removes it (Heading.facing_heading_deg), which is what is fused here. What
// is left is the difference of the two estimates' errors, a small constant
// L − R bias. With learn_bias, fusion learns it slowly (bias_time_constant_s)
// while both sides are VALID, fresh, consistent with their gyros, unflagged
// and agree within unflag_threshold_deg, bounded by max_bias_deg, and removes
// half of it from each side: with equal weights the fused value is unchanged
// (the midpoint of the two), but the flag test compares the sides without the
// bias, and when one side drops out the other, shifted by half the bias,
// continues the two-sided value instead of stepping by half the bias. The
// bias belongs to the pair of calibrations; a refit moves it a little, which
// the slow estimate follows rather than forgets. Without learn_bias the sides are fused as they are: the fused
// value is still the midpoint, but it steps by half the residual bias when a
// side drops out and the flag threshold must cover the bias.
//
// Bad inputs (NaN, out-of-range values, time going backwards, malformed or
// mismatched ids) are rejected through the callback and counted.
#pragma once

#include "earmag/messages.hpp"
#include "earmag/domain/yaw_consistency.h"

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::fusion {

struct FusionOptions {
  domain::YawConsistency::Options yaw;   // the gyro-agreement tracker of each side
  double gyro_abs_threshold_deg = 5.0;
  double gyro_bias_allowance_dps = 0.75;
  double gyro_rel_threshold = 0.05;
  double gyro_memory_s = 10.0;       // a bad window this recent makes a side inconsistent
  double gyro_stale_s = 2.0;         // consistency needs a window ending this recently
  double max_skew_s = 0.2;           // the other side's heading must be this close in time
  double min_period_s = 0.0125;      // at most one fused heading per user per period (80 Hz)
  double suspect_weight = 0.25;
  double min_uncertainty_deg = 0.5;
  double flag_threshold_deg = 15.0;
  double flag_persist_s = 1.0;
  double flag_max_skew_s = 0.05;     // the flag test compares only near-simultaneous headings
  double unflag_threshold_deg = 7.5;
  double unflag_persist_s = 3.0;
  bool learn_bias = true;
  double bias_time_constant_s = 60.0;
  double max_bias_deg = 10.0;
  double max_accel_mps2 = 160.0;
  double max_gyro_radps = 35.0;
  uint32_t max_users = 1024;
  double user_idle_timeout_s = 600.0;
  uint32_t time_reset_after = 40;
};

class LrFusion {
 public:
  using Reject = std::function<void(const char* reason)>;
  LrFusion(FusionOptions options, Reject reject);

  // A fused heading for the heading's user, unless rate-limited or rejected.
  std::optional<msg::FusedHeading> on_heading(const msg::Heading& heading, int64_t now_ns);
  void on_health(const msg::CalibrationHealth& health, int64_t now_ns);
  void on_imu(const msg::ImuBatch& batch, int64_t now_ns);

  size_t user_count() const { return users_.size(); }
  // The learnt left − right bias of a user, degrees (0 if unknown).
  double bias_deg(const std::string& user_id) const;

 private:
  struct Side {
    explicit Side(const domain::YawConsistency::Options& o) : yaw(o) {}
    domain::YawConsistency yaw;
    bool has_heading = false;
    int64_t t = INT64_MIN;
    double facing_deg = 0;
    double uncertainty_deg = 180;
    bool valid = false;
    bool provisional = false;  // Heading.provisional
    uint32_t version = 0;
    uint32_t tracked_version = 0;
    bool health_known = false;
    msg::HealthState health = msg::HEALTH_VALID;
    uint32_t health_version = 0;
    int64_t last_window_ns = INT64_MIN;
    int64_t last_bad_ns = INT64_MIN;
    int64_t last_imu_ns = INT64_MIN;
    uint32_t heading_backwards_run = 0;
    uint32_t imu_backwards_run = 0;
  };
  struct User {
    explicit User(const domain::YawConsistency::Options& o) : left(o), right(o) {}
    Side left, right;
    int64_t last_output_ns = INT64_MIN;
    int64_t last_seen_ns = 0;
    double bias_deg = 0;
    int64_t last_bias_ns = INT64_MIN;
    int flagged = 0;  // 0 none, 1 left, 2 right
    uint32_t flagged_version = 0;
    int64_t disagree_since = INT64_MIN;
    int64_t agree_since = INT64_MIN;
  };

  User* user_for(const std::string& device_id, Side** side, int64_t now_ns);
  void drain_windows(Side& s);
  msg::HealthState effective_health(const Side& s) const;
  bool consistent(const Side& s, int64_t t) const;
  bool inconsistent(const Side& s, int64_t t) const;
  void update_flag(User& u, int64_t t);
  msg::FusedHeading fuse(const std::string& user_id, User& u, int64_t t, int64_t now_ns);

  FusionOptions o_;
  Reject reject_;
  std::map<std::string, User> users_;
};

}  // namespace earmag::fusion
