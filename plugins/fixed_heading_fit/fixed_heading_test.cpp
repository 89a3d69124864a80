// fixed_heading_fit: exact on noise-free references, the sign convention of
// the offsets, and the confirmation by a second reference.
#include "fixed_heading_stage.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <map>

namespace earmag::fixed_heading_fit {
namespace {

using fit::synthetic::Attitude;
using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;
using fit::synthetic::to_message;

constexpr int64_t kT0 = 1767225600000000000LL;  // 2026-01-01, inside WMM2025

// The synthetic world's field made equal to what the stage will ask WMM for.
EarthField wmm_cambridge() {
  auto f = domain::wmm_field(domain::FieldSource{}, kT0);
  EXPECT_TRUE(f);
  EarthField e;
  e.horizontal_ut = f->horizontal_ut;
  e.down_ut = f->down_ut;
  return e;
}

Noise quiet() {
  Noise n;
  n.phone_heading_deg = 0;
  n.mag_ut = 0;
  n.gravity_mps2 = 0;
  return n;
}

Bud bud(double mount_yaw) {
  Bud b;
  b.offset_ut = {12.0, -31.0, 22.0};
  b.mount_yaw_deg = mount_yaw;
  b.mount_pitch_deg = 0;
  b.mount_roll_deg = 0;
  return b;
}

TEST(FixedHeading, ExactOnANoiseFreeTiltedReference) {
  // Mounted straight, the bud's heading is the phone's at any tilt.
  Generator g(bud(0), wmm_cambridge(), quiet(), 1);
  for (const Attitude a : {Attitude{30, 0, 0}, Attitude{200, -25, 10}, Attitude{310, 15, -30}}) {
    const fit::Reference r = g.reference(a, 0, kT0, 1);
    auto field = domain::wmm_field(domain::FieldSource{}, kT0);
    ASSERT_TRUE(field);
    const auto o = fit::fixed_heading_offset(r, r.phone_heading_deg, *field);
    ASSERT_TRUE(o);
    // Our convention: offset = measured − expected (ArduPilot adds its
    // offsets, so there it is expected − measured): with the sign flipped
    // this would be off by twice the field.
    EXPECT_NEAR(o->x(), 12.0, 1e-6);
    EXPECT_NEAR(o->y(), -31.0, 1e-6);
    EXPECT_NEAR(o->z(), 22.0, 1e-6);
    // The expected field is what the heading stage would call heading ψ.
    auto f = fit::level_frame(r.up);
    const Eigen::Vector3d b = fit::expected_body_field(*f, a.heading_deg, *field);
    auto h = domain::tilt_compensated_heading(b, r.up, 1e-3);
    ASSERT_TRUE(h);
    EXPECT_NEAR(domain::angle_diff_deg(h->heading_deg, a.heading_deg), 0.0, 1e-9);
    EXPECT_NEAR(b.norm(), field->total_ut, 1e-9);
  }
}

TEST(FixedHeading, MountingYawIsTheFacingOffset) {
  // A level head with the bud mounted 4° off: exact only when told.
  Generator g(bud(4.0), wmm_cambridge(), quiet(), 2);
  const fit::Reference r = g.reference({120, 0, 0}, 0, kT0, 1);
  auto field = domain::wmm_field(domain::FieldSource{}, kT0);
  const auto exact = fit::fixed_heading_offset(r, r.phone_heading_deg + 4.0, *field);
  const auto naive = fit::fixed_heading_offset(r, r.phone_heading_deg, *field);
  EXPECT_LT((*exact - bud(4).offset_ut).norm(), 1e-6);
  EXPECT_GT((*naive - bud(4).offset_ut).norm(), 1.0);  // 4° of a 19 µT horizontal field
}

class FixedStageTest : public ::testing::Test {
 protected:
  std::unique_ptr<FixedHeadingStage> make(StageOptions o = StageOptions{}) {
    return std::make_unique<FixedHeadingStage>(o, [this](const char* r) { ++rejects_[r]; },
                                               [](const std::string&) {});
  }
  std::vector<msg::Calibration> feed(FixedHeadingStage& s, const fit::Reference& r) {
    return s.on_reference(to_message(r), r.sample_time_ns + 1'000'000'000LL);
  }
  std::map<std::string, int> rejects_;
};

TEST_F(FixedStageTest, ProvisionalUntilASecondReferenceAgrees) {
  auto stage = make();
  Generator g(bud(0), wmm_cambridge(), quiet(), 3);
  auto out = feed(*stage, g.reference({40, 5, -5}, 0, kT0, 1));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_EQ(out[0].reason().to_string(), "awaiting a second reference");
  EXPECT_EQ(out[0].fitter().to_string(), "fixed_heading_fit");
  EXPECT_NEAR(out[0].offset_y_ut(), -31.0f, 1e-3);

  out = feed(*stage, g.reference({160, -5, 3}, 0, kT0 + 60'000'000'000LL, 2));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED) << out[0].reason().to_string();
  EXPECT_EQ(out[0].version(), 2u);
  EXPECT_LT(out[0].residual_deg(), 1e-3f);
  EXPECT_EQ(out[0].reference_count(), 2u);
  EXPECT_NEAR(out[0].heading_spread_deg(), 120.0f, 1e-3);
  EXPECT_EQ(out[0].scale_ratio(), 1.0f);

  // A reference 20° off (an anomaly let through) is not confirmed by the
  // previous one: the committed calibration stays, the failure is counted.
  // (The witness faces the opposite way, where a heading error shows fully;
  // at 90° it would mostly change the magnitude — see the header.)
  fit::Reference off = g.reference({340, 0, 0}, 0, kT0 + 120'000'000'000LL, 3);
  off.phone_heading_deg = domain::wrap_360(off.phone_heading_deg + 20.0);
  EXPECT_TRUE(feed(*stage, off).empty());
  EXPECT_EQ(rejects_["sanity_check_failed"], 1);
}

TEST_F(FixedStageTest, WithoutACommitAFailedCheckIsProvisionalWithTheReason) {
  auto stage = make();
  Generator g(bud(0), wmm_cambridge(), quiet(), 4);
  feed(*stage, g.reference({40, 0, 0}, 0, kT0, 1));
  fit::Reference off = g.reference({100, 0, 0}, 0, kT0 + 60'000'000'000LL, 2);
  off.phone_heading_deg = domain::wrap_360(off.phone_heading_deg + 20.0);
  const auto out = feed(*stage, off);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_EQ(out[0].reason().to_string().rfind("sanity check failed", 0), 0u) << out[0].reason().to_string();
}

TEST_F(FixedStageTest, UnconfirmedModeCommitsAtOnceAndHealthDrops) {
  StageOptions o;
  o.require_confirmation = false;
  auto stage = make(o);
  Generator g(bud(0), wmm_cambridge(), quiet(), 5);
  auto out = feed(*stage, g.reference({75, 10, 0}, 0, kT0, 1));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED);
  msg::CalibrationHealth h;
  h.device_id("u0/left");
  h.state(msg::HEALTH_INVALID);
  h.calibration_version(out[0].version());
  h.sample_time_ns(kT0 + 1);
  out = stage->on_health(h, kT0 + 2);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_TRUE(stage->in_force().empty());

  auto m = to_message(g.reference({75, 10, 0}, 0, kT0 + 5, 2));
  m.mean_field_z_ut(std::nanf(""));
  EXPECT_TRUE(stage->on_reference(m, kT0 + 5).empty());
  EXPECT_EQ(rejects_["reference_not_finite"], 1);
}

TEST_F(FixedStageTest, OutsideTheModelsValidityNothingIsGuessed) {
  StageOptions o;
  o.require_confirmation = false;
  auto stage = make(o);
  Generator g(bud(0), wmm_cambridge(), quiet(), 6);
  const int64_t t2040 = 2208988800000000000LL;  // 2040: beyond WMM2025
  EXPECT_TRUE(feed(*stage, g.reference({75, 0, 0}, 0, t2040, 1)).empty());
  EXPECT_EQ(rejects_["wmm_unavailable"], 1);
}

}  // namespace
}  // namespace earmag::fixed_heading_fit
