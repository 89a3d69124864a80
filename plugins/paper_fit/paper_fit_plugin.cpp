// The `paper_fit` stage plugin: the paper's two-offset linear fit (eq. 2)
// with its sanity check, as a baseline. Rules in paper_fit_stage.h; this file
// declares parameters and ports and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "fitter_plugin.h"
#include "paper_fit_stage.h"

#include <memory>

namespace earmag::paper_fit {
namespace {

const earmag_param_decl kParams[] = {
    {"min_references", EARMAG_PARAM_INT, "2", 2, 1000, "",
     "References needed before solving eq. (2) (the paper: k >= 2)."},
    {"max_references", EARMAG_PARAM_INT, "20", 2, 1000, "",
     "References kept per device; the oldest goes first."},
    {"max_reference_age_s", EARMAG_PARAM_DOUBLE, "21600", 60, 1e8, "s",
     "References older than this (host clock) are forgotten."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e9, "s",
     "A reference this far ahead of the host clock is rejected (reference_time_implausible)."},
    {"min_heading_spread_deg", EARMAG_PARAM_DOUBLE, "10", 0, 360, "deg",
     "References closer in heading than this give parallel eq. (2) lines: no solution."},
    {"sanity_threshold_deg", EARMAG_PARAM_DOUBLE, "10", 0.01, 180, "deg",
     "Sanity check: calibrated heading vs phone heading at the newest reference, for a commit."},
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
     "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/paper_fit; empty: none."},
};

const earmag_port_decl kInputs[] = {
    {"calibration/reference", "earmag::msg::CalibrationReference",
     "checked phone references per device (only accepted ones are used)"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts (INVALID drops and refits)"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration", "earmag::msg::Calibration", "PROVISIONAL / COMMITTED / DROPPED calibration per device"},
};

class PaperFitPlugin : public fit::FitterPlugin<PaperFitStage> {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.min_references = static_cast<uint32_t>(p.get_int("min_references"));
    o.max_references = static_cast<uint32_t>(p.get_int("max_references"));
    o.max_reference_age_s = p.get_double("max_reference_age_s");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    o.min_heading_spread_deg = p.get_double("min_heading_spread_deg");
    o.sanity_threshold_deg = p.get_double("sanity_threshold_deg");
    fit::read_reference_limits(p, o.limits);
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.state_dir = p.get_string("state_dir");
    if (o.min_references > o.max_references)
      throw sdk::ConfigError("min_references must not exceed max_references");
    start(ctx, o, "paper_fit");
  }
};

}  // namespace
}  // namespace earmag::paper_fit

EARMAG_PLUGIN(earmag::paper_fit::PaperFitPlugin, "paper_fit", "1.0.0",
              "The paper's calibration: two offsets (x, y), R = 1, level, linear least squares on eq. (2) "
              "over k >= 2 phone references, committed after the sanity check.",
              earmag::paper_fit::kParams, earmag::paper_fit::kInputs, earmag::paper_fit::kOutputs)
