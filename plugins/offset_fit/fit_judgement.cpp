// The judgement of one fit (fit_judgement.h): plan, free parameters and
// solve, magnitude policy, commit checks.
#include "fit_judgement.h"

#include "calibration_checks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace earmag::offset_fit {
namespace {

// Largest change of a reference's heading (deg) when the z offset of the
// fit moves by z_sigma_ut: what holding an unknown z at 0 can cost at the
// references' tilts.
double unknown_z_turn_deg(const std::vector<fit::Reference>& refs, const SolveResult& res, double z_sigma_ut) {
  double worst = 0;
  for (const double sign : {1.0, -1.0}) {  // not symmetric: the field's vertical part adds on one side
    domain::FieldCalibration moved = res.calibration;
    moved.offset_ut.z() += sign * z_sigma_ut;
    for (const auto& r : refs) {
      const double turn = std::abs(domain::angle_diff_deg(heading_residual_deg(r, moved, res.facing_offset_deg),
                                                           heading_residual_deg(r, res.calibration, res.facing_offset_deg)));
      if (!std::isfinite(turn)) return std::numeric_limits<double>::infinity();  // no heading there: unknown
      worst = std::max(worst, turn);
    }
  }
  return worst;
}

// --- The commit checks: each names one way a converged fit is not a
// calibration, in the order their verdicts take precedence.

struct Verdict {
  Failure failure;
  std::string why;
};
// What the plan decided that the checks read (the plan itself is the stage's).
struct PlanFacts {
  size_t n;
  double spread;
  bool narrow, hold_phi, committed;
};
struct Evidence {
  const std::vector<fit::Reference>& refs;
  const PlanFacts plan;
  const SolveOptions& so;
  const SolveResult& res;
  const StageOptions& o;
  const std::string& fixed_note;
  const std::string& magnitude_note;
};
using Check = std::optional<Verdict> (*)(const Evidence&);

std::optional<Verdict> headings_span_an_arc(const Evidence& e) {
  if (!(e.plan.narrow && !e.plan.hold_phi)) return std::nullopt;
  return Verdict{Failure::kNotObservable, fit::format("not observable: heading span %.1f < %.1f deg", e.plan.spread,
                                                      e.o.min_heading_spread_deg)};
}

// Over a narrow arc the headings say nothing about the offset along the
// field; without a trusted magnitude (and z free) nothing else does.
std::optional<Verdict> narrow_arc_has_a_trusted_magnitude(const Evidence& e) {
  if (!(e.plan.hold_phi && !(e.so.expected_field_ut > 0 && e.so.estimate_z))) return std::nullopt;
  return Verdict{Failure::kNotObservable,
                 fit::format("not observable: heading span %.1f < %.1f deg and no trusted field magnitude",
                             e.plan.spread, e.o.min_heading_spread_deg)};
}

// z held at 0 is a guess, not a prior: a tilted bud turns its heading by
// the z offset's projection on the horizontal (10 deg for 20 uT at 10 deg
// of roll where the horizontal field is 19 uT), which references at about
// one tilt cannot show. Where the horizontal field is strong (near the
// magnetic equator) the same z turns headings little, and the guess may stand.
std::optional<Verdict> an_unknown_z_costs_little(const Evidence& e) {
  if (e.so.estimate_z || e.plan.committed) return std::nullopt;
  const double z_turn = unknown_z_turn_deg(e.refs, e.res, e.o.unknown_z_sigma_ut);
  if (z_turn <= e.o.unknown_z_max_turn_deg) return std::nullopt;
  return Verdict{Failure::kNotObservable,
                 fit::format("not observable: z offset not determined%s%s; an unknown z (%.0f uT) would turn the "
                             "headings by up to %.1f deg (limit %.1f)",
                             e.fixed_note.c_str(), e.magnitude_note.c_str(), e.o.unknown_z_sigma_ut, z_turn,
                             e.o.unknown_z_max_turn_deg)};
}

std::optional<Verdict> well_conditioned(const Evidence& e) {
  if (e.res.condition_number <= e.o.max_condition_number) return std::nullopt;
  return Verdict{Failure::kNotObservable, fit::format("not observable: condition number %.3g > %.3g",
                                                      e.res.condition_number, e.o.max_condition_number)};
}

std::optional<Verdict> offsets_determined(const Evidence& e) {
  const double offset_sigma = std::max(e.res.sigma(kOffsetX), e.res.sigma(kOffsetY));
  const double limit = e.plan.hold_phi ? e.o.narrow_arc_max_offset_sigma_ut : e.o.max_offset_sigma_ut;
  if (offset_sigma <= limit) return std::nullopt;
  return Verdict{Failure::kNotObservable,
                 fit::format("not observable: offset sigma %.2g > %.2g uT", offset_sigma, limit)};
}

// The paper's sanity check: the newest reference agrees with the fit.
std::optional<Verdict> newest_reference_agrees(const Evidence& e) {
  const double latest = e.res.residuals_deg.back();
  if (std::abs(latest) <= e.o.sanity_threshold_deg) return std::nullopt;
  return Verdict{Failure::kSanity, fit::format("sanity check failed: %.1f deg at the newest reference", latest)};
}

std::optional<Verdict> residual_small(const Evidence& e) {
  if (e.res.rms_deg <= e.o.max_residual_deg) return std::nullopt;
  return Verdict{Failure::kResidual, fit::format("residual too large: %.1f deg rms", e.res.rms_deg)};
}

// The robust loss tolerates a bad reference or two; when many disagree
// the references describe more than one calibration.
std::optional<Verdict> few_outliers(const Evidence& e) {
  if (e.res.outliers <= e.o.max_outlier_fraction * static_cast<double>(e.plan.n)) return std::nullopt;
  return Verdict{Failure::kResidual, fit::format("too many outliers: %d of %zu", e.res.outliers, e.plan.n)};
}

// A bud sits in an ear with a few degrees of yaw; a fit that needs three
// times the prior's spread of it is bending to references that disagree
// (offsets moved between them), not measuring a mounting.
std::optional<Verdict> facing_offset_plausible(const Evidence& e) {
  if (!(e.so.estimate_facing_offset && e.o.facing_offset_prior_sigma_deg > 0)) return std::nullopt;
  const bool within_prior =
      std::abs(e.res.facing_offset_deg - e.so.prior_facing_offset_deg) <= 3.0 * e.o.facing_offset_prior_sigma_deg;
  const bool at_bound = std::abs(e.res.facing_offset_deg) >= e.so.max_facing_offset_deg - 0.05;
  if (within_prior && !at_bound) return std::nullopt;
  return Verdict{Failure::kResidual,
                 fit::format("facing offset %.1f deg beyond 3 sigma of its prior (%.1f +- %.1f) or at its bound: "
                             "the references disagree",
                             e.res.facing_offset_deg, e.so.prior_facing_offset_deg, e.o.facing_offset_prior_sigma_deg)};
}

// Under one calibration every reference sees the same Earth's field: the
// same |B| and the same vertical component. Headings alone cannot tell
// references taken under two sets of offsets apart when there are hardly
// more of them than unknowns (a few references either side of a creep fit
// well enough); the field they calibrate to can.
std::optional<Verdict> references_agree_on_the_field(const Evidence& e) {
  const FieldSpread f = field_spread(e.refs, e.res.calibration);
  if (std::max(f.total_ut, f.vertical_ut) <= e.o.max_field_spread_ut) return std::nullopt;
  return Verdict{Failure::kResidual,
                 fit::format("references disagree on the field: |B| spread %.1f, vertical %.1f uT (limit %.1f)",
                             f.total_ut, f.vertical_ut, e.o.max_field_spread_ut)};
}

constexpr Check kCommitChecks[] = {
    headings_span_an_arc,   narrow_arc_has_a_trusted_magnitude, an_unknown_z_costs_little, well_conditioned,
    offsets_determined,     newest_reference_agrees,            residual_small,            few_outliers,
    facing_offset_plausible, references_agree_on_the_field,
};

}  // namespace

OffsetFitStage::FitPlan OffsetFitStage::plan_fit(const std::vector<fit::Reference>& refs, const msg::Calibration* cur) {
  FitPlan p;
  p.n = refs.size();
  std::vector<double> headings;
  std::vector<Eigen::Vector3d> ups;
  for (const auto& r : refs) {
    headings.push_back(r.phone_heading_deg);
    ups.push_back(r.up);
  }
  p.spread = fit::heading_span_deg(headings);
  p.gravity_spread = fit::max_pairwise_angle_deg(ups);
  p.narrow = p.spread < o_.min_heading_spread_deg;
  p.hold_phi = p.narrow && o_.narrow_arc_commit;
  p.field = expected_field(refs.back().sample_time_ns);

  p.committed = cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED;
  p.base = o_.solver;
  // A committed calibration is the best prior for what this fit cannot
  // determine (z at one tilt, R, φ); after a drop nothing is known.
  p.base.prior_offset_ut = p.committed ? Eigen::Vector3d(cur->offset_x_ut(), cur->offset_y_ut(), cur->offset_z_ut())
                                       : Eigen::Vector3d::Zero();
  p.base.prior_scale_ratio = p.committed ? cur->scale_ratio() : 1.0;
  p.base.prior_facing_offset_deg = p.committed ? cur->facing_offset_deg() : 0.0;

  // Over a narrow arc the magnitude decides the offset along the field, so
  // the field there matters more than the model's: the phone measured it at
  // every reference (reference_checks held it within field_tolerance of
  // WMM). Its median, with WMM's inclination, and weighted by how well a
  // phone knows it; elsewhere WMM, whose agreement the magnitude policy tests.
  p.magnitude_ut = p.field.total_ut;
  p.vertical_ut = p.field.horizontal_ut > 0 ? -p.field.down_ut : std::numeric_limits<double>::quiet_NaN();
  if (p.hold_phi && o_.phone_magnitude_sigma_ut > 0 && p.field.total_ut > 0) {
    std::vector<double> pf;
    for (const auto& r : refs)
      if (r.phone_field_ut > 0) pf.push_back(r.phone_field_ut);
    if (pf.size() == refs.size()) {
      std::nth_element(pf.begin(), pf.begin() + static_cast<long>(pf.size() / 2), pf.end());
      const double local = pf[pf.size() / 2];
      p.vertical_ut *= local / p.field.total_ut;
      p.magnitude_ut = local;
      p.phone_magnitude = true;
    }
  }
  return p;
}

SolveOptions OffsetFitStage::free_parameters(const FitPlan& plan, double magnitude_ut, double vertical_ut) const {
  SolveOptions so = plan.base;
  so.expected_field_ut = magnitude_ut;
  so.expected_vertical_ut = vertical_ut;
  so.estimate_z = false;
  so.estimate_scale_ratio = false;
  // Keep at least two more equations than unknowns, so residuals mean
  // something: one heading per reference, and its |B| and vertical
  // component when the field residuals are on (without them a
  // committed-looking fit could hold z at an uninformed prior of 0 while
  // its tilt makes z turn the heading). Two references so give six.
  int unknowns = 2;
  const int per_reference = 1 + (magnitude_ut > 0 ? 1 : 0) + (magnitude_ut > 0 && std::isfinite(vertical_ut) ? 1 : 0);
  const int equations = static_cast<int>(plan.n) * per_reference;
  auto room = [&] { return equations >= unknowns + 2; };
  // φ has its prior, so it is always free, but it still takes information:
  // it counts as an unknown when deciding what else the references can carry.
  so.estimate_facing_offset = o_.estimate_facing_offset && !plan.hold_phi;
  // Over a narrow arc the headings fix only the offset across the field:
  // the Earth's magnitude and vertical component must fix the rest.
  if (plan.phone_magnitude) so.magnitude_weight_deg_per_ut = o_.solver.reference_noise_deg / o_.phone_magnitude_sigma_ut;
  // The Earth's vertical component is known as well as its magnitude and
  // pins z at any tilt and latitude (near the magnetic equator, where the
  // field is nearly horizontal, the magnitude alone hardly does).
  so.vertical_weight_deg_per_ut = magnitude_ut > 0 && std::isfinite(vertical_ut) ? so.magnitude_weight_deg_per_ut : 0.0;
  so.facing_offset_prior_sigma_deg = o_.facing_offset_prior_sigma_deg;
  if (so.estimate_facing_offset) ++unknowns;
  if ((plan.gravity_spread >= o_.min_gravity_spread_deg || magnitude_ut > 0) && room()) {
    so.estimate_z = true;
    ++unknowns;
  }
  // The magnitude constrains mostly z; with z held, a magnitude the held z
  // cannot meet would only drag x and y.
  if (!so.estimate_z) so.expected_field_ut = so.vertical_weight_deg_per_ut = 0;
  if (o_.estimate_scale_ratio && plan.spread >= o_.scale_ratio_min_spread_deg && room()) {
    so.estimate_scale_ratio = true;
    ++unknowns;
  }
  return so;
}

// Solves, and while a free optional parameter is worse determined than its
// limit fixes the worst one and solves again.
OffsetFitStage::FitAttempt OffsetFitStage::fit_with(const std::vector<fit::Reference>& refs, const FitPlan& plan,
                                                    double magnitude_ut, double vertical_ut) const {
  FitAttempt a;
  a.so = free_parameters(plan, magnitude_ut, vertical_ut);
  SolveOptions& so = a.so;
  std::string fixed;
  for (int round = 0; round < 4; ++round) {
    a.res = solve(refs, so);
    if (!a.res.converged) break;
    struct Candidate { bool* flag; int index; double limit; const char* name; };
    const Candidate candidates[] = {
        {&so.estimate_scale_ratio, kScaleRatio, o_.max_scale_ratio_sigma, "R"},
        {&so.estimate_z, kOffsetZ, o_.max_z_sigma_ut, "z"},
    };
    const Candidate* worst = nullptr;
    double worst_ratio = 1.0;
    for (const auto& c : candidates) {
      if (!*c.flag) continue;
      // Over a narrow arc z is what the magnitude and vertical pin: holding
      // it would leave the offset along the field to nothing at all.
      if (plan.hold_phi && c.index == kOffsetZ) continue;
      double limit = c.limit;
      if (c.index == kOffsetZ) {
        // Where z hardly turns a heading (a strong horizontal field, small
        // tilts) a loosely determined z still beats z held at a guess:
        // what counts is the heading its sigma costs at these references.
        const double per_ut = unknown_z_turn_deg(refs, a.res, 1.0);
        if (per_ut > 0) limit = std::max(limit, o_.max_z_heading_sigma_deg / per_ut);
      }
      const double ratio = a.res.sigma(c.index) / limit;
      if (!(ratio <= worst_ratio)) {  // NaN or infinite σ counts as worst
        worst = &c;
        worst_ratio = std::isfinite(ratio) ? ratio : 1e300;
      }
    }
    if (worst == nullptr) break;
    *worst->flag = false;
    fixed += std::string(fixed.empty() ? "" : ",") + worst->name;
    if (!so.estimate_z && so.expected_field_ut > 0) {
      so.expected_field_ut = so.vertical_weight_deg_per_ut = 0;  // as in free_parameters
      // Without the field residuals only the headings are equations: R
      // stays free only if they still leave two to spare.
      const int heading_unknowns = 2 + (so.estimate_facing_offset ? 1 : 0) + 1;
      if (so.estimate_scale_ratio && static_cast<int>(plan.n) < heading_unknowns + 2) {
        so.estimate_scale_ratio = false;
        fixed += ",R";
      }
    }
  }
  a.fixed_note = fixed.empty() ? "" : " (fixed " + fixed + ")";
  return a;
}

// The magnitude is trusted only if the fit agrees with it where the
// headings, not the magnitude, decide: the horizontal field, which WMM also
// predicts (for a fixed magnitude only the total can be compared). A gateway
// configured for another place, a magnetic anomaly or a gain far from 1 shows
// here; the constraint is then dropped rather than allowed to bend z.
// (Rescaling it instead would be right for a gain error only: another place
// also has another inclination.)
bool OffsetFitStage::magnitude_agrees(const FitPlan& plan, const SolveResult& res, std::string* note) const {
  const bool horizontal = plan.field.horizontal_ut > 0;
  const double measured = horizontal ? res.mean_horizontal_ut : res.mean_total_ut;
  // With the phones' |B| the expectation is theirs, at WMM's inclination.
  const double local = plan.phone_magnitude ? plan.magnitude_ut / plan.field.total_ut : 1.0;
  const double expected = (horizontal ? plan.field.horizontal_ut : plan.field.total_ut) * local;
  if (std::abs(measured - expected) <= o_.magnitude_tolerance * expected) return true;
  *note = fit::format(" (magnitude off: %s %.1f vs %.1f uT)", horizontal ? "H" : "F", measured, expected);
  return false;
}

std::string OffsetFitStage::fit_summary(const FitPlan& plan, const FitAttempt& a,
                                        const std::string& magnitude_note) const {
  std::string estimated = "xy";
  if (a.so.estimate_z) estimated += ",z";
  if (a.so.estimate_scale_ratio) estimated += ",R";
  if (a.so.estimate_facing_offset) estimated += ",phi";
  return fit::format("%zu refs, span %.0f deg, rms %.2f deg, %d outl, phi %.1f deg, fit %s", plan.n, plan.spread,
                     a.res.rms_deg, a.res.outliers, a.res.facing_offset_deg, estimated.c_str()) +
         a.fixed_note + magnitude_note +
         (plan.hold_phi ? fit::format("; narrow arc (< %.0f deg): phi held, offsets give the facing direction%s",
                                      o_.min_heading_spread_deg, plan.phone_magnitude ? ", phone |B|" : "")
                        : std::string());
}

OffsetFitStage::Judgement OffsetFitStage::judge(const std::vector<fit::Reference>& refs, const msg::Calibration* cur,
                                                bool count) {
  Judgement j;
  const FitPlan plan = plan_fit(refs, cur);
  FitAttempt a = fit_with(refs, plan, plan.magnitude_ut, plan.vertical_ut);
  std::string magnitude_note;
  // Only a fit whose offsets the headings determine can judge the magnitude.
  // (Also when z was fixed again for its sigma: a magnitude no offset can meet
  // is why z was ill-determined.)
  if (a.res.converged && plan.magnitude_ut > 0 && (!plan.narrow || plan.hold_phi)) {
    if (magnitude_agrees(plan, a.res, &magnitude_note)) {
      j.magnitude_trusted = true;
    } else {
      if (count) reject_("magnitude_distrusted");
      a = fit_with(refs, plan, 0.0, std::numeric_limits<double>::quiet_NaN());
    }
  }
  j.res = a.res;
  j.so = a.so;
  if (!a.res.converged) {
    j.failure = Failure::kFitFailed;
    j.why = "fit failed: " + a.res.message;
    return j;
  }
  const Evidence e{refs, {plan.n, plan.spread, plan.narrow, plan.hold_phi, plan.committed}, a.so, a.res, o_,
                   a.fixed_note, magnitude_note};
  for (const Check check : kCommitChecks) {
    if (auto v = check(e)) {
      j.failure = v->failure;
      j.why = v->why;
      break;
    }
  }
  j.summary = fit_summary(plan, a, magnitude_note);
  j.spread = plan.spread;
  return j;
}

}  // namespace earmag::offset_fit
