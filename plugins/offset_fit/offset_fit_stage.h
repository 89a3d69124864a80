// The offset_fit stage: per-device references -> robust fit -> calibration,
// with the paper's sanity check and the drift monitor's verdicts.
//
// What it does, per device ("<user>/<left|right>"):
//  - keeps the accepted references (rejected ones are counted and ignored),
//    at most max_references of them and none older than max_reference_age_s;
//    when full it evicts the older of the two references closest in heading,
//    because heading diversity is what makes the offsets observable and plain
//    first-in-first-out would let a user who always unlocks facing the same
//    way wash it out;
//  - from the first accepted reference, before any fit: a usable
//    PROVISIONAL calibration from that reference alone (one_reference.h,
//    with its heading sigma), committed when the second reference agrees
//    with it (the paper's sanity check); when they disagree it is withdrawn (usable false) and the
//    next reference, or the drift monitor's verdict on it, tells which was
//    bad (first_calibration.cpp has the states). At start a restored
//    committed calibration is such a provisional prior;
//  - after every accepted reference from the second, fits (offset_solver.h) what the
//    references can determine: the x/y offsets always; the facing offset φ
//    (bud heading minus phone heading, the mounting yaw) always, with its
//    prior N(φ₀, facing_offset_prior_sigma_deg²) — φ₀ the committed
//    calibration's, else 0 — so that until the references span enough
//    heading to separate φ from the offsets, the offsets' σ says so; R once
//    they span scale_ratio_min_spread_deg (and estimate_scale_ratio is on);
//    z when their gravity directions differ by min_gravity_spread_deg or the
//    field-magnitude residual is on. R or z with a predicted σ beyond its
//    limit is fixed again (at its prior) and the fit repeated, so a marginal
//    parameter never adds noise;
//  - over a narrow arc (span < min_heading_spread_deg) φ cannot be told from
//    the offsets. With narrow_arc_commit the fit then holds φ at its prior,
//    so the offsets take up the true mounting yaw: the facing heading
//    (what the phone references and lr_fusion fuses) is right across the arc
//    the references cover and drifts by at most about 2|φ|·sin(Δ/2) at Δ away
//    from it, while heading_deg reads the facing direction, not the bud's
//    own (off by the bud's mounting yaw). The calibration's reason says
//    "narrow arc"; the first fit over a wide arc replaces it. Without
//    narrow_arc_commit such a fit is not observable and nothing is published;
//  - judges the fit: observable (heading span ≥ min_heading_spread_deg unless
//    narrow_arc_commit, condition number ≤ max_condition_number, offset σ ≤
//    max_offset_sigma_ut),
//    RMS residual ≤ max_residual_deg, outliers ≤ max_outlier_fraction of the
//    references, the calibrated field's |B| and vertical component the same
//    at every reference within max_field_spread_ut (RMS), and the paper's
//    sanity check (§IV-C):
//    the freshly calibrated heading at the newest reference, less φ, agrees
//    with that reference's phone heading within sanity_threshold_deg;
//  - publishes COMMITTED when all hold. Otherwise the failure is counted
//    (fit_not_observable, sanity_check_failed, fit_residual_too_large) and:
//    an unobservable fit is never published (its offsets can be anything); a
//    device without a committed calibration gets a fit that fails only the
//    sanity or residual check as PROVISIONAL with the reason (headings stay
//    invalid, the operator sees why); a device with one keeps it (a new,
//    worse fit never replaces a good calibration), and
//    failed_checks_to_drop sanity or residual failures in a row mean the
//    offsets have moved (the paper's "drop the existing calibration"):
//    DROPPED, the references from before the first failure are forgotten
//    and fitting restarts;
//  - without a committed calibration, when all the references fail the
//    sanity or residual check, the longest run of the newest ones that
//    passes is taken and the older ones are forgotten (counted as
//    references_outdated_by_disagreement): offsets move in time, and before
//    a first calibration no drift monitor can say when;
//  - on CalibrationHealth INVALID for the calibration in force: DROPPED,
//    forgets the references up to the verdict's sample time, refits from the
//    newer ones;
//  - persists every publication and restores on start (calibration_book.h).
//
// The published calibration is offsets + R only: φ goes out as
// facing_offset_deg and never into the offsets (see offset_solver.h for why).
#pragma once

#include "calibration_book.h"
#include "earmag/domain/expected_field.h"
#include "fit_reference.h"
#include "offset_solver.h"
#include "one_reference.h"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::offset_fit {

enum class MagnitudeSource { kNone, kFixed, kWmm };

struct StageOptions {
  fit::ReferenceLimits limits;
  uint32_t max_references = 30;
  double max_reference_age_s = 6 * 3600.0;
  double max_clock_skew_s = 600.0;        // a reference this far in the host clock's future is implausible
  // The first fit: two references, whose headings, magnitudes and vertical
  // components (six equations) determine x, y and z with room for the checks
  // to fail; φ has its prior. The paper commits from two.
  uint32_t min_references = 2;
  // Before that, from the first reference alone (one_reference.h): a usable
  // PROVISIONAL calibration with the heading sigma its inputs allow, when
  // that sigma is within max_provisional_heading_sigma_deg.
  bool first_reference_provisional = true;
  double phone_heading_sigma_deg = 3.0;   // 1σ of a phone heading that reports no accuracy
  double reference_tilt_sigma_deg = 1.0;  // of a reference's up direction, about each level axis
  double inclination_sigma_deg = 1.0;     // of WMM's dip where the bud is (model error, local anomaly)
  double wmm_magnitude_sigma_ut = 5.0;    // of WMM's |B| where no phone measured it
  double unknown_scale_ratio_sigma = 0.03;  // R is held at 1 by one reference; ±5 % uniform: 0.029
  double max_provisional_heading_sigma_deg = 10.0;
  // Start warm: a calibration committed before a restart is republished as a
  // usable PROVISIONAL prior, its sigma the residual and restored_sigma_deg
  // added in squares, until a reference confirms it (it passes the in-force
  // check and the refit commits) or a reference or the drift monitor refutes it.
  bool restore_as_prior = true;
  double restored_sigma_deg = 5.0;
  double min_heading_spread_deg = 45.0;
  bool narrow_arc_commit = true;          // below the span: hold φ, commit the facing-direction fit
  // Over a narrow arc the offset along the field is fixed by the Earth's
  // magnitude and inclination alone (σ from their assumed 5 µT noise) and
  // turns the heading only ∝ sin(Δ) away from the arc: a looser bound.
  double narrow_arc_max_offset_sigma_ut = 4.0;
  // 1σ of a phone's |B| (its own calibration, the hand near it): > 0 lets a
  // narrow-arc fit use the phones' magnitudes instead of WMM's, weighted so.
  double phone_magnitude_sigma_ut = 2.0;
  bool estimate_facing_offset = true;
  double facing_offset_prior_sigma_deg = 3.0;  // ±5° uniform mounting yaws: σ 2.9°
  bool estimate_scale_ratio = true;
  double scale_ratio_min_spread_deg = 180.0;
  double min_gravity_spread_deg = 15.0;
  double max_condition_number = 30.0;
  double max_offset_sigma_ut = 2.0;
  double max_z_sigma_ut = 3.0;
  // ... or, looser, the heading its σ turns at the references' tilts.
  double max_z_heading_sigma_deg = 1.0;
  double max_scale_ratio_sigma = 0.015;
  double max_residual_deg = 5.0;
  double sanity_threshold_deg = 8.0;
  double max_outlier_fraction = 0.2;      // more outliers than this share: the references disagree
  // The calibrated |B| and vertical component of the references may spread
  // (RMS) this much: the Earth's field is one field (outdoors it changes by
  // far less over a walk; tilt and noise give a few tenths); references
  // taken under offsets that have since moved spread by several µT.
  double max_field_spread_ut = 2.0;
  // A first commit with z not determined (held at 0) only where an unknown z
  // of unknown_z_sigma_ut (hard-iron offsets are tens of µT) would turn the
  // references' headings by at most unknown_z_max_turn_deg.
  double unknown_z_sigma_ut = 20.0;
  double unknown_z_max_turn_deg = 4.0;
  uint32_t failed_checks_to_drop = 2;     // sanity/residual failures in a row that drop (0: never)
  MagnitudeSource magnitude = MagnitudeSource::kWmm;
  double expected_field_ut = 0;           // kFixed
  double magnitude_tolerance = 0.1;       // relative disagreement beyond which the magnitude is not trusted
  domain::FieldSource field_source;          // kWmm
  SolveOptions solver;                    // loss, bounds, weights; the estimate_* flags are set per fit
  uint32_t max_devices = 1024;
  std::string state_dir;                  // empty: no persistence
};

class OffsetFitStage {
 public:
  OffsetFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn);

  // Restores persisted devices (calibration, version, references). Call once,
  // before any input; returns how many devices were restored. With
  // restore_as_prior a restored COMMITTED calibration becomes a usable
  // PROVISIONAL prior (a new version, what in_force() then returns).
  size_t restore();

  // Each returns the calibrations to publish, in order.
  std::vector<msg::Calibration> on_reference(const msg::CalibrationReference& r, int64_t now_ns);
  std::vector<msg::Calibration> on_health(const msg::CalibrationHealth& h, int64_t now_ns);

  // Usable calibrations in force (COMMITTED or usable PROVISIONAL), for on_activate.
  std::vector<msg::Calibration> in_force() const { return book_.usable_calibrations(); }

  // Introspection for tests and diagnostics.
  size_t reference_count(const std::string& device_id) const;
  const SolveResult* last_fit(const std::string& device_id) const;
  const std::string* last_reason(const std::string& device_id) const;

 private:
  struct Device {
    std::vector<fit::Reference> refs;  // in sample-time order
    int64_t last_time_ns = INT64_MIN;
    uint32_t failed_checks = 0;  // sanity / residual failures in a row against a committed calibration
    bool magnitude_trusted = false;  // the committed fit was constrained by an agreeing field magnitude
    int64_t first_failure_time_ns = 0;
    std::optional<SolveResult> fit;
    std::string reason;
    // The committed calibration is commit_confirmed's mean of one-reference
    // calibrations: refreshed with every agreeing reference until a fit is observable.
    bool one_reference_average = false;
  };

  struct Judgement;
  struct FitPlan;
  struct FitAttempt;
  // Fits refs and judges the fit against the checks; publishes nothing.
  // count: whether to count what it distrusts (not for trial subsets).
  // The steps: fit_judgement.h.
  Judgement judge(const std::vector<fit::Reference>& refs, const msg::Calibration* cur, bool count);
  FitPlan plan_fit(const std::vector<fit::Reference>& refs, const msg::Calibration* cur);
  SolveOptions free_parameters(const FitPlan& plan, double magnitude_ut, double vertical_ut) const;
  FitAttempt fit_with(const std::vector<fit::Reference>& refs, const FitPlan& plan, double magnitude_ut,
                      double vertical_ut) const;
  // Whether the fit agrees with the magnitude it was constrained by; *note says how far off when not.
  bool magnitude_agrees(const FitPlan& plan, const SolveResult& res, std::string* note) const;
  std::string fit_summary(const FitPlan& plan, const FitAttempt& a, const std::string& magnitude_note) const;
  Device* device(const std::string& id);
  void prune(Device& d, int64_t now_ns);
  // Fits and decides; appends publications to out. Its steps below.
  void evaluate(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out);
  struct InForce {
    bool committed = false;  // a committed calibration is in force
    bool vouched = false;    // a usable PROVISIONAL one is
    bool in_force = false;   // either
    double off_deg = 0;      // its heading residual at the newest reference
    double limit_deg = 0;    // what it may be: sanity_threshold_deg plus its own residual
    bool agrees = true;      // |off_deg| <= limit_deg
  };
  InForce in_force_at_newest(const msg::Calibration* cur, const Device& d) const;
  void hold_to_the_calibration_in_force(const InForce& f, const Device& d, Judgement& j) const;
  bool settle_without_a_fit(const std::string& id, Device& d, const msg::Calibration* cur, const InForce& f,
                            const Judgement& j, int64_t now_ns, std::vector<msg::Calibration>& out);
  void publish_judgement(const std::string& id, Device& d, const msg::Calibration* cur, bool committed,
                         const Judgement& j, int64_t now_ns, std::vector<msg::Calibration>& out);
  void count_failed_check(const std::string& id, Device& d, const msg::Calibration& cur, const std::string& why,
                          int64_t now_ns, std::vector<msg::Calibration>& out);
  // The provisional calibration of a device whose only reference is d.refs.back().
  void publish_first_reference(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out);
  // Without a commit, when the references disagree: the newest run, or all
  // but one, that passes every check, adopted (older or outlying ones
  // forgotten). false when none does.
  bool adopt_agreeing_subset(Device& d, const msg::Calibration* cur, size_t min_refs, Judgement& j);
  // first_calibration.cpp: the one-reference calibration of r (PROVISIONAL,
  // usable when its sigma allows), or nullopt with why.
  std::optional<msg::Calibration> one_reference_candidate(const std::string& id, const fit::Reference& r,
                                                          std::string* why);
  // A one-reference calibration the newest reference confirmed while no fit
  // of the references is observable yet: committed as it is, when the
  // references agree on the field under it (false, and the reason, if not).
  // how: by what, for the reason.
  bool commit_confirmed(const std::string& id, Device& d, const msg::Calibration& confirmed, const std::string& how,
                        int64_t now_ns, std::vector<msg::Calibration>& out);
  // Without a usable calibration: the newest reference's own calibration,
  // when the previous reference agrees with it, committed with the
  // references that agree. false when they disagree.
  bool confirm_newest(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out);
  domain::ExpectedField expected_field(int64_t t_ns);
  nlohmann::json extra(const Device& d) const;

  StageOptions o_;
  fit::RejectFn reject_;
  fit::LogFn warn_;
  fit::CalibrationBook book_;
  std::map<std::string, Device> devices_;
  bool wmm_warned_ = false;
};

}  // namespace earmag::offset_fit
