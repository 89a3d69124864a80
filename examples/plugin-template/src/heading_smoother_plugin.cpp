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
const earmag_port_decl kInputs[] = {{"heading", "earmag::msg::Heading", "per-bud headings"}};
const earmag_port_decl kOutputs[] = {
    {"heading/smoothed", "earmag::msg::Heading", "the same headings, smoothed on the circle"}};

class HeadingSmootherPlugin : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params& p) override {
    smoother_.emplace(kParams.read(p));
    out_ = ctx.advertise<earmag::msg::Heading>("heading/smoothed");
    ctx.subscribe<earmag::msg::Heading>(
        "heading", [this, &ctx](const earmag::msg::Heading& h, const earmag::sdk::SampleInfo&) {
          const char* reject = nullptr;
          auto out = smoother_->update(h, &reject);
          if (!out) {
            ctx.reject(reject);
            return;
          }
          out_.publish(*out);
        });
  }

 private:
  std::optional<smoother::HeadingSmoother> smoother_;
  earmag::sdk::Publisher<earmag::msg::Heading> out_;
};

}  // namespace

EARMAG_PLUGIN(HeadingSmootherPlugin, "heading_smoother", "1.0.0",
              "Smooths each bud's heading on the circle (first-order, time constant time_constant_s).",
              kParams, kInputs, kOutputs)
