// The heading-slot plugins (heading, compass_heading) as a host runs them,
// through the SDK's stage harness: one HeadingBatch per magnetometer batch,
// a Heading per accepted sample in it, and nothing for a batch with none.
#include "earmag/testing/stage_harness.hpp"

#include "support/test_env.h"

#include <gtest/gtest.h>

#include <limits>

namespace earmag::heading {
namespace {

using testing::PluginLibrary;
using testing::StageHarness;

constexpr int64_t kStart = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kMs = 1'000'000LL;

msg::MagBatch mag_batch(int64_t first_ns, int samples, int nan_at = -1) {
  msg::MagBatch b;
  b.device_id("u0/left");
  b.user_id("u0");
  b.receive_time_ns(first_ns + samples * 12'500'000);
  for (int i = 0; i < samples; ++i) {
    msg::MagSample s;
    s.sample_time_ns(first_ns + i * 12'500'000);
    s.x_ut(i == nan_at ? std::numeric_limits<float>::quiet_NaN() : 19.0f);
    s.z_ut(-46.0f);
    b.samples().push_back(s);
  }
  return b;
}

class HeadingSlot : public ::testing::TestWithParam<const char*> {};

TEST_P(HeadingSlot, PublishesOneBatchPerMagnetometerBatchWithItsAcceptedSamples) {
  PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_" + GetParam() + ".so");
  StageHarness h(lib.table());
  h.set_time(kStart);
  ASSERT_EQ(h.configure(), "");
  ASSERT_EQ(h.activate(), "");
  msg::Calibration c;
  c.device_id("u0/left");
  c.version(1);
  c.state(msg::CALIBRATION_COMMITTED);
  c.scale_ratio(1.0f);
  ASSERT_EQ(h.deliver("calibration", c), "");
  msg::ImuBatch imu;
  imu.device_id("u0/left");
  imu.user_id("u0");
  for (int i = 0; i < 5; ++i) {
    msg::ImuSample s;
    s.sample_time_ns(kStart + i * 10 * kMs);
    s.accel_z_mps2(9.81f);
    imu.samples().push_back(s);
  }
  ASSERT_EQ(h.set_time(kStart + 50 * kMs), "");
  ASSERT_EQ(h.deliver("raw/imu", imu), "");

  const uint64_t rejects = h.total_rejects();
  ASSERT_EQ(h.deliver("raw/mag", mag_batch(kStart + 5 * kMs, 4, 2)), "");  // its 3rd sample NaN
  EXPECT_GT(h.total_rejects(), rejects);
  const auto batches = h.published<msg::HeadingBatch>("heading");
  ASSERT_EQ(batches.size(), 1u);
  const msg::HeadingBatch& b = batches[0];
  EXPECT_EQ(b.device_id().to_string(), "u0/left");
  EXPECT_EQ(b.user_id().to_string(), "u0");
  ASSERT_EQ(b.headings().size(), 3u);
  const int64_t expected[] = {kStart + 5 * kMs, kStart + 17'500'000, kStart + 42'500'000};
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(b.headings()[i].sample_time_ns(), expected[i]) << i;
    EXPECT_EQ(b.headings()[i].device_id(), b.device_id());
    EXPECT_EQ(b.headings()[i].user_id(), b.user_id());
    EXPECT_EQ(b.headings()[i].receive_time_ns(), b.receive_time_ns());
    EXPECT_EQ(b.headings()[i].calibration_version(), 1u);
  }
  EXPECT_TRUE(sdk::headings_match_batch(b));

  // A batch none of whose samples is accepted publishes nothing.
  ASSERT_EQ(h.deliver("raw/mag", mag_batch(kStart + 55 * kMs, 1, 0)), "");
  EXPECT_EQ(h.publication_count("heading"), 1u);
}

INSTANTIATE_TEST_SUITE_P(BothPlugins, HeadingSlot, ::testing::Values("heading", "compass_heading"));

}  // namespace
}  // namespace earmag::heading
