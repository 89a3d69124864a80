// The `sphere_fit` stage plugin: raw magnetometer samples -> calibration,
// without a phone. Rules in sphere_fit_stage.h, math in sphere_solver.h; this
// file declares parameters and ports and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "sphere_fit_stage.h"

#include <memory>

namespace earmag::sphere_fit {
namespace {

const earmag_param_decl kParams[] = {
    {"max_samples", EARMAG_PARAM_INT, "300", 20, 100000, "",
     "Spread-out samples kept per device; the oldest goes first."},
    {"min_samples", EARMAG_PARAM_INT, "60", 10, 100000, "", "No fit before a device has this many kept samples."},
    {"min_separation_ut", EARMAG_PARAM_DOUBLE, "4", 0, 100, "uT",
     "A sample is kept only this far from every kept one (coverage, not repetition)."},
    {"max_sample_age_s", EARMAG_PARAM_DOUBLE, "900", 1, 1e8, "s", "Kept samples older than this are forgotten."},
    {"refit_every", EARMAG_PARAM_INT, "10", 1, 100000, "", "Refit after this many newly kept samples."},
    {"republish_change_ut", EARMAG_PARAM_DOUBLE, "0.5", 0, 100, "uT",
     "A new fit is published only if the offset moved this much (or R by 0.005)."},
    {"max_residual_ut", EARMAG_PARAM_DOUBLE, "2", 0.01, 100, "uT", "Largest RMS distance from the fitted surface."},
    {"min_radius_ut", EARMAG_PARAM_DOUBLE, "15", 1, 1000, "uT", "Smallest plausible fitted field magnitude."},
    {"max_radius_ut", EARMAG_PARAM_DOUBLE, "100", 1, 1000, "uT", "Largest plausible fitted field magnitude."},
    {"min_coverage_eigenvalue", EARMAG_PARAM_DOUBLE, "0.02", 0, 0.34, "",
     "Smallest eigenvalue of the sample directions' covariance (full sphere 1/3, flat arc 0) to fit at all."},
    {"fit_scale_ratio", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Fit an axis-aligned ellipsoid (publishing R = S_y/S_x) when coverage allows."},
    {"ellipsoid_min_eigenvalue", EARMAG_PARAM_DOUBLE, "0.05", 0, 0.34, "",
     "Smallest direction eigenvalue for the ellipsoid (below it: sphere, R = 1)."},
    {"robust_loss_scale_ut", EARMAG_PARAM_DOUBLE, "1", 0, 100, "uT",
     "Huber scale of the geometric residual (0: plain least squares)."},
    {"skip_radio_active", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Ignore batches sent while the radio or audio was active (they carry the streaming offset)."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10, 100000, "uT",
     "Samples with a component beyond this are rejected."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e9, "s",
     "Samples further than this from the host clock are rejected (mag_time_implausible)."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; samples of further devices are rejected (too_many_devices)."},
    {"state_dir", EARMAG_PARAM_STRING, "", 1, 0, "",
     "Directory for per-device calibrations (JSON, atomic writes), e.g. /var/lib/earmag/sphere_fit; empty: none."},
};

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
    StageOptions o;
    o.max_samples = static_cast<uint32_t>(p.get_int("max_samples"));
    o.min_samples = static_cast<uint32_t>(p.get_int("min_samples"));
    o.min_separation_ut = p.get_double("min_separation_ut");
    o.max_sample_age_s = p.get_double("max_sample_age_s");
    o.refit_every = static_cast<uint32_t>(p.get_int("refit_every"));
    o.republish_change_ut = p.get_double("republish_change_ut");
    o.max_residual_ut = p.get_double("max_residual_ut");
    o.min_radius_ut = p.get_double("min_radius_ut");
    o.max_radius_ut = p.get_double("max_radius_ut");
    o.sphere.min_coverage_eigenvalue = p.get_double("min_coverage_eigenvalue");
    o.sphere.fit_gains = p.get_bool("fit_scale_ratio");
    o.sphere.ellipsoid_min_eigenvalue = p.get_double("ellipsoid_min_eigenvalue");
    o.sphere.loss_scale_ut = p.get_double("robust_loss_scale_ut");
    o.skip_radio_active = p.get_bool("skip_radio_active");
    o.max_field_ut = p.get_double("max_field_ut");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.state_dir = p.get_string("state_dir");
    if (o.min_samples > o.max_samples) throw sdk::ConfigError("min_samples must not exceed max_samples");
    if (o.min_radius_ut >= o.max_radius_ut) throw sdk::ConfigError("min_radius_ut must be below max_radius_ut");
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
