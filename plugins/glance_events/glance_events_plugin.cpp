// The `glance_events` stage plugin: the phone held still in front of the face ->
// alignment candidates, without unlock events. A drop-in alternative to
// unlock_events (same inputs, same output). The heuristics are described in
// glance_events_stage.h; this file declares parameters and ports and wires the
// stage to the host.
#include "earmag/plugin.hpp"
#include "glance_events_stage.h"

#include <memory>

namespace earmag::glance_events {
namespace {

const earmag_param_decl kParams[] = {
    {"window_s", EARMAG_PARAM_DOUBLE, "0.5", 0.05, 10.0, "s",
     "Length of the window that must be still and held up (paper V-A: 0.5 s of samples suffices)."},
    {"min_samples", EARMAG_PARAM_INT, "5", 1, 10000, "",
     "Phone states the window must hold."},
    {"max_gap_s", EARMAG_PARAM_DOUBLE, "0.25", 0.01, 10.0, "s",
     "A longer silence between phone states ends the in-use session (we cannot tell what happened)."},
    {"max_heading_spread_deg", EARMAG_PARAM_DOUBLE, "2.5", 0.0, 180.0, "deg",
     "Circular standard deviation of the phone heading over the window, at most."},
    {"max_heading_span_deg", EARMAG_PARAM_DOUBLE, "8", 0.0, 360.0, "deg",
     "Spread of the phone heading over the window (largest deviations either side of the mean, "
     "summed), at most; catches a slow steady turn."},
    {"gravity_tolerance_mps2", EARMAG_PARAM_DOUBLE, "2.0", 0.0, 20.0, "m/s^2",
     "| |mean gravity| - 9.81 | at most this: a phone being swung is not held still."},
    {"max_screen_roll_deg", EARMAG_PARAM_DOUBLE, "30", 0.0, 90.0, "deg",
     "Portrait and upright: gravity within this angle of the screen's y axis, in the screen plane."},
    {"min_tilt_deg", EARMAG_PARAM_DOUBLE, "5", -90.0, 90.0, "deg",
     "Screen tilted back (towards the user's face) from vertical by at least this."},
    {"max_tilt_deg", EARMAG_PARAM_DOUBLE, "70", -90.0, 90.0, "deg",
     "And by at most this; a phone flat on a table is at 90."},
    {"min_spacing_s", EARMAG_PARAM_DOUBLE, "10", 0.0, 86400.0, "s",
     "Minimum time between two candidates of a user (window centres)."},
    {"max_per_session", EARMAG_PARAM_INT, "1", 0, 100000, "",
     "Candidates per in-use session (screen on and unlocked); 0 = no limit."},
    {"buffer_s", EARMAG_PARAM_DOUBLE, "5", 0.5, 600.0, "s",
     "Phone states kept per user; must exceed window_s."},
    {"max_buffer_samples", EARMAG_PARAM_INT, "256", 16, 1000000, "",
     "Hard bound on the phone states kept per user, whatever the rate."},
    {"max_users", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked users; inputs of further users are rejected (too_many_users)."},
    {"user_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e7, "s",
     "When the user table is full, a user silent this long makes room for a new one."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10.0, 100000.0, "uT",
     "Phone states with a field component beyond this are rejected as not a reading."},
    {"max_gravity_mps2", EARMAG_PARAM_DOUBLE, "160", 10.0, 10000.0, "m/s^2",
     "Phone states with a gravity vector longer than this are rejected."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e9, "s",
     "States and events whose time is further than this from the host clock are rejected."},
    {"time_reset_after", EARMAG_PARAM_INT, "40", 2, 100000, "",
     "After this many phone states in a row going backwards, the phone's clock is taken as reset."},
};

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
    StageOptions o;
    o.window_s = p.get_double("window_s");
    o.min_samples = static_cast<uint32_t>(p.get_int("min_samples"));
    o.max_gap_s = p.get_double("max_gap_s");
    o.max_heading_spread_deg = p.get_double("max_heading_spread_deg");
    o.max_heading_span_deg = p.get_double("max_heading_span_deg");
    o.gravity_tolerance_mps2 = p.get_double("gravity_tolerance_mps2");
    o.max_screen_roll_deg = p.get_double("max_screen_roll_deg");
    o.min_tilt_deg = p.get_double("min_tilt_deg");
    o.max_tilt_deg = p.get_double("max_tilt_deg");
    o.min_spacing_s = p.get_double("min_spacing_s");
    o.max_per_session = static_cast<uint32_t>(p.get_int("max_per_session"));
    o.history.keep_s = p.get_double("buffer_s");
    o.history.max_samples = static_cast<uint32_t>(p.get_int("max_buffer_samples"));
    o.history.time_reset_after = static_cast<uint32_t>(p.get_int("time_reset_after"));
    o.max_users = static_cast<uint32_t>(p.get_int("max_users"));
    o.user_idle_timeout_s = p.get_double("user_idle_timeout_s");
    o.limits.max_field_ut = p.get_double("max_field_ut");
    o.limits.max_gravity_mps2 = p.get_double("max_gravity_mps2");
    o.limits.max_clock_skew_s = p.get_double("max_clock_skew_s");
    if (o.min_tilt_deg > o.max_tilt_deg)
      throw sdk::ConfigError("glance_events: min_tilt_deg must not exceed max_tilt_deg");
    if (o.history.keep_s <= o.window_s)
      throw sdk::ConfigError("glance_events: buffer_s must exceed window_s");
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
