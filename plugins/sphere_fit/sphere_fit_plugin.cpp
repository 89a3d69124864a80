// The `sphere_fit` stage plugin: raw magnetometer samples -> calibration,
// without a phone. Rules in sphere_fit_stage.h, math in sphere_solver.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "sphere_fit_stage.h"

#include <memory>

namespace earmag::sphere_fit {
namespace {

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .integer("max_samples", EARMAG_FIELD(max_samples), 20, 100000, "",
                "Spread-out samples kept per device; the oldest goes first.")
        .integer("min_samples", EARMAG_FIELD(min_samples), 10, 100000, "",
                "No fit before a device has this many kept samples.")
        .number("min_separation_ut", EARMAG_FIELD(min_separation_ut), 0, 100, "uT",
                "A sample is kept only this far from every kept one (coverage, not repetition).")
        .number("max_sample_age_s", EARMAG_FIELD(max_sample_age_s), 1, 1e8, "s",
                "Kept samples older than this are forgotten.")
        .integer("refit_every", EARMAG_FIELD(refit_every), 1, 100000, "",
                "Refit after this many newly kept samples.")
        .number("republish_change_ut", EARMAG_FIELD(republish_change_ut), 0, 100, "uT",
                "A new fit is published only if the offset moved this much (or R by 0.005).")
        .number("max_residual_ut", EARMAG_FIELD(max_residual_ut), 0.01, 100, "uT",
                "Largest RMS distance from the fitted surface.")
        .number("min_radius_ut", EARMAG_FIELD(min_radius_ut), 1, 1000, "uT",
                "Smallest plausible fitted field magnitude.")
        .number("max_radius_ut", EARMAG_FIELD(max_radius_ut), 1, 1000, "uT",
                "Largest plausible fitted field magnitude.")
        .number("min_coverage_eigenvalue", EARMAG_FIELD(sphere.min_coverage_eigenvalue), 0, 0.34, "",
                "Smallest eigenvalue of the sample directions' covariance (full sphere 1/3, flat arc 0) to fit at all.")
        .flag("fit_scale_ratio", EARMAG_FIELD(sphere.fit_gains),
              "Fit an axis-aligned ellipsoid (publishing R = S_y/S_x) when coverage allows.")
        .number("ellipsoid_min_eigenvalue", EARMAG_FIELD(sphere.ellipsoid_min_eigenvalue), 0, 0.34, "",
                "Smallest direction eigenvalue for the ellipsoid (below it: sphere, R = 1).")
        .number("robust_loss_scale_ut", EARMAG_FIELD(sphere.loss_scale_ut), 0, 100, "uT",
                "Huber scale of the geometric residual (0: plain least squares).")
        .flag("skip_radio_active", EARMAG_FIELD(skip_radio_active),
              "Ignore batches sent while the radio or audio was active (they carry the streaming offset).")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::field_limit_params<StageOptions>())
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<StageOptions>())
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; samples of further devices are rejected (too_many_devices).")
        .text("state_dir", EARMAG_FIELD(state_dir),
              "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/sphere_fit; empty: none.")
        .rule("min_samples must not exceed max_samples",
              [](const StageOptions& o) { return o.min_samples <= o.max_samples; })
        .rule("min_radius_ut must be below max_radius_ut",
              [](const StageOptions& o) { return o.min_radius_ut < o.max_radius_ut; });

const earmag_port_decl kInputs[] = {
    {"raw/mag", "earmag::msg::MagBatch", "raw magnetometer batches per device"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts (INVALID drops)"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration", "earmag::msg::Calibration", "COMMITTED / DROPPED calibration per device"},
};

class SphereFitPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = kParams.read(p);
    ctx_ = &ctx;
    stage_ = std::make_unique<SphereFitStage>(
        o, [&ctx](const char* r) { ctx.reject(r); }, [&ctx](const std::string& m) { ctx.log_warn(m); });
    const size_t restored = stage_->restore();
    if (!o.state_dir.empty())
      ctx.log_info("sphere_fit: restored " + std::to_string(restored) + " device(s) from " + o.state_dir);
    out_ = ctx.advertise<msg::Calibration>("calibration");
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      for (const auto& c : stage_->on_mag(m, ctx_->now_ns())) out_.publish(c);
    });
    ctx.subscribe<msg::CalibrationHealth>(
        "calibration/health", [this](const msg::CalibrationHealth& m, const sdk::SampleInfo&) {
          for (const auto& c : stage_->on_health(m, ctx_->now_ns())) out_.publish(c);
        });
  }

  void on_activate() override {
    for (const auto& c : stage_->in_force()) out_.publish(c);
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<SphereFitStage> stage_;
  sdk::Publisher<msg::Calibration> out_;
};

}  // namespace
}  // namespace earmag::sphere_fit

EARMAG_PLUGIN(earmag::sphere_fit::SphereFitPlugin, "sphere_fit", "1.0.0",
              "Phone-free calibration: hard-iron offsets (and R) from a sphere / ellipsoid fit of well-spread raw "
              "magnetometer samples, refused when the samples' directions do not cover enough of the sphere.",
              earmag::sphere_fit::kParams, earmag::sphere_fit::kInputs, earmag::sphere_fit::kOutputs)
