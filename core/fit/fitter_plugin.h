// The SDK wiring every phone-reference fitter shares (offset_fit, paper_fit,
// fixed_heading_fit): the reference limits they all read from their
// parameters, and the plugin body that restores stored calibrations, reads
// references and health, publishes calibrations and republishes the
// committed ones on activation. A fitter's own plugin only builds its stage
// options and calls start().
#pragma once

#include "earmag/plugin.hpp"
#include "fit_reference.h"

#include <memory>
#include <string>

namespace earmag::fit {

// The ReferenceLimits parameters, declared alike by every fitter.
inline void read_reference_limits(const sdk::Params& p, ReferenceLimits& limits) {
  limits.max_field_ut = p.get_double("max_field_ut");
  limits.min_gravity_mps2 = p.get_double("min_gravity_mps2");
  limits.max_gravity_mps2 = p.get_double("max_gravity_mps2");
  limits.max_tilt_deg = p.get_double("max_tilt_deg");
  limits.accept_radio_active = p.get_bool("use_radio_active_references");
}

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
