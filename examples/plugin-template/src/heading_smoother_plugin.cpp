// The template's plugin: the smoother as an earmag stage. Everything the host
// needs to know is declared here, once: parameters (earmag/params.hpp: type,
// default, range, unit), the input and the output.
#include "heading_smoother.h"

#include "earmag/params.hpp"
#include "earmag/plugin.hpp"

namespace {

// Declared once: each parameter bound to the field it sets, its default the
// field's own (smoother::Options), its range checked by the host.
const earmag::sdk::ParamSchema<smoother::Options> kParams =
    earmag::sdk::ParamSchema<smoother::Options>()
        .number("time_constant_s", EARMAG_FIELD(time_constant_s), 0.01, 60, "s",
                "Low-pass time constant: a step is 63 % through after this long.")
        .number("max_gap_s", EARMAG_FIELD(max_gap_s), 0.01, 3600, "s",
                "A device silent for longer restarts from its next heading.")
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 100000, "",
                 "Devices tracked at most; more are refused (counted too_many_devices).");
// `heading` carries one HeadingBatch per magnetometer packet (a Heading per
// sample); the stage publishes the same shape.
const earmag_port_decl kInputs[] = {{"heading", "earmag::msg::HeadingBatch", "per-bud headings"}};
const earmag_port_decl kOutputs[] = {
    {"heading/smoothed", "earmag::msg::HeadingBatch", "the same headings, smoothed on the circle"}};

class HeadingSmootherPlugin : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params& p) override {
    smoother_.emplace(kParams.read(p));
    out_ = ctx.advertise<earmag::msg::HeadingBatch>("heading/smoothed");
    ctx.subscribe<earmag::msg::HeadingBatch>(
        "heading", [this, &ctx](const earmag::msg::HeadingBatch& in, const earmag::sdk::SampleInfo&) {
          batch_.device_id(in.device_id());
          batch_.user_id(in.user_id());
          batch_.receive_time_ns(in.receive_time_ns());
          batch_.headings().clear();
          for (const auto& h : in.headings()) {
            const char* reject = nullptr;
            if (auto out = smoother_->update(h, &reject)) batch_.headings().push_back(*out);
            else ctx.reject(reject);
          }
          if (!batch_.headings().empty()) out_.publish(batch_);
        });
  }

 private:
  std::optional<smoother::HeadingSmoother> smoother_;
  earmag::sdk::Publisher<earmag::msg::HeadingBatch> out_;
  earmag::msg::HeadingBatch batch_;  // reused across batches
};

}  // namespace

EARMAG_PLUGIN(HeadingSmootherPlugin, "heading_smoother", "1.0.0",
              "Smooths each bud's heading on the circle (first-order, time constant time_constant_s).",
              kParams, kInputs, kOutputs)
