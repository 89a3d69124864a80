// The ABI test's plugin (tests/sdk/sdk_abi_test.sh): built against the
// previous commit's SDK and message types, loaded by this commit's host. It
// uses only what every SDK since 1.0 has (Plugin, Context, Params, Publisher), so it
// compiles against either, and it exercises the boundary both ways: it decodes
// the host's MagBatch and encodes a Heading the host must decode, with values
// the test recomputes from the recording.
#include "earmag/plugin.hpp"

#include <cmath>

namespace {

const earmag_param_decl kParams[] = {
    {"offset_deg", EARMAG_PARAM_DOUBLE, "0", -360, 360, "deg", "Added to every heading."},
};
const earmag_port_decl kInputs[] = {{"raw/mag", "earmag::msg::MagBatch", "raw magnetometer batches"}};
const earmag_port_decl kOutputs[] = {{"heading", "earmag::msg::Heading", "atan2(y, x) of each batch's first sample"}};

class AbiProbe : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params& p) override {
    offset_deg_ = p.get_double("offset_deg");
    out_ = ctx.advertise<earmag::msg::Heading>("heading");
    ctx.subscribe<earmag::msg::MagBatch>(
        "raw/mag", [this, &ctx](const earmag::msg::MagBatch& b, const earmag::sdk::SampleInfo&) {
          if (b.samples().empty()) {
            ctx.reject("empty_batch");
            return;
          }
          const auto& s = b.samples().front();
          earmag::msg::Heading h;
          h.device_id(b.device_id());
          h.user_id(b.user_id());
          h.sample_time_ns(s.sample_time_ns());
          double deg = std::atan2(s.y_ut(), s.x_ut()) * 180.0 / 3.14159265358979323846 + offset_deg_;
          deg = std::fmod(deg + 720.0, 360.0);
          h.heading_deg(static_cast<float>(deg));
          h.valid(true);
          out_.publish(h);
        });
  }

 private:
  double offset_deg_ = 0;
  earmag::sdk::Publisher<earmag::msg::Heading> out_;
};

}  // namespace

EARMAG_PLUGIN(AbiProbe, "abi_probe", "1.0.0", "ABI test: a plugin built against another commit's SDK.",
              kParams, kInputs, kOutputs)
