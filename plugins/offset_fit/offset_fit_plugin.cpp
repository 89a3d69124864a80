// The `offset_fit` stage plugin: calibration references -> calibration.
// The rules live in offset_fit_stage.h and the math in offset_solver.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "offset_fit_stage.h"

#include <memory>

namespace earmag::offset_fit {
namespace {

const earmag_param_decl kParams[] = {
    {"max_references", EARMAG_PARAM_INT, "30", 3, 1000, "",
     "References kept per device; when full, the older of the two closest in heading is evicted."},
    {"max_reference_age_s", EARMAG_PARAM_DOUBLE, "21600", 60, 1e8, "s",
     "References older than this (host clock) are forgotten: offsets drift."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e9, "s",
     "A reference this far ahead of the host clock is rejected (reference_time_implausible)."},
    {"min_references", EARMAG_PARAM_INT, "2", 2, 1000, "",
     "References before the first fit. Two give six equations (heading, |B| and vertical component "
     "each) for x, y and z: room for the residual and sanity checks to fail."},
    {"first_reference_provisional", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "From the first reference alone (its phone heading and tilt, the phone's |B|, WMM's dip): a "
     "PROVISIONAL calibration headings may use, with the heading sigma its inputs allow."},
    {"phone_heading_sigma_deg", EARMAG_PARAM_DOUBLE, "3", 0, 90, "deg",
     "1-sigma of a phone heading whose accuracy the phone does not report."},
    {"reference_tilt_sigma_deg", EARMAG_PARAM_DOUBLE, "1", 0, 45, "deg",
     "1-sigma of a reference's up direction about each level axis (one-reference sigma)."},
    {"inclination_sigma_deg", EARMAG_PARAM_DOUBLE, "1", 0, 45, "deg",
     "1-sigma of WMM's inclination where the bud is (one-reference sigma)."},
    {"wmm_magnitude_sigma_ut", EARMAG_PARAM_DOUBLE, "5", 0, 100, "uT",
     "1-sigma of WMM's |B| when no phone measured it (one-reference sigma)."},
    {"unknown_scale_ratio_sigma", EARMAG_PARAM_DOUBLE, "0.03", 0, 0.5, "",
     "1-sigma of the bud's R, held at 1 by one reference (one-reference sigma)."},
    {"max_provisional_heading_sigma_deg", EARMAG_PARAM_DOUBLE, "10", 0, 180, "deg",
     "A one-reference calibration with a larger heading sigma is published PROVISIONAL but not usable."},
    {"restore_as_prior", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "A committed calibration restored at start is a usable PROVISIONAL prior until a reference "
     "confirms it (commit) or a reference or the drift monitor refutes it."},
    {"restored_sigma_deg", EARMAG_PARAM_DOUBLE, "5", 0, 180, "deg",
     "Added (in squares) to a restored prior's heading sigma: what may have changed while down."},
    {"min_heading_spread_deg", EARMAG_PARAM_DOUBLE, "45", 0, 360, "deg",
     "Smallest arc of phone headings containing all references that separates the facing offset from the offsets."},
    {"narrow_arc_commit", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Below min_heading_spread_deg, hold the facing offset at its prior and commit (facing direction right near "
     "the references' headings); false: publish nothing until the span is reached."},
    {"narrow_arc_max_offset_sigma_ut", EARMAG_PARAM_DOUBLE, "4", 0.01, 1000, "uT",
     "max_offset_sigma_ut for a narrow-arc fit, whose along-field offset only the Earth's magnitude and "
     "inclination fix."},
    {"phone_magnitude_sigma_ut", EARMAG_PARAM_DOUBLE, "2", 0, 100, "uT",
     "1-sigma of a phone's |B|: a narrow-arc fit uses the phones' median |B| (local field) with this weight; "
     "0: WMM's."},
    {"estimate_facing_offset", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Estimate the bud's mounting yaw (bud heading minus phone heading) as a nuisance parameter."},
    {"facing_offset_prior_sigma_deg", EARMAG_PARAM_DOUBLE, "3", 0, 45, "deg",
     "1-sigma prior of the facing offset around the committed one (else 0); 0: no prior."},
    {"max_facing_offset_deg", EARMAG_PARAM_DOUBLE, "10", 0, 45, "deg",
     "Bound on |facing offset|."},
    {"estimate_scale_ratio", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Estimate the scale ratio R = S_y/S_x when the references span enough heading."},
    {"scale_ratio_min_spread_deg", EARMAG_PARAM_DOUBLE, "180", 0, 360, "deg",
     "Heading span needed before R is estimated (else R stays at its prior, 1 without a calibration)."},
    {"min_scale_ratio", EARMAG_PARAM_DOUBLE, "0.8", 0.5, 1.0, "", "Lower bound of R."},
    {"max_scale_ratio", EARMAG_PARAM_DOUBLE, "1.25", 1.0, 2.0, "", "Upper bound of R."},
    {"max_scale_ratio_sigma", EARMAG_PARAM_DOUBLE, "0.015", 0.0001, 1, "",
     "An R predicted worse than this (1 sigma) is fixed at its prior and the fit repeated."},
    {"min_gravity_spread_deg", EARMAG_PARAM_DOUBLE, "15", 0, 180, "deg",
     "Largest angle between references' gravity directions needed to estimate the z offset from headings."},
    {"max_z_sigma_ut", EARMAG_PARAM_DOUBLE, "3", 0.01, 1000, "uT",
     "A z offset predicted worse than this (1 sigma) is fixed at its prior and the fit repeated."},
    {"max_z_heading_sigma_deg", EARMAG_PARAM_DOUBLE, "1", 0.0, 180.0, "deg",
     "A z offset with a larger sigma than max_z_sigma_ut stays estimated if that sigma turns the "
     "references' headings by at most this (a strong horizontal field, small tilts)."},
    {"max_condition_number", EARMAG_PARAM_DOUBLE, "30", 1, 1e12, "",
     "Largest condition number of the column-normalised Jacobian for an observable (committable) fit."},
    {"max_offset_sigma_ut", EARMAG_PARAM_DOUBLE, "2", 0.01, 1000, "uT",
     "Largest predicted 1-sigma error of the x/y offsets for an observable (committable) fit."},
    {"max_offset_ut", EARMAG_PARAM_DOUBLE, "500", 1, 1000, "uT", "Bound on each offset component."},
    {"max_residual_deg", EARMAG_PARAM_DOUBLE, "5", 0.01, 180, "deg",
     "Largest RMS heading residual (inliers) for a commit."},
    {"sanity_threshold_deg", EARMAG_PARAM_DOUBLE, "8", 0.01, 180, "deg",
     "Sanity check: calibrated heading minus facing offset vs phone heading at the newest reference."},
    {"max_outlier_fraction", EARMAG_PARAM_DOUBLE, "0.2", 0, 1, "",
     "Largest share of outlier references for a commit; more means the references disagree."},
    {"max_field_spread_ut", EARMAG_PARAM_DOUBLE, "2.0", 0.1, 100.0, "uT",
     "RMS spread of the references' calibrated |B| and vertical field allowed in a fit; beyond it "
     "they were taken under different offsets (fit_residual_too_large)."},
    {"unknown_z_sigma_ut", EARMAG_PARAM_DOUBLE, "20", 0.0, 500.0, "uT",
     "How far off a z offset nothing determined may be (hard-iron offsets are tens of uT)."},
    {"unknown_z_max_turn_deg", EARMAG_PARAM_DOUBLE, "4", 0.0, 180.0, "deg",
     "A first commit with z not determined (held at 0) only if unknown_z_sigma_ut of z would turn "
     "the references' headings by at most this (fit_not_observable otherwise)."},
    {"failed_checks_to_drop", EARMAG_PARAM_INT, "2", 0, 1000, "",
     "Sanity or residual check failures in a row that drop a committed calibration (0: never)."},
    {"robust_loss", EARMAG_PARAM_STRING, "huber", 1, 0, "", "Robust loss: huber, cauchy or none."},
    {"robust_loss_scale_deg", EARMAG_PARAM_DOUBLE, "3", 0.01, 180, "deg",
     "Scale of the robust loss: residuals beyond it are down-weighted."},
    {"outlier_threshold_deg", EARMAG_PARAM_DOUBLE, "10", 0.01, 180, "deg",
     "References with a residual beyond this count as outliers, left out of residual_deg."},
    {"reference_noise_deg", EARMAG_PARAM_DOUBLE, "2.5", 0.01, 90, "deg",
     "Expected 1-sigma heading error of one reference (phone alignment + compass), for parameter sigmas."},
    {"magnitude_source", EARMAG_PARAM_STRING, "wmm", 1, 0, "",
     "Field-magnitude residual: none, fixed (expected_field_ut) or wmm (WMM2025 at latitude/longitude)."},
    {"magnitude_tolerance", EARMAG_PARAM_DOUBLE, "0.1", 0.001, 1, "",
     "The magnitude residual is dropped when the fit's horizontal (wmm) or total (fixed) field differs from "
     "the expected one by more than this fraction (wrong location, anomaly, gain)."},
    {"expected_field_ut", EARMAG_PARAM_DOUBLE, "0", 0, 100, "uT",
     "Expected Earth field magnitude for magnitude_source fixed."},
    {"magnitude_weight_deg_per_ut", EARMAG_PARAM_DOUBLE, "0.5", 0, 100, "deg/uT",
     "Weight of a field-magnitude residual relative to a heading residual."},
    {"latitude_deg", EARMAG_PARAM_DOUBLE, "52.2", -90, 90, "deg",
     "Gateway latitude for magnitude_source wmm (default: Cambridge UK, the simulator's; set it per site)."},
    {"longitude_deg", EARMAG_PARAM_DOUBLE, "0.12", -180, 180, "deg", "Gateway longitude for magnitude_source wmm."},
    {"altitude_km", EARMAG_PARAM_DOUBLE, "0", -1, 850, "km", "Gateway height above the WGS-84 ellipsoid."},
    {"decimal_year", EARMAG_PARAM_DOUBLE, "0", 0, 2100, "year",
     "Date for the WMM (e.g. 2026.5); 0 uses each reference's sample time."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10, 100000, "uT",
     "References with a field component beyond this are rejected."},
    {"min_gravity_mps2", EARMAG_PARAM_DOUBLE, "4.9", 0, 9.8, "m/s^2",
     "References whose mean specific force is below this are rejected (not at rest)."},
    {"max_gravity_mps2", EARMAG_PARAM_DOUBLE, "14.7", 9.9, 200, "m/s^2",
     "References whose mean specific force is above this are rejected (not at rest)."},
    {"use_radio_active_references", EARMAG_PARAM_BOOL, "false", 1, 0, "",
     "Use references taken while the radio streamed (they carry its ~10 uT offset); else counted and ignored."},
    {"max_tilt_deg", EARMAG_PARAM_DOUBLE, "75", 10, 89, "deg",
     "References with the x axis beyond this from level are rejected (no heading)."},
    {"max_iterations", EARMAG_PARAM_INT, "100", 1, 10000, "", "Solver iteration limit."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; references of further devices are rejected (too_many_devices)."},
    {"state_dir", EARMAG_PARAM_STRING, "", 1, 0, "",
     "Directory for per-device state (JSON, atomic writes), e.g. /var/lib/earmag/offset_fit; empty: none."},
};

const earmag_port_decl kInputs[] = {
    {"calibration/reference", "earmag::msg::CalibrationReference",
     "checked phone references per device (only accepted ones are used)"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts (INVALID drops and refits)"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration", "earmag::msg::Calibration", "PROVISIONAL / COMMITTED / DROPPED calibration per device"},
};

RobustLoss parse_loss(const std::string& s) {
  if (s == "huber") return RobustLoss::kHuber;
  if (s == "cauchy") return RobustLoss::kCauchy;
  if (s == "none") return RobustLoss::kNone;
  throw sdk::ConfigError("robust_loss: '" + s + "' is not huber, cauchy or none");
}

MagnitudeSource parse_magnitude(const std::string& s) {
  if (s == "none") return MagnitudeSource::kNone;
  if (s == "fixed") return MagnitudeSource::kFixed;
  if (s == "wmm") return MagnitudeSource::kWmm;
  throw sdk::ConfigError("magnitude_source: '" + s + "' is not none, fixed or wmm");
}

class OffsetFitPlugin : public fit::FitterPlugin<OffsetFitStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.max_references = static_cast<uint32_t>(p.get_int("max_references"));
    o.max_reference_age_s = p.get_double("max_reference_age_s");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    o.min_references = static_cast<uint32_t>(p.get_int("min_references"));
    o.first_reference_provisional = p.get_bool("first_reference_provisional");
    o.phone_heading_sigma_deg = p.get_double("phone_heading_sigma_deg");
    o.reference_tilt_sigma_deg = p.get_double("reference_tilt_sigma_deg");
    o.inclination_sigma_deg = p.get_double("inclination_sigma_deg");
    o.wmm_magnitude_sigma_ut = p.get_double("wmm_magnitude_sigma_ut");
    o.unknown_scale_ratio_sigma = p.get_double("unknown_scale_ratio_sigma");
    o.max_provisional_heading_sigma_deg = p.get_double("max_provisional_heading_sigma_deg");
    o.restore_as_prior = p.get_bool("restore_as_prior");
    o.restored_sigma_deg = p.get_double("restored_sigma_deg");
    o.min_heading_spread_deg = p.get_double("min_heading_spread_deg");
    o.narrow_arc_commit = p.get_bool("narrow_arc_commit");
    o.narrow_arc_max_offset_sigma_ut = p.get_double("narrow_arc_max_offset_sigma_ut");
    o.phone_magnitude_sigma_ut = p.get_double("phone_magnitude_sigma_ut");
    o.estimate_facing_offset = p.get_bool("estimate_facing_offset");
    o.facing_offset_prior_sigma_deg = p.get_double("facing_offset_prior_sigma_deg");
    o.solver.max_facing_offset_deg = p.get_double("max_facing_offset_deg");
    o.estimate_scale_ratio = p.get_bool("estimate_scale_ratio");
    o.scale_ratio_min_spread_deg = p.get_double("scale_ratio_min_spread_deg");
    o.solver.min_scale_ratio = p.get_double("min_scale_ratio");
    o.solver.max_scale_ratio = p.get_double("max_scale_ratio");
    o.max_scale_ratio_sigma = p.get_double("max_scale_ratio_sigma");
    o.min_gravity_spread_deg = p.get_double("min_gravity_spread_deg");
    o.max_z_sigma_ut = p.get_double("max_z_sigma_ut");
    o.max_z_heading_sigma_deg = p.get_double("max_z_heading_sigma_deg");
    o.max_condition_number = p.get_double("max_condition_number");
    o.max_offset_sigma_ut = p.get_double("max_offset_sigma_ut");
    o.solver.max_offset_ut = p.get_double("max_offset_ut");
    o.max_residual_deg = p.get_double("max_residual_deg");
    o.sanity_threshold_deg = p.get_double("sanity_threshold_deg");
    o.max_outlier_fraction = p.get_double("max_outlier_fraction");
    o.max_field_spread_ut = p.get_double("max_field_spread_ut");
    o.unknown_z_sigma_ut = p.get_double("unknown_z_sigma_ut");
    o.unknown_z_max_turn_deg = p.get_double("unknown_z_max_turn_deg");
    o.failed_checks_to_drop = static_cast<uint32_t>(p.get_int("failed_checks_to_drop"));
    o.solver.loss = parse_loss(p.get_string("robust_loss"));
    o.solver.loss_scale_deg = p.get_double("robust_loss_scale_deg");
    o.solver.outlier_threshold_deg = p.get_double("outlier_threshold_deg");
    o.solver.reference_noise_deg = p.get_double("reference_noise_deg");
    o.magnitude = parse_magnitude(p.get_string("magnitude_source"));
    o.expected_field_ut = p.get_double("expected_field_ut");
    o.magnitude_tolerance = p.get_double("magnitude_tolerance");
    if (o.magnitude == MagnitudeSource::kFixed && !(o.expected_field_ut > 0))
      throw sdk::ConfigError("magnitude_source fixed needs expected_field_ut > 0");
    o.solver.magnitude_weight_deg_per_ut = p.get_double("magnitude_weight_deg_per_ut");
    o.field_source.location = {p.get_double("latitude_deg"), p.get_double("longitude_deg"),
                               p.get_double("altitude_km")};
    o.field_source.decimal_year = p.get_double("decimal_year");
    fit::read_reference_limits(p, o.limits);
    o.solver.max_iterations = static_cast<int>(p.get_int("max_iterations"));
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.state_dir = p.get_string("state_dir");
    if (o.solver.min_scale_ratio >= o.solver.max_scale_ratio)
      throw sdk::ConfigError("min_scale_ratio must be below max_scale_ratio");

    start(ctx, o, "offset_fit");
  }
};

}  // namespace
}  // namespace earmag::offset_fit

EARMAG_PLUGIN(earmag::offset_fit::OffsetFitPlugin, "offset_fit", "1.0.0",
              "Robust tilt-aware Ceres fit of hard-iron offsets (and R, z, the bud's facing offset when "
              "observable) from phone heading references, with the paper's sanity check, drops on "
              "INVALID health and persisted calibrations.",
              earmag::offset_fit::kParams, earmag::offset_fit::kInputs, earmag::offset_fit::kOutputs)
