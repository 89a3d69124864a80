// The `unlock_events` stage plugin: phone unlocks -> alignment candidates.
// The rules live in unlock_events_stage.h; this file declares parameters and
// ports and wires the stage to the host.
#include "earmag/domain/phone_window_params.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "unlock_events_stage.h"

#include <memory>

namespace earmag::unlock_events {
namespace {

// How often open windows are checked against their timeout. A tenth of the
// smallest allowed timeout, so a window closes at most 10 % late.
constexpr int64_t kTickNs = 20'000'000;

const sdk::ParamSchema<StageOptions> kParams =
    sdk::ParamSchema<StageOptions>()
        .number("before_s", EARMAG_FIELD(before_s), 0.0, 5.0, "s",
                "The window starts this long before the unlock (paper V-A: 0.5 s of samples suffices).")
        .number("after_s", EARMAG_FIELD(after_s), 0.0, 5.0, "s",
                "The window ends this long after the unlock.")
        .number("timeout_s", EARMAG_FIELD(timeout_s), 0.2, 60.0, "s",
                "If no phone state later than the window end has arrived this long after the unlock event (host clock), the window is closed with the states it has.")
        .integer("min_samples", EARMAG_FIELD(min_samples), 1, 10000, "",
                "A window with fewer phone states is not published (counted too_few_phone_samples).")
        .number("buffer_s", EARMAG_FIELD(history.keep_s), 1.0, 600.0, "s",
                "Phone states kept per user; must exceed before_s plus the event's delivery delay.")
        .integer("max_users", EARMAG_FIELD(max_users), 1, 1000000, "",
                "Bound on tracked users; inputs of further users are rejected (too_many_users).")
        .number("user_idle_timeout_s", EARMAG_FIELD(user_idle_timeout_s), 1.0, 1e7, "s",
                "When the user table is full, a user silent this long makes room for a new one.")
        .integer("max_pending", EARMAG_FIELD(max_pending), 1, 1000, "",
                "Open windows per user; further unlocks are rejected (too_many_pending_windows).")
        .group("", EARMAG_FIELD(history), domain::phone_history_params())
        .group("", EARMAG_FIELD(limits), domain::phone_limit_params())
        .rule("unlock_events: before_s + after_s must be > 0 (an empty window has no samples)",
              [](const StageOptions& o) { return o.before_s + o.after_s > 0.0; })
        .rule("unlock_events: buffer_s must exceed before_s + after_s",
              [](const StageOptions& o) { return o.history.keep_s > o.before_s + o.after_s; });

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
    const StageOptions o = kParams.read(p);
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
