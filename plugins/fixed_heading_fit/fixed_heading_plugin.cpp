// The `fixed_heading_fit` stage plugin: one phone reference + WMM -> offsets
// (ArduPilot's fixed-yaw calibration). Rules in fixed_heading_stage.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "fixed_heading_stage.h"

#include <memory>

namespace earmag::fixed_heading_fit {
namespace {

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .host_group(domain::kSiteBlock, EARMAG_FIELD(field_source), wmm::site_params())
        .number("facing_offset_deg", EARMAG_FIELD(facing_offset_deg), -45, 45, "deg",
                "Bud heading minus phone (facing) heading assumed for the reference: the mounting yaw, if known.")
        .flag("require_confirmation", EARMAG_FIELD(require_confirmation),
              "Commit only when the candidate also predicts the previous reference's heading (sanity check).")
        .number("sanity_threshold_deg", EARMAG_FIELD(sanity_threshold_deg), 0.01, 180, "deg",
                "Largest heading disagreement at the previous reference for a commit.")
        .number("max_confirmation_age_s", EARMAG_FIELD(max_confirmation_age_s), 1, 1e8, "s",
                "A previous reference older than this cannot confirm a candidate.")
        .number("max_reference_age_s", EARMAG_FIELD(max_reference_age_s), 60, 1e8, "s",
                "References older than this (host clock) are rejected (reference_stale).")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<StageOptions>())
        .group("", EARMAG_FIELD(limits), fit::reference_limit_params())
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; references of further devices are rejected (too_many_devices).")
        .text("state_dir", EARMAG_FIELD(state_dir),
              "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/fixed_heading_fit; empty: none.");

class FixedHeadingPlugin : public fit::FitterPlugin<FixedHeadingStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = kParams.read(p);
    start(ctx, o, "fixed_heading_fit");
  }
};

}  // namespace
}  // namespace earmag::fixed_heading_fit

EARMAG_PLUGIN(earmag::fixed_heading_fit::FixedHeadingPlugin, "fixed_heading_fit", "1.0.0",
              "One-reference calibration (ArduPilot's fixed yaw): offsets = measured field minus the WMM field "
              "expected at the reference's tilt and phone heading; committed once a second reference agrees.",
              earmag::fixed_heading_fit::kParams, earmag::fit::kFitterInputs, earmag::fit::kFitterOutputs)
