// The `offset_fit` stage plugin: calibration references -> calibration.
// The rules live in offset_fit_stage.h and the math in offset_solver.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "offset_fit_stage.h"

#include <memory>

namespace earmag::offset_fit {
namespace {

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .integer("max_references", EARMAG_FIELD(max_references), 3, 1000, "",
                "References kept per device; when full, the older of the two closest in heading is evicted.")
        .number("max_reference_age_s", EARMAG_FIELD(max_reference_age_s), 60, 1e8, "s",
                "References older than this (host clock) are forgotten: offsets drift.")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<StageOptions>())
        .integer("min_references", EARMAG_FIELD(min_references), 2, 1000, "",
                "References before the first fit. Two give six equations (heading, |B| and vertical component each) for x, y and z: room for the residual and sanity checks to fail.")
        .flag("first_reference_provisional", EARMAG_FIELD(first_reference_provisional),
              "From the first reference alone (its phone heading and tilt, the phone's |B|, WMM's dip): a PROVISIONAL calibration headings may use, with the heading sigma its inputs allow.")
        .number("phone_heading_sigma_deg", EARMAG_FIELD(phone_heading_sigma_deg), 0, 90, "deg",
                "1-sigma of a phone heading whose accuracy the phone does not report.")
        .number("reference_tilt_sigma_deg", EARMAG_FIELD(reference_tilt_sigma_deg), 0, 45, "deg",
                "1-sigma of a reference's up direction about each level axis (one-reference sigma).")
        .number("inclination_sigma_deg", EARMAG_FIELD(inclination_sigma_deg), 0, 45, "deg",
                "1-sigma of WMM's inclination where the bud is (one-reference sigma).")
        .number("wmm_magnitude_sigma_ut", EARMAG_FIELD(wmm_magnitude_sigma_ut), 0, 100, "uT",
                "1-sigma of WMM's |B| when no phone measured it (one-reference sigma).")
        .number("unknown_scale_ratio_sigma", EARMAG_FIELD(unknown_scale_ratio_sigma), 0, 0.5, "",
                "1-sigma of the bud's R, held at 1 by one reference (one-reference sigma).")
        .number("max_provisional_heading_sigma_deg", EARMAG_FIELD(max_provisional_heading_sigma_deg), 0, 180, "deg",
                "A one-reference calibration with a larger heading sigma is published PROVISIONAL but not usable.")
        .flag("restore_as_prior", EARMAG_FIELD(restore_as_prior),
              "A committed calibration restored at start is a usable PROVISIONAL prior until a reference confirms it (commit) or a reference or the drift monitor refutes it.")
        .number("restored_sigma_deg", EARMAG_FIELD(restored_sigma_deg), 0, 180, "deg",
                "Added (in squares) to a restored prior's heading sigma: what may have changed while down.")
        .number("min_heading_spread_deg", EARMAG_FIELD(min_heading_spread_deg), 0, 360, "deg",
                "Smallest arc of phone headings containing all references that separates the facing offset from the offsets.")
        .flag("narrow_arc_commit", EARMAG_FIELD(narrow_arc_commit),
              "Below min_heading_spread_deg, hold the facing offset at its prior and commit (facing direction right near the references' headings); false: publish nothing until the span is reached.")
        .number("narrow_arc_max_offset_sigma_ut", EARMAG_FIELD(narrow_arc_max_offset_sigma_ut), 0.01, 1000, "uT",
                "max_offset_sigma_ut for a narrow-arc fit, whose along-field offset only the Earth's magnitude and inclination fix.")
        .number("phone_magnitude_sigma_ut", EARMAG_FIELD(phone_magnitude_sigma_ut), 0, 100, "uT",
                "1-sigma of a phone's |B|: a narrow-arc fit uses the phones' median |B| (local field) with this weight; 0: WMM's.")
        .flag("estimate_facing_offset", EARMAG_FIELD(estimate_facing_offset),
              "Estimate the bud's mounting yaw (bud heading minus phone heading) as a nuisance parameter.")
        .number("facing_offset_prior_sigma_deg", EARMAG_FIELD(facing_offset_prior_sigma_deg), 0, 45, "deg",
                "1-sigma prior of the facing offset around the committed one (else 0); 0: no prior.")
        .number("max_facing_offset_deg", EARMAG_FIELD(solver.max_facing_offset_deg), 0, 45, "deg",
                "Bound on |facing offset|.")
        .flag("estimate_scale_ratio", EARMAG_FIELD(estimate_scale_ratio),
              "Estimate the scale ratio R = S_y/S_x when the references span enough heading.")
        .number("scale_ratio_min_spread_deg", EARMAG_FIELD(scale_ratio_min_spread_deg), 0, 360, "deg",
                "Heading span needed before R is estimated (else R stays at its prior, 1 without a calibration).")
        .number("min_scale_ratio", EARMAG_FIELD(solver.min_scale_ratio), 0.5, 1.0, "",
                "Lower bound of R.")
        .number("max_scale_ratio", EARMAG_FIELD(solver.max_scale_ratio), 1.0, 2.0, "",
                "Upper bound of R.")
        .number("max_scale_ratio_sigma", EARMAG_FIELD(max_scale_ratio_sigma), 0.0001, 1, "",
                "An R predicted worse than this (1 sigma) is fixed at its prior and the fit repeated.")
        .number("min_gravity_spread_deg", EARMAG_FIELD(min_gravity_spread_deg), 0, 180, "deg",
                "Largest angle between references' gravity directions needed to estimate the z offset from headings.")
        .number("max_z_sigma_ut", EARMAG_FIELD(max_z_sigma_ut), 0.01, 1000, "uT",
                "A z offset predicted worse than this (1 sigma) is fixed at its prior and the fit repeated.")
        .number("max_z_heading_sigma_deg", EARMAG_FIELD(max_z_heading_sigma_deg), 0.0, 180.0, "deg",
                "A z offset with a larger sigma than max_z_sigma_ut stays estimated if that sigma turns the references' headings by at most this (a strong horizontal field, small tilts).")
        .number("max_condition_number", EARMAG_FIELD(max_condition_number), 1, 1e12, "",
                "Largest condition number of the column-normalised Jacobian for an observable (committable) fit.")
        .number("max_offset_sigma_ut", EARMAG_FIELD(max_offset_sigma_ut), 0.01, 1000, "uT",
                "Largest predicted 1-sigma error of the x/y offsets for an observable (committable) fit.")
        .number("max_offset_ut", EARMAG_FIELD(solver.max_offset_ut), 1, 1000, "uT",
                "Bound on each offset component.")
        .number("max_residual_deg", EARMAG_FIELD(max_residual_deg), 0.01, 180, "deg",
                "Largest RMS heading residual (inliers) for a commit.")
        .number("sanity_threshold_deg", EARMAG_FIELD(sanity_threshold_deg), 0.01, 180, "deg",
                "Sanity check: calibrated heading minus facing offset vs phone heading at the newest reference.")
        .number("max_outlier_fraction", EARMAG_FIELD(max_outlier_fraction), 0, 1, "",
                "Largest share of outlier references for a commit; more means the references disagree.")
        .number("max_field_spread_ut", EARMAG_FIELD(max_field_spread_ut), 0.1, 100.0, "uT",
                "RMS spread of the references' calibrated |B| and vertical field allowed in a fit; beyond it they were taken under different offsets (fit_residual_too_large).")
        .number("unknown_z_sigma_ut", EARMAG_FIELD(unknown_z_sigma_ut), 0.0, 500.0, "uT",
                "How far off a z offset nothing determined may be (hard-iron offsets are tens of uT).")
        .number("unknown_z_max_turn_deg", EARMAG_FIELD(unknown_z_max_turn_deg), 0.0, 180.0, "deg",
                "A first commit with z not determined (held at 0) only if unknown_z_sigma_ut of z would turn the references' headings by at most this (fit_not_observable otherwise).")
        .integer("failed_checks_to_drop", EARMAG_FIELD(failed_checks_to_drop), 0, 1000, "",
                "Sanity or residual check failures in a row that drop a committed calibration (0: never).")
        .choice("robust_loss", EARMAG_FIELD(solver.loss),
                {{"huber", RobustLoss::kHuber}, {"cauchy", RobustLoss::kCauchy}, {"none", RobustLoss::kNone}},
                "Robust loss.")
        .number("robust_loss_scale_deg", EARMAG_FIELD(solver.loss_scale_deg), 0.01, 180, "deg",
                "Scale of the robust loss: residuals beyond it are down-weighted.")
        .number("outlier_threshold_deg", EARMAG_FIELD(solver.outlier_threshold_deg), 0.01, 180, "deg",
                "References with a residual beyond this count as outliers, left out of residual_deg.")
        .number("reference_noise_deg", EARMAG_FIELD(solver.reference_noise_deg), 0.01, 90, "deg",
                "Expected 1-sigma heading error of one reference (phone alignment + compass), for parameter sigmas.")
        .choice("magnitude_source", EARMAG_FIELD(magnitude),
                {{"none", MagnitudeSource::kNone}, {"fixed", MagnitudeSource::kFixed}, {"wmm", MagnitudeSource::kWmm}},
                "Field-magnitude residual: none, fixed (expected_field_ut) or wmm (WMM2025 at the site).")
        .number("magnitude_tolerance", EARMAG_FIELD(magnitude_tolerance), 0.001, 1, "",
                "The magnitude residual is dropped when the fit's horizontal (wmm) or total (fixed) field differs from the expected one by more than this fraction (wrong location, anomaly, gain).")
        .number("expected_field_ut", EARMAG_FIELD(expected_field_ut), 0, 100, "uT",
                "Expected Earth field magnitude for magnitude_source fixed.")
        .number("magnitude_weight_deg_per_ut", EARMAG_FIELD(solver.magnitude_weight_deg_per_ut), 0, 100, "deg/uT",
                "Weight of a field-magnitude residual relative to a heading residual.")
        .host_group(domain::kSiteBlock, EARMAG_FIELD(field_source), wmm::site_params())
        .group("", EARMAG_FIELD(limits), fit::reference_limit_params())
        .integer("max_iterations", EARMAG_FIELD(solver.max_iterations), 1, 10000, "",
                "Solver iteration limit.")
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; references of further devices are rejected (too_many_devices).")
        .text("state_dir", EARMAG_FIELD(state_dir),
              "Directory for per-device state (JSON, atomic writes), e.g. /var/lib/earmag/offset_fit; empty: none.")
        .rule("magnitude_source fixed needs expected_field_ut > 0",
              [](const StageOptions& o) { return o.magnitude != MagnitudeSource::kFixed || o.expected_field_ut > 0; })
        .rule("min_scale_ratio must be below max_scale_ratio",
              [](const StageOptions& o) { return o.solver.min_scale_ratio < o.solver.max_scale_ratio; });

class OffsetFitPlugin : public fit::FitterPlugin<OffsetFitStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = kParams.read(p);
    start(ctx, o, "offset_fit");
  }
};

}  // namespace
}  // namespace earmag::offset_fit

EARMAG_PLUGIN(earmag::offset_fit::OffsetFitPlugin, "offset_fit", "1.0.0",
              "Robust tilt-aware Ceres fit of hard-iron offsets (and R, z, the bud's facing offset when "
              "observable) from phone heading references, with the paper's sanity check, drops on "
              "INVALID health and persisted calibrations.",
              earmag::offset_fit::kParams, earmag::fit::kFitterInputs, earmag::fit::kFitterOutputs)
