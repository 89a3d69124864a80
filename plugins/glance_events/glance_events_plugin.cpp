// The `glance_events` stage plugin: the phone held still in front of the face ->
// alignment candidates, without unlock events. A drop-in alternative to
// unlock_events (same inputs, same output). The heuristics are described in
// glance_events_stage.h; this file declares parameters and ports and wires the
// stage to the host.
#include "earmag/domain/phone_window_params.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "glance_events_stage.h"

#include <memory>

namespace earmag::glance_events {
namespace {

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .number("window_s", EARMAG_FIELD(window_s), 0.05, 10.0, "s",
                "Length of the window that must be still and held up (paper V-A: 0.5 s of samples suffices).")
        .integer("min_samples", EARMAG_FIELD(min_samples), 1, 10000, "",
                "Phone states the window must hold.")
        .number("max_gap_s", EARMAG_FIELD(max_gap_s), 0.01, 10.0, "s",
                "A longer silence between phone states ends the in-use session (we cannot tell what happened).")
        .number("max_heading_spread_deg", EARMAG_FIELD(max_heading_spread_deg), 0.0, 180.0, "deg",
                "Circular standard deviation of the phone heading over the window, at most.")
        .number("max_heading_span_deg", EARMAG_FIELD(max_heading_span_deg), 0.0, 360.0, "deg",
                "Spread of the phone heading over the window (largest deviations either side of the mean, summed), at most; catches a slow steady turn.")
        .number("gravity_tolerance_mps2", EARMAG_FIELD(gravity_tolerance_mps2), 0.0, 20.0, "m/s^2",
                "| |mean gravity| - 9.81 | at most this: a phone being swung is not held still.")
        .number("max_screen_roll_deg", EARMAG_FIELD(max_screen_roll_deg), 0.0, 90.0, "deg",
                "Portrait and upright: gravity within this angle of the screen's y axis, in the screen plane.")
        .number("min_tilt_deg", EARMAG_FIELD(min_tilt_deg), -90.0, 90.0, "deg",
                "Screen tilted back (towards the user's face) from vertical by at least this.")
        .number("max_tilt_deg", EARMAG_FIELD(max_tilt_deg), -90.0, 90.0, "deg",
                "And by at most this; a phone flat on a table is at 90.")
        .number("min_spacing_s", EARMAG_FIELD(min_spacing_s), 0.0, 86400.0, "s",
                "Minimum time between two candidates of a user (window centres).")
        .integer("max_per_session", EARMAG_FIELD(max_per_session), 0, 100000, "",
                "Candidates per in-use session (screen on and unlocked); 0 = no limit.")
        .number("buffer_s", EARMAG_FIELD(history.keep_s), 0.5, 600.0, "s",
                "Phone states kept per user; must exceed window_s.")
        .integer("max_users", EARMAG_FIELD(max_users), 1, 1000000, "",
                "Bound on tracked users; inputs of further users are rejected (too_many_users).")
        .number("user_idle_timeout_s", EARMAG_FIELD(user_idle_timeout_s), 1.0, 1e7, "s",
                "When the user table is full, a user silent this long makes room for a new one.")
        .group("", EARMAG_FIELD(history), domain::phone_history_params())
        .group("", EARMAG_FIELD(limits), domain::phone_limit_params())
        .rule("glance_events: min_tilt_deg must not exceed max_tilt_deg",
              [](const StageOptions& o) { return o.min_tilt_deg <= o.max_tilt_deg; })
        .rule("glance_events: buffer_s must exceed window_s",
              [](const StageOptions& o) { return o.history.keep_s > o.window_s; });

const earmag_port_decl kInputs[] = {
    {"phone/event", "earmag::msg::PhoneEvent",
     "lock / screen-off events veto a window (unlock events are not used)"},
    {"phone/state", "earmag::msg::PhoneState", "screen, lock, heading and gravity per user"},
};

const earmag_port_decl kOutputs[] = {
    {"alignment/candidate", "earmag::msg::AlignmentCandidate",
     "one per glance (CANDIDATE_GLANCE): the phone's heading and orientation over the still window"},
};

class GlanceEventsPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = kParams.read(p);
    ctx_ = &ctx;
    stage_ = std::make_unique<GlanceStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::AlignmentCandidate>("alignment/candidate");
    ctx.subscribe<msg::PhoneEvent>("phone/event", [this](const msg::PhoneEvent& m, const sdk::SampleInfo&) {
      stage_->on_event(m, ctx_->now_ns());
    });
    ctx.subscribe<msg::PhoneState>("phone/state", [this](const msg::PhoneState& m, const sdk::SampleInfo&) {
      for (const auto& c : stage_->on_state(m, ctx_->now_ns())) out_.publish(c);
    });
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<GlanceStage> stage_;
  sdk::Publisher<msg::AlignmentCandidate> out_;
};

}  // namespace
}  // namespace earmag::glance_events

EARMAG_PLUGIN(earmag::glance_events::GlanceEventsPlugin, "glance_events", "1.0.0",
              "Detects the user facing the phone from its state alone (in use, still, upright and tilted "
              "towards the face) and publishes alignment candidates, without unlock events.",
              earmag::glance_events::kParams, earmag::glance_events::kInputs,
              earmag::glance_events::kOutputs)
