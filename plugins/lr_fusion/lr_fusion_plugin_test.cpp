// lr_fusion as a host runs it, through the SDK's stage harness: the two buds'
// headings in, one fused heading per user out, at most one per min_period_s.
#include "earmag/testing/stage_harness.hpp"

#include "support/test_env.h"

#include <gtest/gtest.h>

#include <cmath>

namespace earmag::fusion {
namespace {

using testing::PluginLibrary;
using testing::StageHarness;

constexpr int64_t kStart = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kMs = 1'000'000LL;

msg::Heading heading(const std::string& dev, int64_t t, float deg) {
  msg::Heading h;
  h.device_id(dev);
  h.user_id(dev.substr(0, dev.find('/')));
  h.sample_time_ns(t);
  h.heading_deg(deg);
  h.mag_heading_deg(deg);
  h.facing_heading_deg(deg);
  h.uncertainty_deg(2.0f);
  h.valid(true);
  h.invalid_reason(msg::HEADING_OK);
  h.calibration_version(1);
  return h;
}

// Left and right every 5 ms for 100 ms: how many fused headings come out.
std::vector<msg::FusedHeading> run(const PluginLibrary& lib, const char* min_period_s) {
  StageHarness h(lib.table());
  h.set_time(kStart);
  h.set("min_period_s", min_period_s);
  EXPECT_EQ(h.configure(), "");
  EXPECT_EQ(h.activate(), "");
  for (int i = 0; i < 20; ++i) {
    const int64_t t = kStart + i * 5 * kMs;
    EXPECT_EQ(h.set_time(t), "");
    EXPECT_EQ(h.deliver("heading", heading("u0/left", t, 350.0f)), "");
    EXPECT_EQ(h.deliver("heading", heading("u0/right", t, 10.0f)), "");
  }
  return h.published<msg::FusedHeading>("heading/fused");
}

TEST(LrFusionPlugin, FusesBothBudsAtMostOncePerPeriod) {
  PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_lr_fusion.so");
  const auto every = run(lib, "0");
  ASSERT_GE(every.size(), 38u);  // one per heading once both buds are known
  const auto& f = every.back();
  EXPECT_TRUE(f.valid());
  EXPECT_TRUE(f.left_used() && f.right_used());
  EXPECT_LT(std::abs(f.heading_deg() < 180 ? f.heading_deg() : f.heading_deg() - 360.0f), 1e-3);  // across north
  EXPECT_EQ(f.user_id().to_string(), "u0");
  // 100 ms at one per 25 ms: four or five.
  const auto limited = run(lib, "0.025");
  EXPECT_GE(limited.size(), 4u);
  EXPECT_LE(limited.size(), 5u);
}

}  // namespace
}  // namespace earmag::fusion
