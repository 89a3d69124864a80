// The `interference_fit` stage plugin: raw magnetometer + IMU (+ the heading
// stage's gyro bias) -> calibration/interference per device. The rules live
// in interference_fit_stage.h; this file declares parameters and ports, wires
// the stage to the host and keeps the models across restarts.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "interference_fit_stage.h"
#include "interference_state_file.h"

#include <memory>
#include <vector>

namespace earmag::interference {
namespace {

// The stage's options and what only the plugin uses (where models persist).
struct PluginOptions : StageOptions {
  std::string state_dir;
};

const sdk::ParamSchema<PluginOptions> kParams =
    sdk::ParamSchema<PluginOptions>()
        .number("pre_s", EARMAG_FIELD(pre_s), 0.5, 30.0, "s",
                "Field before an audio edge the fit uses.")
        .number("post_s", EARMAG_FIELD(post_s), 2.0, 120.0, "s",
                "Transient after an edge the fit uses (several build/recovery time constants).")
        .number("min_post_s", EARMAG_FIELD(min_post_s), 1.0, 120.0, "s",
                "An edge cut shorter than this by the next one is skipped (edge_too_short).")
        .number("early_check_s", EARMAG_FIELD(early_check_s), 0.5, 60.0, "s",
                "This long after an edge an identified model is checked against the window so far; a clear disagreement withdraws it at once.")
        .number("max_edge_rms_ut", EARMAG_FIELD(max_edge_rms_ut), 0.1, 100.0, "uT",
                "An edge's fit leaving more than this per axis is not evidence (edge_residual_high).")
        .number("max_edge_systematic_ut", EARMAG_FIELD(max_edge_systematic_ut), 0.01, 100.0, "uT",
                "An edge whose fit leaves more than this per axis after a 1 s running mean (a shape the model misses, not noise) is not evidence (edge_shape_mismatch).")
        .number("max_edge_sigma_ut", EARMAG_FIELD(max_edge_sigma_ut), 0.01, 100.0, "uT",
                "An edge whose offset is less certain than this (1-sigma) is not evidence.")
        .number("max_offset_ut", EARMAG_FIELD(max_offset_ut), 1.0, 1000.0, "uT",
                "An offset beyond this is not the bud's radio (edge_offset_too_large).")
        .number("min_offset_ut", EARMAG_FIELD(min_offset_ut), 0.0, 100.0, "uT",
                "An offset below this is no interference worth a model (edge_offset_too_small).")
        .number("max_rotation_deg", EARMAG_FIELD(max_rotation_deg), 1.0, 3600.0, "deg",
                "An edge over which the head turned more than this is skipped (the gyro's scale error grows).")
        .integer("min_edges", EARMAG_FIELD(min_edges), 1, 100, "",
                "Agreeing edges that identify a new profile: one clean edge (its fit passes every check) is enough; the next edge confirms it or withdraws it.")
        .integer("max_edges", EARMAG_FIELD(max_edges), 1, 1000, "",
                "Edges kept as evidence per profile, and edges no profile explains yet (the newest).")
        .integer("max_profiles", EARMAG_FIELD(max_profiles), 1, 64, "",
                "Interference profiles kept per device (music players, calls); the least recently used goes.")
        .number("agree_ut", EARMAG_FIELD(agree_ut), 0.0, 100.0, "uT",
                "Absolute part of the tolerance between an edge and the model (plus twice the edge's sigma).")
        .number("agree_fraction", EARMAG_FIELD(agree_fraction), 0.0, 1.0, "",
                "Relative part of that tolerance, times the model's offset.")
        .number("min_volume_spread", EARMAG_FIELD(min_volume_spread), 0.0, 1.0, "",
                "Edges at volumes this far apart (and at least three) give the audio part its own slope in volume.")
        .number("min_tau_s", EARMAG_FIELD(fit.min_tau_s), 0.01, 100.0, "s",
                "Shortest time constant searched.")
        .number("max_tau_s", EARMAG_FIELD(fit.max_tau_s), 0.1, 1000.0, "s",
                "Longest time constant searched.")
        .number("fits_per_device_s", EARMAG_FIELD(fits_per_device_s), 0.01, 100.0, "1/s",
                "Fit budget: edge fits (about 1 ms each, an early check 0.4 ms) earned per second of each device's samples; fits beyond the budget wait in order, so many buds' edges falling due together delay their models instead of stalling the inputs.")
        .number("fit_burst", EARMAG_FIELD(fit_burst), 1.0, 1e6, "",
                "Fits the budget holds at most: this many falling due together run at once.")
        .number("max_fit_wait_s", EARMAG_FIELD(max_fit_wait_s), 1.0, 3600.0, "s",
                "A fit that has waited longer than this (sample time) is dropped (edge_fit_backlog); a device keeps at most this much more of its samples than its windows need.")
        .text("state_dir", EARMAG_FIELD(state_dir),
              "Directory the identified models are kept in across restarts (one JSON file per device); empty: not kept.")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::field_limit_params<PluginOptions>())
        .number("max_gyro_radps", EARMAG_FIELD(max_gyro_radps), 1.0, 1000.0, "rad/s",
                "Gyro rates beyond this are rejected.")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<PluginOptions>())
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; samples of further devices are rejected (too_many_devices).")
        .number("device_idle_timeout_s", EARMAG_FIELD(device_idle_timeout_s), 1, 1e7, "s",
                "When the table is full, a device silent this long makes room for a new one.")
        .rule("interference_fit: min_post_s must not exceed post_s",
              [](const PluginOptions& o) { return o.min_post_s <= o.post_s; })
        .rule("interference_fit: early_check_s must be below post_s",
              [](const PluginOptions& o) { return o.early_check_s < o.post_s; })
        .rule("interference_fit: max_tau_s must be at least 4 x min_tau_s",
              [](const PluginOptions& o) { return o.fit.min_tau_s * 4 <= o.fit.max_tau_s; })
        .rule("interference_fit: min_edges must not exceed max_edges",
              [](const PluginOptions& o) { return o.min_edges <= o.max_edges; });

const earmag_port_decl kInputs[] = {
    {"raw/mag", "earmag::msg::MagBatch", "the raw field and the radio/audio flags per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "the gyro: the head's rotation over an edge"},
    {"orientation", "earmag::msg::Orientation", "the heading stage's gyro bias estimate"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration/interference", "earmag::msg::InterferenceModel",
     "per device: the radio/audio offset, its volume part and time constants, IDENTIFIED or UNKNOWN"},
};

class InterferenceFitPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const PluginOptions o = kParams.read(p);

    ctx_ = &ctx;
    stage_ = std::make_unique<InterferenceFitStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    files_ = std::make_unique<StateFiles>(o.state_dir, [&ctx](const char* r) { ctx.reject(r); },
                                          [&ctx](const std::string& m) { ctx.log(EARMAG_LOG_WARN, m); });
    out_ = ctx.advertise<msg::InterferenceModel>("calibration/interference");
    // Restored now, published at activation (the host does not deliver before).
    for (const auto& m : files_->load_all()) stage_->restore(m, ctx.now_ns());
    stage_->take();
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      stage_->on_mag(m, ctx_->now_ns());
      flush();
    });
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      stage_->on_imu(m, ctx_->now_ns());
    });
    ctx.subscribe<msg::Orientation>("orientation", [this](const msg::Orientation& m, const sdk::SampleInfo&) {
      stage_->on_orientation(m, ctx_->now_ns());
    });
  }

 // The models in force (restored ones after a restart, the current ones after
  // a deactivate/activate cycle), published as the stage starts; not written
  // back: disk already has them.
  void on_activate() override {
    for (const auto& m : stage_->in_force()) out_.publish(m);
  }

 private:
  void flush() {
    for (const auto& m : stage_->take()) {
      out_.publish(m);
      files_->save(m);
    }
  }

  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<InterferenceFitStage> stage_;
  std::unique_ptr<StateFiles> files_;
  sdk::Publisher<msg::InterferenceModel> out_;
};

}  // namespace
}  // namespace earmag::interference

EARMAG_PLUGIN(earmag::interference::InterferenceFitPlugin, "interference_fit", "1.0.0",
              "Learns each earbud's radio/audio interference (paper III-B) at the edges where its audio starts "
              "or stops, the head's rotation removed with the gyro, and publishes the model the heading stage "
              "subtracts while the earbuds play.",
              earmag::interference::kParams, earmag::interference::kInputs, earmag::interference::kOutputs)
