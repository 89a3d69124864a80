// The `paper_fit` stage plugin: the paper's two-offset linear fit (eq. 2)
// with its sanity check, as a baseline. Rules in paper_fit_stage.h; this file
// declares parameters and ports and wires the stage to the host.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "paper_fit_stage.h"

#include <memory>

namespace earmag::paper_fit {
namespace {

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .integer("min_references", EARMAG_FIELD(min_references), 2, 1000, "",
                "References needed before solving eq. (2) (the paper: k >= 2).")
        .integer("max_references", EARMAG_FIELD(max_references), 2, 1000, "",
                "References kept per device; the oldest goes first.")
        .number("max_reference_age_s", EARMAG_FIELD(max_reference_age_s), 60, 1e8, "s",
                "References older than this (host clock) are forgotten.")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<StageOptions>())
        .number("min_heading_spread_deg", EARMAG_FIELD(min_heading_spread_deg), 0, 360, "deg",
                "References closer in heading than this give parallel eq. (2) lines: no solution.")
        .number("sanity_threshold_deg", EARMAG_FIELD(sanity_threshold_deg), 0.01, 180, "deg",
                "Sanity check: calibrated heading vs phone heading at the newest reference, for a commit.")
        .group("", EARMAG_FIELD(limits), fit::reference_limit_params())
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; references of further devices are rejected (too_many_devices).")
        .text("state_dir", EARMAG_FIELD(state_dir),
              "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/paper_fit; empty: none.")
        .rule("min_references must not exceed max_references",
              [](const StageOptions& o) { return !(o.min_references > o.max_references); });

class PaperFitPlugin : public fit::FitterPlugin<PaperFitStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = kParams.read(p);
    start(ctx, o, "paper_fit");
  }
};

}  // namespace
}  // namespace earmag::paper_fit

EARMAG_PLUGIN(earmag::paper_fit::PaperFitPlugin, "paper_fit", "1.0.0",
              "The paper's calibration: two offsets (x, y), R = 1, level, linear least squares on eq. (2) "
              "over k >= 2 phone references, committed after the sanity check.",
              earmag::paper_fit::kParams, earmag::fit::kFitterInputs, earmag::fit::kFitterOutputs)
