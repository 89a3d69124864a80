// Left/right fusion: the circular weighted mean, health, one-sided operation,
// flagging the bud that disagrees with its gyro, the mounting bias, bad inputs.
#include "support/drift_test_util.h"
#include "lr_fusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

namespace earmag::fusion {
namespace {

using drift::testing::BudModel;
using drift::testing::kMs;
using drift::testing::kStart;
using drift::testing::SyntheticBud;

msg::Heading heading(const std::string& dev, int64_t t, double facing, double sigma = 2.0,
                     bool valid = true, uint32_t version = 1) {
  msg::Heading h;
  h.device_id(dev);
  h.user_id(dev.substr(0, dev.find('/')));
  h.sample_time_ns(t);
  h.heading_deg(static_cast<float>(facing));
  h.mag_heading_deg(static_cast<float>(facing));
  h.facing_heading_deg(static_cast<float>(facing));
  h.uncertainty_deg(static_cast<float>(sigma));
  h.valid(valid);
  h.invalid_reason(valid ? msg::HEADING_OK : msg::HEADING_HEALTH_INVALID);
  h.calibration_version(version);
  return h;
}

msg::CalibrationHealth health(const std::string& dev, msg::HealthState s, uint32_t version = 1) {
  msg::CalibrationHealth h;
  h.device_id(dev);
  h.state(s);
  h.calibration_version(version);
  return h;
}

class FusionTest : public ::testing::Test {
 protected:
  FusionTest() { reset(FusionOptions{}); }
  void reset(FusionOptions o) {
    o.min_period_s = 0;  // one output per heading unless a test says otherwise
    fusion_ = std::make_unique<LrFusion>(o, [this](const char* r) { ++rejects_[r]; });
    rejects_.clear();
  }
  // Left at t, right 5 ms later: the output of the right one fuses both.
  std::optional<msg::FusedHeading> pair(int64_t t, double left, double right, double sl = 2, double sr = 2) {
    fusion_->on_heading(heading("u/left", t, left, sl), t);
    return fusion_->on_heading(heading("u/right", t + 5 * kMs, right, sr), t);
  }

  std::unique_ptr<LrFusion> fusion_;
  std::map<std::string, int> rejects_;
};

TEST_F(FusionTest, CircularMeanAcrossNorth) {
  auto f = pair(kStart, 350, 10);
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->valid());
  EXPECT_TRUE(f->left_used());
  EXPECT_TRUE(f->right_used());
  // The arithmetic mean would be 180.
  EXPECT_LT(std::abs(domain::angle_diff_deg(f->heading_deg(), 0.0)), 1e-3);
  EXPECT_GE(f->heading_deg(), 0.0f);
  EXPECT_LT(f->heading_deg(), 360.0f);
  EXPECT_NEAR(f->disagreement_deg(), 20.0, 1e-3);
  EXPECT_EQ(f->user_id().to_string(), "u");
  EXPECT_TRUE(f->flagged_device().to_string().empty());
}

TEST_F(FusionTest, WeightsByInverseVariance) {
  // σ 1 and 3: weights 1 and 1/9, so the mean sits a tenth of the way over.
  auto f = pair(kStart, 100, 110, 1.0, 3.0);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->heading_deg(), 101.0, 0.05);
  // 1/Σw = 0.9 and the weighted spread (1·1² + 9²/9)/(10/9) = 9: sqrt(9.9).
  EXPECT_NEAR(f->uncertainty_deg(), std::sqrt(9.9), 0.05);
  // Equal uncertainties: the midpoint, and less uncertain than either side.
  f = pair(kStart + 100 * kMs, 100, 102, 2.0, 2.0);
  EXPECT_NEAR(f->heading_deg(), 101.0, 0.01);
  EXPECT_LT(f->uncertainty_deg(), 2.0f);
}

TEST_F(FusionTest, SuspectIsDownWeightedInvalidExcluded) {
  fusion_->on_health(health("u/right", msg::HEALTH_SUSPECT), kStart);
  auto f = pair(kStart, 100, 110);
  ASSERT_TRUE(f);
  // Weights 1 and 0.25.
  EXPECT_NEAR(f->heading_deg(), 102.0, 0.05);
  fusion_->on_health(health("u/right", msg::HEALTH_INVALID), kStart);
  f = pair(kStart + 100 * kMs, 100, 110);
  EXPECT_NEAR(f->heading_deg(), 100.0, 1e-3);
  EXPECT_TRUE(f->left_used());
  EXPECT_FALSE(f->right_used());
  EXPECT_NEAR(f->disagreement_deg(), 10.0, 1e-3);  // still measured: both headings are there
  // A newer calibration of the right bud is not judged by that verdict.
  fusion_->on_heading(heading("u/left", kStart + 200 * kMs, 100), kStart);
  f = fusion_->on_heading(heading("u/right", kStart + 205 * kMs, 110, 2, true, 2), kStart);
  EXPECT_TRUE(f->right_used());
  EXPECT_NEAR(f->heading_deg(), 105.0, 0.05);
}

TEST_F(FusionTest, CarriesOnWithOneBud) {
  // Only the left bud talks.
  auto f = fusion_->on_heading(heading("u/left", kStart, 42, 3), kStart);
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->valid());
  EXPECT_TRUE(f->left_used());
  EXPECT_FALSE(f->right_used());
  EXPECT_NEAR(f->heading_deg(), 42.0, 1e-3);
  EXPECT_NEAR(f->uncertainty_deg(), 3.0, 1e-3);
  EXPECT_LT(f->disagreement_deg(), 0.0f);
  // The right one appears, then goes stale (nothing for 1 s): left alone again.
  pair(kStart + 100 * kMs, 42, 44);
  f = fusion_->on_heading(heading("u/left", kStart + 1100 * kMs, 42), kStart);
  EXPECT_FALSE(f->right_used());
  EXPECT_LT(f->disagreement_deg(), 0.0f);
  EXPECT_NEAR(f->heading_deg(), 42.0, 1e-3);
  // The right one is there but invalid: left alone, no disagreement.
  fusion_->on_heading(heading("u/right", kStart + 1105 * kMs, 44, 2, false), kStart);
  f = fusion_->on_heading(heading("u/left", kStart + 1110 * kMs, 42), kStart);
  EXPECT_TRUE(f->left_used());
  EXPECT_FALSE(f->right_used());
  EXPECT_LT(f->disagreement_deg(), 0.0f);
  // Neither usable: not valid.
  f = fusion_->on_heading(heading("u/left", kStart + 1120 * kMs, 42, 2, false), kStart);
  ASSERT_TRUE(f);
  EXPECT_FALSE(f->valid());
  EXPECT_FALSE(f->left_used());
  EXPECT_FALSE(f->right_used());
}

TEST_F(FusionTest, RateLimitedPerUser) {
  FusionOptions o;
  o.min_period_s = 0.05;
  fusion_ = std::make_unique<LrFusion>(o, [this](const char* r) { ++rejects_[r]; });
  EXPECT_TRUE(fusion_->on_heading(heading("u/left", kStart, 10), kStart));
  EXPECT_FALSE(fusion_->on_heading(heading("u/right", kStart + 20 * kMs, 12), kStart));
  EXPECT_TRUE(fusion_->on_heading(heading("v/right", kStart + 20 * kMs, 12), kStart));  // another user
  EXPECT_TRUE(fusion_->on_heading(heading("u/left", kStart + 60 * kMs, 10), kStart));
}

// Two buds on one head, turning together; each with its own gyro. The left
// bud's heading can be given an error the gyro does not see.
struct Head {
  explicit Head(std::function<double(double)> left_error, double left_offset = 0, double right_offset = 0) {
    BudModel l, r;
    l.device_id = "u/left";
    r.device_id = "u/right";
    l.yaw_deg = [left_offset](double t) { return 60 + left_offset + 50 * std::sin(2 * M_PI * t / 7); };
    r.yaw_deg = [right_offset](double t) { return 60 + right_offset + 50 * std::sin(2 * M_PI * t / 7); };
    l.error_deg = std::move(left_error);
    l.gyro_bias_dps = 0.3;
    r.gyro_bias_dps = -0.4;
    l.seed = 3;
    r.seed = 4;
    left = std::make_unique<SyntheticBud>(l);
    right = std::make_unique<SyntheticBud>(r);
  }
  // Runs for seconds; returns the fused outputs.
  std::vector<msg::FusedHeading> run(LrFusion& f, double seconds) {
    std::vector<msg::FusedHeading> out;
    for (int i = 0; i < static_cast<int>(std::lround(seconds / 0.05)); ++i) {
      const int64_t now = left->t_ns() + 60 * kMs;
      f.on_imu(left->imu(), now);
      f.on_imu(right->imu(), now);
      auto lh = left->headings();
      auto rh = right->headings();
      for (size_t k = 0; k < lh.size(); ++k) {
        if (auto x = f.on_heading(lh[k], now)) out.push_back(*x);
        if (auto x = f.on_heading(rh[k], now)) out.push_back(*x);
      }
      left->next();
      right->next();
    }
    return out;
  }
  double true_facing(const msg::FusedHeading& f) const {
    return 60 + 50 * std::sin(2 * M_PI * ((f.sample_time_ns() - kStart) * 1e-9) / 7);
  }
  std::unique_ptr<SyntheticBud> left, right;
};

TEST_F(FusionTest, FlagsAndExcludesTheBudThatDisagreesWithItsGyro) {
  // A magnet at the left ear from 20 s to 40 s: the left heading is 30 deg
  // off without its gyro turning; the right bud still turns with its gyro.
  Head head([](double t) { return t >= 20 && t < 40 ? 30.0 : 0.0; });
  auto before = head.run(*fusion_, 20);
  for (const auto& f : before) EXPECT_TRUE(f.flagged_device().to_string().empty());
  auto during = head.run(*fusion_, 20);
  int flagged = 0;
  for (const auto& f : during) {
    const double t = (f.sample_time_ns() - kStart) * 1e-9;
    if (f.flagged_device().to_string() == "u/left") {
      ++flagged;
      EXPECT_FALSE(f.left_used());
      EXPECT_TRUE(f.right_used());
      // Excluded, so the fused value is the right bud's, not the midpoint 15 deg off.
      EXPECT_LT(std::abs(domain::angle_diff_deg(f.heading_deg(), head.true_facing(f))), 5.0) << t;
    }
    if (t > 22.5) {
      EXPECT_EQ(f.flagged_device().to_string(), "u/left") << t;
    }
  }
  EXPECT_GT(flagged, 0);
  // The magnet goes away: the sides agree again and the flag ends.
  auto after = head.run(*fusion_, 10);
  EXPECT_TRUE(after.back().flagged_device().to_string().empty());
  EXPECT_TRUE(after.back().left_used());
  EXPECT_TRUE(after.back().right_used());
}

TEST_F(FusionTest, NoFlagWhenBothAgreeWithTheirGyros) {
  // A constant 25 deg error on the left from the start: both buds turn with
  // their gyros, so nothing says which is right. Reported, not flagged.
  Head head([](double) { return 25.0; });
  auto out = head.run(*fusion_, 30);
  for (const auto& f : out) EXPECT_TRUE(f.flagged_device().to_string().empty());
  EXPECT_NEAR(out.back().disagreement_deg(), 25.0, 3.0);
  EXPECT_TRUE(out.back().left_used());
  EXPECT_TRUE(out.back().right_used());
}

TEST_F(FusionTest, LearnsTheMountingBiasAndKeepsTheMidpointWithOneBud) {
  // Facing offsets estimated 3 deg high on the left and 3 deg low on the
  // right: L − R = 6 deg. Both fused: the midpoint (the truth). Then the
  // right bud stops: the left alone, less half the bias, is still the truth.
  Head head([](double) { return 0.0; }, +3.0, -3.0);
  auto both = head.run(*fusion_, 300);
  EXPECT_NEAR(fusion_->bias_deg("u"), 6.0, 0.5);
  EXPECT_NEAR(domain::angle_diff_deg(both.back().heading_deg(), head.true_facing(both.back())), 0.0, 1.0);
  std::vector<msg::FusedHeading> alone;
  for (int i = 0; i < 40; ++i) {
    const int64_t now = head.left->t_ns() + 60 * kMs;
    fusion_->on_imu(head.left->imu(), now);
    for (const auto& h : head.left->headings())
      if (auto f = fusion_->on_heading(h, now)) alone.push_back(*f);
    head.left->next();
  }
  ASSERT_FALSE(alone.empty());
  EXPECT_FALSE(alone.back().right_used());
  double worst = 0;
  for (const auto& f : alone)
    worst = std::max(worst, std::abs(domain::angle_diff_deg(f.heading_deg(), head.true_facing(f))));
  EXPECT_LT(worst, 4.0);  // without the bias the left alone is 3 deg off plus noise

  FusionOptions o;
  o.learn_bias = false;
  reset(o);
  Head again([](double) { return 0.0; }, +3.0, -3.0);
  again.run(*fusion_, 60);
  EXPECT_EQ(fusion_->bias_deg("u"), 0.0);
}

TEST_F(FusionTest, BadInputsAreCounted) {
  auto h = heading("u/left", kStart, 10);
  h.heading_deg(std::numeric_limits<float>::quiet_NaN());
  EXPECT_FALSE(fusion_->on_heading(h, kStart));
  h = heading("u/left", kStart, 10);
  h.facing_heading_deg(std::numeric_limits<float>::infinity());
  EXPECT_FALSE(fusion_->on_heading(h, kStart));
  EXPECT_EQ(rejects_["heading_not_finite"], 2);
  h = heading("u/left", kStart, 10);
  h.facing_heading_deg(360.0f);
  EXPECT_FALSE(fusion_->on_heading(h, kStart));
  EXPECT_EQ(rejects_["heading_out_of_range"], 1);

  EXPECT_TRUE(fusion_->on_heading(heading("u/left", kStart + 100 * kMs, 10), kStart));
  EXPECT_FALSE(fusion_->on_heading(heading("u/left", kStart + 50 * kMs, 10), kStart));
  EXPECT_FALSE(fusion_->on_heading(heading("u/left", kStart + 100 * kMs, 10), kStart));
  EXPECT_EQ(rejects_["heading_time_backwards"], 2);

  EXPECT_FALSE(fusion_->on_heading(heading("u/centre", kStart, 10), kStart));
  h = heading("left", kStart, 10);
  h.user_id("");
  EXPECT_FALSE(fusion_->on_heading(h, kStart));
  EXPECT_EQ(rejects_["bad_device_id"], 2);
  h = heading("u/right", kStart, 10);
  h.user_id("v");
  EXPECT_FALSE(fusion_->on_heading(h, kStart));
  EXPECT_EQ(rejects_["user_mismatch"], 1);

  auto bad_health = health("u/left", static_cast<msg::HealthState>(7));
  fusion_->on_health(bad_health, kStart);
  EXPECT_EQ(rejects_["health_invalid_state"], 1);
  fusion_->on_health(health("u/left", msg::HEALTH_INVALID, 5), kStart);
  fusion_->on_health(health("u/left", msg::HEALTH_VALID, 4), kStart);
  EXPECT_EQ(rejects_["health_stale_version"], 1);
  // A verdict on the version the side's headings carry is never stale: the
  // fitter restarted its numbering (heading's calibration_version is 1 here).
  fusion_->on_health(health("u/left", msg::HEALTH_VALID, 1), kStart);
  EXPECT_EQ(rejects_["health_stale_version"], 1);

  msg::ImuBatch imu;
  imu.device_id("u/left");
  msg::ImuSample s;
  s.sample_time_ns(kStart);
  s.gyro_x_radps(std::numeric_limits<float>::quiet_NaN());
  imu.samples().push_back(s);
  s.gyro_x_radps(0);
  s.accel_z_mps2(9.8f);
  imu.samples().push_back(s);
  imu.samples().push_back(s);  // the same time again
  fusion_->on_imu(imu, kStart);
  EXPECT_EQ(rejects_["imu_not_finite"], 1);
  EXPECT_EQ(rejects_["imu_time_backwards"], 1);

  // Nothing of it became a fused heading of a bogus user.
  EXPECT_EQ(fusion_->user_count(), 1u);
}

}  // namespace
}  // namespace earmag::fusion
