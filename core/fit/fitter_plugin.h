// The SDK wiring every phone-reference fitter shares (offset_fit, paper_fit,
// fixed_heading_fit): the reference limits they all read from their
// parameters, and the plugin body that restores stored calibrations, reads
// references and health, publishes calibrations and republishes the
// committed ones on activation. A fitter's own plugin only builds its stage
// options and calls start().
#pragma once

#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "fit_reference.h"

#include <memory>
#include <string>

namespace earmag::fit {

// The ReferenceLimits parameters, declared once for every fitter (a fitter's
// schema takes them with .group("", EARMAG_FIELD(limits), reference_limit_params())),
// the field limit the host's limits: block's.
inline sdk::ParamSchema<ReferenceLimits> reference_limit_params() {
  return sdk::ParamSchema<ReferenceLimits>()
      .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::field_limit_params<ReferenceLimits>())
      .number("min_gravity_mps2", EARMAG_FIELD(min_gravity_mps2), 0, 9.8, "m/s^2",
              "References whose mean specific force is below this are rejected (not at rest).")
      .number("max_gravity_mps2", EARMAG_FIELD(max_gravity_mps2), 9.9, 200, "m/s^2",
              "References whose mean specific force is above this are rejected (not at rest).")
      .flag("use_radio_active_references", EARMAG_FIELD(accept_radio_active),
            "Use references taken while the radio streamed (they carry its ~10 uT offset); else counted and ignored.")
      .number("max_tilt_deg", EARMAG_FIELD(max_tilt_deg), 10, 89, "deg",
              "References with the x axis beyond this from level are rejected.");
}

// Every phone-reference fitter's ports: references in, health verdicts in, calibrations out.
inline constexpr earmag_port_decl kFitterInputs[] = {
    {"calibration/reference", "earmag::msg::CalibrationReference",
     "checked phone references per device (only accepted ones are used)"},
    {"calibration/health", "earmag::msg::CalibrationHealth",
     "drift monitor verdicts (INVALID drops the calibration; a fitter that refits starts again)"},
};
inline constexpr earmag_port_decl kFitterOutputs[] = {
    {"calibration", "earmag::msg::Calibration", "PROVISIONAL / COMMITTED / DROPPED calibration per device"},
};

// Stage: constructed from (options, reject, warn); restore(), on_reference(),
// on_health() and in_force() return what to publish.
template <typename Stage>
class FitterPlugin : public sdk::Plugin {
 public:
  // Republishes the calibrations in force: restored ones after a restart,
  // or the current ones after a deactivate/activate cycle.
  void on_activate() override {
    for (const auto& c : stage_->in_force()) out_.publish(c);
  }

 protected:
  template <typename Options>
  void start(sdk::Context& ctx, const Options& o, const std::string& name) {
    ctx_ = &ctx;
    stage_ = std::make_unique<Stage>(
        o, [&ctx](const char* r) { ctx.reject(r); }, [&ctx](const std::string& m) { ctx.log_warn(m); });
    const size_t restored = stage_->restore();
    if (!o.state_dir.empty())
      ctx.log_info(name + ": restored " + std::to_string(restored) + " device(s) from " + o.state_dir);
    out_ = ctx.advertise<msg::Calibration>("calibration");
    ctx.subscribe<msg::CalibrationReference>(
        "calibration/reference", [this](const msg::CalibrationReference& m, const sdk::SampleInfo&) {
          for (const auto& c : stage_->on_reference(m, ctx_->now_ns())) out_.publish(c);
        });
    ctx.subscribe<msg::CalibrationHealth>(
        "calibration/health", [this](const msg::CalibrationHealth& m, const sdk::SampleInfo&) {
          for (const auto& c : stage_->on_health(m, ctx_->now_ns())) out_.publish(c);
        });
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<Stage> stage_;
  sdk::Publisher<msg::Calibration> out_;
};

}  // namespace earmag::fit
