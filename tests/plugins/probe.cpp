// The test probe plugin: exercises the host's guarantees from the inside.
//
// For every MagBatch it receives it publishes one Heading whose fields report
// what the plugin saw: heading_deg = number of samples received so far,
// sample_time_ns = the host clock (ctx.now_ns()) at delivery, pitch_deg = 1 if
// it ever observed two callbacks running at once (a broken strand), and
// calibration_version = its timer count. It throws when a batch has
// packet_sequence == poison_sequence, so tests can check fault isolation.
// It also publishes once from on_configure, which the host must suppress.
#include "earmag/plugin.hpp"

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

namespace {

const earmag_param_decl kParams[] = {
    {"poison_sequence", EARMAG_PARAM_INT, "-1", -1, 1e9, "", "Throw on a batch with this packet_sequence."},
    {"hang_sequence", EARMAG_PARAM_INT, "-1", -1, 1e9, "", "Never return from the batch with this packet_sequence."},
    {"timer_period_ms", EARMAG_PARAM_INT, "0", 0, 60000, "ms", "A timer period; 0 for none."},
    {"work_us", EARMAG_PARAM_INT, "0", 0, 100000, "us", "Busy time per callback (widens race windows)."},
    {"label", EARMAG_PARAM_STRING, "probe", 1, 0, "", "Written into the user_id of each output."},
    {"gain", EARMAG_PARAM_DOUBLE, "1.0", 0.0, 10.0, "", "Unused; a double for parameter tests."},
    {"enabled", EARMAG_PARAM_BOOL, "true", 1, 0, "", "Unused; a bool for parameter tests."},
    {"subscribe_also", EARMAG_PARAM_STRING, "", 1, 0, "", "Also subscribe to this (undeclared) topic."},
    {"nested.level", EARMAG_PARAM_INT, "0", 0, 10, "", "A grouped parameter, for the config's nested form."},
    {"label_from_host_setting", EARMAG_PARAM_STRING, "", 1, 0, "",
     "When set, the label is this host-wide setting's value (\"(unset)\" when the host has none)."},
};
const earmag_port_decl kInputs[] = {{"raw/mag", "earmag::msg::MagBatch", "anything"}};
const earmag_port_decl kOutputs[] = {{"heading", "earmag::msg::Heading", "what the probe saw"}};

class Probe : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params& p) override {
    ctx_ = &ctx;
    poison_ = p.get_int("poison_sequence");
    hang_ = p.has("hang_sequence") ? p.get_int("hang_sequence") : -1;
    work_us_ = p.get_int("work_us");
    label_ = p.get_string("label");
    if (p.has("label_from_host_setting") && !p.get_string("label_from_host_setting").empty()) {
      std::string v;
      label_ = p.host_setting(p.get_string("label_from_host_setting"), &v) ? v : "(unset)";
    }
    out_ = ctx.advertise<earmag::msg::Heading>("heading");
    ctx.subscribe<earmag::msg::MagBatch>("raw/mag", [this](const earmag::msg::MagBatch& m,
                                                           const earmag::sdk::SampleInfo&) {
      on_mag(m);
    });
    if (!p.get_string("subscribe_also").empty())
      ctx.subscribe<earmag::msg::MagBatch>(p.get_string("subscribe_also"),
                                           [](const earmag::msg::MagBatch&, const earmag::sdk::SampleInfo&) {});
    if (p.get_int("timer_period_ms") > 0)
      ctx.every(p.get_int("timer_period_ms") * 1000000LL, [this](int64_t) { enter(); ++timer_count_; leave(); });
    earmag::msg::Heading h;
    h.device_id("probe/left");
    h.user_id(label_ + ":configure");
    out_.publish(h);  // must be suppressed: not active yet
  }

  void on_deactivate() override {
    earmag::msg::Heading h;
    h.device_id("probe/left");
    h.user_id(label_ + ":deactivate");
    out_.publish(h);  // must be suppressed: no longer active
  }

 private:
  void enter() {
    if (busy_.exchange(true)) concurrent_ = true;
    if (work_us_ > 0) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(work_us_);
      while (std::chrono::steady_clock::now() < until) std::this_thread::yield();
    }
  }
  void leave() { busy_ = false; }

  void on_mag(const earmag::msg::MagBatch& m) {
    enter();
    ++received_;
    if (static_cast<int64_t>(m.packet_sequence()) == poison_) {
      leave();
      throw std::runtime_error("poisoned batch " + std::to_string(m.packet_sequence()));
    }
    if (static_cast<int64_t>(m.packet_sequence()) == hang_)
      for (;;) std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a deadlock, as the host sees it
    if (m.samples().empty()) ctx_->reject("empty_batch");
    earmag::msg::Heading h;
    h.device_id(m.device_id());
    h.user_id(label_);
    h.sample_time_ns(ctx_->now_ns());
    h.heading_deg(static_cast<float>(received_));
    h.pitch_deg(concurrent_ ? 1.0f : 0.0f);
    h.calibration_version(timer_count_);
    h.valid(true);
    out_.publish(h);
    leave();
  }

  earmag::sdk::Context* ctx_ = nullptr;
  earmag::sdk::Publisher<earmag::msg::Heading> out_;
  int64_t poison_ = -1;
  int64_t hang_ = -1;
  int64_t work_us_ = 0;
  std::string label_;
  uint64_t received_ = 0;
  uint32_t timer_count_ = 0;
  std::atomic<bool> busy_{false};
  bool concurrent_ = false;
};

}  // namespace

EARMAG_PLUGIN(Probe, "probe", "0.0.1", "Test probe: reports what the host delivered.", kParams,
              kInputs, kOutputs)
