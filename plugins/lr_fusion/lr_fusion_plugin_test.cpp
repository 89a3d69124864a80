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

// A batch of one heading (the heading stage publishes one per magnetometer batch).
msg::HeadingBatch heading(const std::string& dev, int64_t t, float deg) {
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
  msg::HeadingBatch b;
  b.device_id(h.device_id());
  b.user_id(h.user_id());
  b.receive_time_ns(t);
  b.headings().push_back(h);
  return b;
}

// Every fused heading the stage published, batches flattened.
std::vector<msg::FusedHeading> fused_of(StageHarness& h) {
  std::vector<msg::FusedHeading> out;
  for (const auto& b : h.published<msg::FusedHeadingBatch>("heading/fused"))
    out.insert(out.end(), b.headings().begin(), b.headings().end());
  return out;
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
  return fused_of(h);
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

// Every heading of a batch is fused, in order, into one fused batch; a batch whose headings are not
// all the batch's device is refused whole and counted.
TEST(LrFusionPlugin, FusesEachHeadingOfABatchAndRefusesAMixedOne) {
  PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_lr_fusion.so");
  StageHarness h(lib.table());
  h.set_time(kStart);
  h.set("min_period_s", "0");
  ASSERT_EQ(h.configure(), "");
  ASSERT_EQ(h.activate(), "");
  ASSERT_EQ(h.deliver("heading", heading("u0/right", kStart, 10.0f)), "");
  msg::HeadingBatch left = heading("u0/left", kStart, 350.0f);
  for (int i = 1; i < 4; ++i) left.headings().push_back(heading("u0/left", kStart + i * 12 * kMs, 350.0f).headings()[0]);
  ASSERT_EQ(h.set_time(kStart + 40 * kMs), "");
  ASSERT_EQ(h.deliver("heading", left), "");
  const auto fused = fused_of(h);
  ASSERT_EQ(fused.size(), 5u);  // the right bud's alone, then one per left heading
  EXPECT_EQ(h.publication_count("heading/fused"), 2u);  // one message per heading batch
  EXPECT_EQ(fused.back().sample_time_ns(), kStart + 36 * kMs);
  EXPECT_TRUE(fused.back().left_used() && fused.back().right_used());

  msg::HeadingBatch mixed = heading("u0/left", kStart + 48 * kMs, 350.0f);
  mixed.headings().push_back(heading("u1/left", kStart + 60 * kMs, 350.0f).headings()[0]);
  ASSERT_EQ(h.deliver("heading", mixed), "");
  EXPECT_EQ(h.rejects("heading_batch_mixed_devices"), 1u);
  EXPECT_EQ(fused_of(h).size(), 5u);
}

}  // namespace
}  // namespace earmag::fusion
