// drift_monitor as a host runs it, through the SDK's stage harness: a
// calibration in, its health out at once and then on the plugin's timer
// (publish_period_s), as the manual clock passes it.
#include "earmag/testing/stage_harness.hpp"

#include "support/test_env.h"

#include <gtest/gtest.h>

namespace earmag::drift {
namespace {

using testing::PluginLibrary;
using testing::StageHarness;

constexpr int64_t kStart = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kSecond = 1'000'000'000LL;

msg::Calibration committed(const std::string& dev, uint32_t version) {
  msg::Calibration c;
  c.device_id(dev);
  c.version(version);
  c.state(msg::CALIBRATION_COMMITTED);
  c.usable(true);
  c.scale_ratio(1.0f);
  c.residual_deg(1.0f);
  c.sample_time_ns(kStart);
  return c;
}

size_t health_of(const StageHarness& h, const std::string& dev) {
  size_t n = 0;
  for (const auto& x : h.published<msg::CalibrationHealth>("calibration/health"))
    n += x.device_id().to_string() == dev && x.calibration_version() == 7;
  return n;
}

// Health messages of u0/left's calibration in the 5 s after it arrives, with
// the given publish_period_s.
size_t republications(const PluginLibrary& lib, const char* period_s) {
  StageHarness h(lib.table());
  h.set_time(kStart);
  h.set("publish_period_s", period_s);
  EXPECT_EQ(h.configure(), "");
  EXPECT_EQ(h.activate(), "");
  EXPECT_EQ(h.deliver("calibration", committed("u0/left", 7)), "");
  const size_t first = health_of(h, "u0/left");
  EXPECT_EQ(h.advance(5 * kSecond), "");
  return health_of(h, "u0/left") - first;
}

TEST(DriftMonitorPlugin, RepublishesHealthOnItsTimer) {
  PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_drift_monitor.so");
  // Ten periods of 0.5 s: ten republications, give or take the one at the edge.
  const size_t fast = republications(lib, "0.5");
  EXPECT_GE(fast, 9u);
  EXPECT_LE(fast, 11u);
  // The period is the parameter's: twice as long, half as many.
  const size_t slow = republications(lib, "1");
  EXPECT_GE(slow, 4u);
  EXPECT_LE(slow, 6u);
}

}  // namespace
}  // namespace earmag::drift
