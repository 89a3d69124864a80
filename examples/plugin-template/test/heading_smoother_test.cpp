// The template's stage, as built (the .so a host loads), through the SDK's
// stage harness: what it publishes, what it refuses and counts.
#include "earmag/testing/stage_harness.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace {

using earmag::testing::PluginLibrary;
using earmag::testing::StageHarness;

// A batch of one heading, as the heading stage publishes them (one per packet).
earmag::msg::HeadingBatch heading(const std::string& dev, int64_t t_ns, float deg, bool valid = true) {
  earmag::msg::Heading h;
  h.device_id(dev);
  h.sample_time_ns(t_ns);
  h.heading_deg(deg);
  h.facing_heading_deg(deg);
  h.valid(valid);
  h.calibration_version(1);
  earmag::msg::HeadingBatch b;
  b.device_id(dev);
  b.headings().push_back(h);
  return b;
}

// Every heading the stage published, batches flattened.
std::vector<earmag::msg::Heading> smoothed(StageHarness& h) {
  std::vector<earmag::msg::Heading> out;
  for (const auto& b : h.published<earmag::msg::HeadingBatch>("heading/smoothed"))
    out.insert(out.end(), b.headings().begin(), b.headings().end());
  return out;
}

class Smoother : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(h_.set("time_constant_s", "1.0").configure(), "");
    ASSERT_EQ(h_.activate(), "");
  }
  PluginLibrary lib_ = PluginLibrary::open(PLUGIN_FILE);
  StageHarness h_{lib_.table()};
};

TEST_F(Smoother, AveragesAcrossNorthOnTheCircle) {
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 0, 359.0f)), "");
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 1'000'000'000, 1.0f)), "");
  const auto out = smoothed(h_);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].heading_deg(), 359.0f);
  // After one time constant 63 % of the 2° step: 359 + 1.26 = 0.26°, never near 180°.
  EXPECT_NEAR(out[1].heading_deg(), 0.264f, 0.01f);
}

TEST_F(Smoother, InvalidHeadingsPassThroughAndRestart) {
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 0, 10.0f)), "");
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 100'000'000, 50.0f, false)), "");
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 200'000'000, 90.0f)), "");
  const auto out = smoothed(h_);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_FALSE(out[1].valid());
  EXPECT_FLOAT_EQ(out[2].heading_deg(), 90.0f);  // restarted, not pulled towards 10°
}

TEST_F(Smoother, RefusesBadInputWithACounter) {
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 1'000, std::numeric_limits<float>::quiet_NaN())), "");
  ASSERT_EQ(h_.deliver("heading", heading("no-side", 1'000, 10.0f)), "");
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 2'000, 10.0f)), "");
  ASSERT_EQ(h_.deliver("heading", heading("u/left", 1'000, 10.0f)), "");
  EXPECT_EQ(h_.rejects("non_finite_heading"), 1u);
  EXPECT_EQ(h_.rejects("bad_device_id"), 1u);
  EXPECT_EQ(h_.rejects("time_backwards"), 1u);
  EXPECT_EQ(h_.publication_count("heading/smoothed"), 1u);
}

TEST(SmootherParams, OutOfRangeIsRefusedAsTheHostWould) {
  PluginLibrary lib = PluginLibrary::open(PLUGIN_FILE);
  StageHarness h(lib.table());
  EXPECT_EQ(h.set("time_constant_s", "0").configure(), "time_constant_s: '0' is out of range");
}

}  // namespace
