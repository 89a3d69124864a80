// The `unlock_events` stage plugin: phone unlocks -> alignment candidates.
// The rules live in unlock_events_stage.h; this file declares parameters and
// ports and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "unlock_events_stage.h"

#include <memory>

namespace earmag::unlock_events {
namespace {

// How often open windows are checked against their timeout. A tenth of the
// smallest allowed timeout, so a window closes at most 10 % late.
constexpr int64_t kTickNs = 20'000'000;

const earmag_param_decl kParams[] = {
    {"before_s", EARMAG_PARAM_DOUBLE, "0.25", 0.0, 5.0, "s",
     "The window starts this long before the unlock (paper V-A: 0.5 s of samples suffices)."},
    {"after_s", EARMAG_PARAM_DOUBLE, "0.25", 0.0, 5.0, "s",
     "The window ends this long after the unlock."},
    {"timeout_s", EARMAG_PARAM_DOUBLE, "1.0", 0.2, 60.0, "s",
     "If no phone state later than the window end has arrived this long after the unlock event "
     "(host clock), the window is closed with the states it has."},
    {"min_samples", EARMAG_PARAM_INT, "3", 1, 10000, "",
     "A window with fewer phone states is not published (counted too_few_phone_samples)."},
    {"buffer_s", EARMAG_PARAM_DOUBLE, "10", 1.0, 600.0, "s",
     "Phone states kept per user; must exceed before_s plus the event's delivery delay."},
    {"max_buffer_samples", EARMAG_PARAM_INT, "512", 16, 1000000, "",
     "Hard bound on the phone states kept per user, whatever the rate."},
    {"max_users", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked users; inputs of further users are rejected (too_many_users)."},
    {"user_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e7, "s",
     "When the user table is full, a user silent this long makes room for a new one."},
    {"max_pending", EARMAG_PARAM_INT, "8", 1, 1000, "",
     "Open windows per user; further unlocks are rejected (too_many_pending_windows)."},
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
    {"phone/event", "earmag::msg::PhoneEvent", "unlock (and screen/lock) events per user"},
    {"phone/state", "earmag::msg::PhoneState", "the phone's heading, field and gravity per user"},
};

const earmag_port_decl kOutputs[] = {
    {"alignment/candidate", "earmag::msg::AlignmentCandidate",
     "one per unlock: the phone's heading and orientation averaged over the window"},
};

class UnlockEventsPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.before_s = p.get_double("before_s");
    o.after_s = p.get_double("after_s");
    o.timeout_s = p.get_double("timeout_s");
    o.min_samples = static_cast<uint32_t>(p.get_int("min_samples"));
    o.history.keep_s = p.get_double("buffer_s");
    o.history.max_samples = static_cast<uint32_t>(p.get_int("max_buffer_samples"));
    o.history.time_reset_after = static_cast<uint32_t>(p.get_int("time_reset_after"));
    o.max_users = static_cast<uint32_t>(p.get_int("max_users"));
    o.user_idle_timeout_s = p.get_double("user_idle_timeout_s");
    o.max_pending = static_cast<uint32_t>(p.get_int("max_pending"));
    o.limits.max_field_ut = p.get_double("max_field_ut");
    o.limits.max_gravity_mps2 = p.get_double("max_gravity_mps2");
    o.limits.max_clock_skew_s = p.get_double("max_clock_skew_s");
    if (o.before_s + o.after_s <= 0.0)
      throw sdk::ConfigError("unlock_events: before_s + after_s must be > 0 (an empty window has no samples)");
    if (o.history.keep_s <= o.before_s + o.after_s)
      throw sdk::ConfigError("unlock_events: buffer_s must exceed before_s + after_s");
    ctx_ = &ctx;
    stage_ = std::make_unique<UnlockStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::AlignmentCandidate>("alignment/candidate");
    ctx.subscribe<msg::PhoneEvent>("phone/event", [this](const msg::PhoneEvent& m, const sdk::SampleInfo&) {
      publish(stage_->on_event(m, ctx_->now_ns()));
    });
    ctx.subscribe<msg::PhoneState>("phone/state", [this](const msg::PhoneState& m, const sdk::SampleInfo&) {
      publish(stage_->on_state(m, ctx_->now_ns()));
    });
    ctx.every(kTickNs, [this](int64_t now) { publish(stage_->tick(now)); });
  }

 private:
  void publish(const std::vector<msg::AlignmentCandidate>& cs) {
    for (const auto& c : cs) out_.publish(c);
  }

  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<UnlockStage> stage_;
  sdk::Publisher<msg::AlignmentCandidate> out_;
};

}  // namespace
}  // namespace earmag::unlock_events

EARMAG_PLUGIN(earmag::unlock_events::UnlockEventsPlugin, "unlock_events", "1.0.0",
              "Turns each phone unlock into an alignment candidate: the phone's circular-mean heading, "
              "spread, accuracy, |B| and gravity over a window around the unlock.",
              earmag::unlock_events::kParams, earmag::unlock_events::kInputs,
              earmag::unlock_events::kOutputs)
