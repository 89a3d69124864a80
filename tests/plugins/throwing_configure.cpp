// A plugin whose on_configure throws: the host reports "configure failed" with the message.
#include "earmag/plugin.hpp"

namespace {

class ThrowingConfigure : public earmag::sdk::Plugin {
 public:
  void on_configure(earmag::sdk::Context&, const earmag::sdk::Params&) override {
    throw earmag::sdk::ConfigError("calibration store /nonexistent is not writable");
  }
};

}  // namespace

EARMAG_PLUGIN(ThrowingConfigure, "throwing_configure", "0.0.1", "Always refuses its configuration.",
              nullptr, nullptr, nullptr)
