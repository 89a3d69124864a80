// The `fixed_heading_fit` stage plugin: one phone reference + WMM -> offsets
// (ArduPilot's fixed-yaw calibration). Rules in fixed_heading_stage.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "fixed_heading_stage.h"

#include <memory>

namespace earmag::fixed_heading_fit {
namespace {

const earmag_param_decl kParams[] = {
    {"latitude_deg", EARMAG_PARAM_DOUBLE, "52.2", -90, 90, "deg",
     "Gateway latitude for the WMM field (default: Cambridge UK, the simulator's; set it per site)."},
    {"longitude_deg", EARMAG_PARAM_DOUBLE, "0.12", -180, 180, "deg", "Gateway longitude for the WMM field."},
    {"altitude_km", EARMAG_PARAM_DOUBLE, "0", -1, 850, "km", "Gateway height above the WGS-84 ellipsoid."},
    {"decimal_year", EARMAG_PARAM_DOUBLE, "0", 0, 2100, "year",
     "Date for the WMM (e.g. 2026.5); 0 uses each reference's sample time."},
    {"facing_offset_deg", EARMAG_PARAM_DOUBLE, "0", -45, 45, "deg",
     "Bud heading minus phone (facing) heading assumed for the reference: the mounting yaw, if known."},
    {"require_confirmation", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Commit only when the candidate also predicts the previous reference's heading (sanity check)."},
    {"sanity_threshold_deg", EARMAG_PARAM_DOUBLE, "8", 0.01, 180, "deg",
     "Largest heading disagreement at the previous reference for a commit."},
    {"max_confirmation_age_s", EARMAG_PARAM_DOUBLE, "1800", 1, 1e8, "s",
     "A previous reference older than this cannot confirm a candidate."},
    {"max_reference_age_s", EARMAG_PARAM_DOUBLE, "21600", 60, 1e8, "s",
     "References older than this (host clock) are rejected (reference_stale)."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e9, "s",
     "A reference this far ahead of the host clock is rejected (reference_time_implausible)."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10, 100000, "uT",
     "References with a field component beyond this are rejected."},
    {"min_gravity_mps2", EARMAG_PARAM_DOUBLE, "4.9", 0, 9.8, "m/s^2",
     "References whose mean specific force is below this are rejected (not at rest)."},
    {"max_gravity_mps2", EARMAG_PARAM_DOUBLE, "14.7", 9.9, 200, "m/s^2",
     "References whose mean specific force is above this are rejected (not at rest)."},
    {"use_radio_active_references", EARMAG_PARAM_BOOL, "false", 1, 0, "",
     "Use references taken while the radio streamed (they carry its ~10 uT offset); else counted and ignored."},
    {"max_tilt_deg", EARMAG_PARAM_DOUBLE, "75", 10, 89, "deg",
     "References with the x axis beyond this from level are rejected."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; references of further devices are rejected (too_many_devices)."},
    {"state_dir", EARMAG_PARAM_STRING, "", 1, 0, "",
     "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/fixed_heading_fit; "
     "empty: none."},
};

const earmag_port_decl kInputs[] = {
    {"calibration/reference", "earmag::msg::CalibrationReference",
     "checked phone references per device (only accepted ones are used)"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts (INVALID drops)"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration", "earmag::msg::Calibration", "PROVISIONAL / COMMITTED / DROPPED calibration per device"},
};

class FixedHeadingPlugin : public fit::FitterPlugin<FixedHeadingStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.field_source.location = {p.get_double("latitude_deg"), p.get_double("longitude_deg"),
                               p.get_double("altitude_km")};
    o.field_source.decimal_year = p.get_double("decimal_year");
    o.facing_offset_deg = p.get_double("facing_offset_deg");
    o.require_confirmation = p.get_bool("require_confirmation");
    o.sanity_threshold_deg = p.get_double("sanity_threshold_deg");
    o.max_confirmation_age_s = p.get_double("max_confirmation_age_s");
    o.max_reference_age_s = p.get_double("max_reference_age_s");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    fit::read_reference_limits(p, o.limits);
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.state_dir = p.get_string("state_dir");
    // A date outside WMM2025's validity would refuse every reference: say so now.
    if (o.field_source.decimal_year > 0) {
      auto f = wmm::Model::wmm2025().evaluate(o.field_source.location, o.field_source.decimal_year);
      if (!f) throw sdk::ConfigError("decimal_year: " + f.error().message);
    }
    start(ctx, o, "fixed_heading_fit");
  }
};

}  // namespace
}  // namespace earmag::fixed_heading_fit

EARMAG_PLUGIN(earmag::fixed_heading_fit::FixedHeadingPlugin, "fixed_heading_fit", "1.0.0",
              "One-reference calibration (ArduPilot's fixed yaw): offsets = measured field minus the WMM field "
              "expected at the reference's tilt and phone heading; committed once a second reference agrees.",
              earmag::fixed_heading_fit::kParams, earmag::fixed_heading_fit::kInputs,
              earmag::fixed_heading_fit::kOutputs)
