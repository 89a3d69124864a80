// null_sink: reads what a gateway's stages read and does nothing with it.
//
// Why: `earmag bench gateway` measures what the host itself costs per input
// message — DDS reception, admission, fan-out, the plugin queue, the SDK's
// decode — apart from the calibration work. A host running only this stage
// is that cost; a bare Fast DDS subscriber of the same topics is what DDS
// alone costs (docs/performance.md).
#include "earmag/plugin.hpp"

namespace {

const earmag_param_decl kParams[] = {
    {"unused", EARMAG_PARAM_BOOL, "false", 0, 1, "", "No parameters; declared so the table is not empty."},
};
const earmag_port_decl kInputs[] = {
    {"raw/mag", "earmag::msg::MagBatch", "counted, then dropped"},
    {"raw/imu", "earmag::msg::ImuBatch", "counted, then dropped"},
    {"phone/state", "earmag::msg::PhoneState", "counted, then dropped"},
    {"phone/event", "earmag::msg::PhoneEvent", "counted, then dropped"},
};
const earmag_port_decl kOutputs[] = {{"null_sink/none", "earmag::msg::Heading", "never written"}};

class NullSink : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params&) override {
    ctx.subscribe<earmag::msg::MagBatch>("raw/mag", [this](const auto&, const auto&) { ++seen_; });
    ctx.subscribe<earmag::msg::ImuBatch>("raw/imu", [this](const auto&, const auto&) { ++seen_; });
    ctx.subscribe<earmag::msg::PhoneState>("phone/state", [this](const auto&, const auto&) { ++seen_; });
    ctx.subscribe<earmag::msg::PhoneEvent>("phone/event", [this](const auto&, const auto&) { ++seen_; });
  }

 private:
  uint64_t seen_ = 0;  // keeps the callbacks from being optimised into nothing
};

}  // namespace

EARMAG_PLUGIN(NullSink, "null_sink", "1.0.0",
              "Reads the raw and phone topics and does nothing: the host's own cost, for benchmarks.",
              kParams, kInputs, kOutputs)
