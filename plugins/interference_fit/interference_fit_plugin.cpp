// The `interference_fit` stage plugin: raw magnetometer + IMU (+ the heading
// stage's gyro bias) -> calibration/interference per device. The rules live
// in interference_fit_stage.h; this file declares parameters and ports, wires
// the stage to the host and keeps the models across restarts.
#include "earmag/plugin.hpp"
#include "interference_fit_stage.h"
#include "interference_state_file.h"

#include <memory>
#include <vector>

namespace earmag::interference {
namespace {

const earmag_param_decl kParams[] = {
    {"pre_s", EARMAG_PARAM_DOUBLE, "2.0", 0.5, 30.0, "s", "Field before an audio edge the fit uses."},
    {"post_s", EARMAG_PARAM_DOUBLE, "10.0", 2.0, 120.0, "s",
     "Transient after an edge the fit uses (several build/recovery time constants)."},
    {"min_post_s", EARMAG_PARAM_DOUBLE, "6.0", 1.0, 120.0, "s",
     "An edge cut shorter than this by the next one is skipped (edge_too_short)."},
    {"early_check_s", EARMAG_PARAM_DOUBLE, "3.0", 0.5, 60.0, "s",
     "This long after an edge an identified model is checked against the window so far; "
     "a clear disagreement withdraws it at once."},
    {"max_edge_rms_ut", EARMAG_PARAM_DOUBLE, "2.5", 0.1, 100.0, "uT",
     "An edge's fit leaving more than this per axis is not evidence (edge_residual_high)."},
    {"max_edge_systematic_ut", EARMAG_PARAM_DOUBLE, "0.3", 0.01, 100.0, "uT",
     "An edge whose fit leaves more than this per axis after a 1 s running mean (a shape the model misses, "
     "not noise) is not evidence (edge_shape_mismatch)."},
    {"max_edge_sigma_ut", EARMAG_PARAM_DOUBLE, "1.5", 0.01, 100.0, "uT",
     "An edge whose offset is less certain than this (1-sigma) is not evidence."},
    {"max_offset_ut", EARMAG_PARAM_DOUBLE, "60", 1.0, 1000.0, "uT",
     "An offset beyond this is not the bud's radio (edge_offset_too_large)."},
    {"min_offset_ut", EARMAG_PARAM_DOUBLE, "0.5", 0.0, 100.0, "uT",
     "An offset below this is no interference worth a model (edge_offset_too_small)."},
    {"max_rotation_deg", EARMAG_PARAM_DOUBLE, "180", 1.0, 3600.0, "deg",
     "An edge over which the head turned more than this is skipped (the gyro's scale error grows)."},
    {"min_edges", EARMAG_PARAM_INT, "1", 1, 100, "",
     "Agreeing edges that identify a new profile: one clean edge (its fit passes every check) is enough; "
     "the next edge confirms it or withdraws it."},
    {"max_edges", EARMAG_PARAM_INT, "8", 1, 1000, "",
     "Edges kept as evidence per profile, and edges no profile explains yet (the newest)."},
    {"max_profiles", EARMAG_PARAM_INT, "4", 1, 64, "",
     "Interference profiles kept per device (music players, calls); the least recently used goes."},
    {"agree_ut", EARMAG_PARAM_DOUBLE, "2.0", 0.0, 100.0, "uT",
     "Absolute part of the tolerance between an edge and the model (plus twice the edge's sigma)."},
    {"agree_fraction", EARMAG_PARAM_DOUBLE, "0.2", 0.0, 1.0, "",
     "Relative part of that tolerance, times the model's offset."},
    {"min_volume_spread", EARMAG_PARAM_DOUBLE, "0.3", 0.0, 1.0, "",
     "Edges at volumes this far apart (and at least three) give the audio part its own slope in volume."},
    {"min_tau_s", EARMAG_PARAM_DOUBLE, "0.1", 0.01, 100.0, "s", "Shortest time constant searched."},
    {"max_tau_s", EARMAG_PARAM_DOUBLE, "20", 0.1, 1000.0, "s", "Longest time constant searched."},
    {"state_dir", EARMAG_PARAM_STRING, "", 1, 0, "",
     "Directory the identified models are kept in across restarts (one JSON file per device); "
     "empty: not kept."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10.0, 100000.0, "uT",
     "Magnetometer components beyond this are rejected as not a reading."},
    {"max_gyro_radps", EARMAG_PARAM_DOUBLE, "35", 1.0, 1000.0, "rad/s", "Gyro rates beyond this are rejected."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e9, "s",
     "Samples whose time is further than this from the host clock are rejected."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; samples of further devices are rejected (too_many_devices)."},
    {"device_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e7, "s",
     "When the table is full, a device silent this long makes room for a new one."},
};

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
    StageOptions o;
    o.pre_s = p.get_double("pre_s");
    o.post_s = p.get_double("post_s");
    o.min_post_s = p.get_double("min_post_s");
    o.early_check_s = p.get_double("early_check_s");
    o.max_edge_rms_ut = p.get_double("max_edge_rms_ut");
    o.max_edge_systematic_ut = p.get_double("max_edge_systematic_ut");
    o.max_edge_sigma_ut = p.get_double("max_edge_sigma_ut");
    o.max_offset_ut = p.get_double("max_offset_ut");
    o.min_offset_ut = p.get_double("min_offset_ut");
    o.max_rotation_deg = p.get_double("max_rotation_deg");
    o.min_edges = static_cast<uint32_t>(p.get_int("min_edges"));
    o.max_edges = static_cast<uint32_t>(p.get_int("max_edges"));
    o.max_profiles = static_cast<uint32_t>(p.get_int("max_profiles"));
    o.agree_ut = p.get_double("agree_ut");
    o.agree_fraction = p.get_double("agree_fraction");
    o.min_volume_spread = p.get_double("min_volume_spread");
    o.fit.min_tau_s = p.get_double("min_tau_s");
    o.fit.max_tau_s = p.get_double("max_tau_s");
    o.max_field_ut = p.get_double("max_field_ut");
    o.max_gyro_radps = p.get_double("max_gyro_radps");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.device_idle_timeout_s = p.get_double("device_idle_timeout_s");
    if (o.min_post_s > o.post_s) throw sdk::ConfigError("interference_fit: min_post_s must not exceed post_s");
    if (o.early_check_s >= o.post_s)
      throw sdk::ConfigError("interference_fit: early_check_s must be below post_s");
    if (o.fit.min_tau_s * 4 > o.fit.max_tau_s)
      throw sdk::ConfigError("interference_fit: max_tau_s must be at least 4 x min_tau_s");
    if (o.min_edges > o.max_edges) throw sdk::ConfigError("interference_fit: min_edges must not exceed max_edges");

    ctx_ = &ctx;
    stage_ = std::make_unique<InterferenceFitStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    files_ = std::make_unique<StateFiles>(p.get_string("state_dir"), [&ctx](const char* r) { ctx.reject(r); },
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
