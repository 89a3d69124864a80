// Tests of the head motion: the gyro rate is the derivative of the
// orientation, constraints are honoured, walking shows its step frequency.
#include "sim/frames.h"
#include "sim/head_motion.h"
#include "sim/unlock_plan.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>

namespace earmag::sim {
namespace {

// R^T dR/dt = [w]x, by central differences.
Eigen::Vector3d numeric_rate(const HeadMotion& m, double t) {
  const double h = 1e-5;
  const Eigen::Matrix3d r = m.pose(t).head_to_world;
  const Eigen::Matrix3d w = r.transpose() * (m.pose(t + h).head_to_world - m.pose(t - h).head_to_world) / (2 * h);
  return Eigen::Vector3d(w(2, 1), w(0, 2), w(1, 0));
}

HeadParams busy_head() {
  HeadParams p;
  p.large_yaw.rate_per_min = 6.0;
  p.dips.rate_per_min = 4.0;
  p.wander = WanderParams{3.0, 3.0, 2.0};
  p.walk.walk_s = Range{10.0, 20.0};
  p.walk.stand_s = Range{5.0, 10.0};
  p.corners.rate_per_min = 6.0;
  return p;
}

TEST(HeadMotion, TheGyroRateIsTheDerivativeOfTheOrientation) {
  const HeadMotion m(busy_head(), 300.0, {}, Rng(1, "test"));
  double worst = 0.0, largest = 0.0;
  for (double t = 0.013; t < 300.0; t += 0.0371) {
    const Eigen::Vector3d analytic = m.pose(t).rate_body_radps;
    worst = std::max(worst, (analytic - numeric_rate(m, t)).norm());
    largest = std::max(largest, analytic.norm());
  }
  EXPECT_LT(worst, 1e-5);
  EXPECT_GT(largest, 1.0);  // the track did move fast (rad/s)
}

TEST(HeadMotion, OrientationMatchesHeadingPitchAndRoll) {
  const HeadMotion m(busy_head(), 120.0, {}, Rng(2, "test"));
  for (double t = 0.0; t < 120.0; t += 0.77) {
    const HeadPose p = m.pose(t);
    EXPECT_NEAR(wrap180(heading_of(p.head_to_world) - p.heading_deg), 0.0, 1e-9);
    EXPECT_NEAR(wrap180(m.heading_deg(t) - p.heading_deg), 0.0, 1e-9);
    const Eigen::Vector3d x = p.head_to_world.col(0);
    EXPECT_NEAR(std::asin(x.z()) * kRadToDeg, p.pitch_deg, 1e-9);  // nose up is positive
    EXPECT_NEAR((p.head_to_world.transpose() * p.head_to_world - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  }
}

TEST(HeadMotion, QuietWindowsHoldTheHeadAndForcedTurnsHappen) {
  HeadParams p = busy_head();
  p.wander = WanderParams{0.0, 0.0, 0.0};
  p.walk.walk_s = Range{0.0, 0.0};
  p.small_yaw.rate_per_min = 30.0;
  UnlockParams u;
  u.rate_per_min = 4.0;
  u.head_turn_share = 0.25;
  const std::vector<PlannedUnlock> plan = plan_unlocks(u, PhoneParams{}, 600.0, Rng(3, "plan"));
  const HeadMotion m(p, 600.0, motion_constraints(plan, u), Rng(3, "head"));
  size_t turns = 0;
  for (const PlannedUnlock& k : plan) {
    double peak_degps = 0.0;
    for (double t = k.time_s - u.quiet_before_s; t <= k.time_s + u.quiet_after_s; t += 0.01)
      peak_degps = std::max(peak_degps, m.pose(t).rate_body_radps.norm() * kRadToDeg);
    if (k.kind == UnlockKind::kHeadTurn) {
      ++turns;
      EXPECT_GT(peak_degps, 1.875 * u.head_turn_deg.min / u.head_turn_duration_s * 0.95) << k.time_s;
      // High only within +-head_turn_duration_s / 2 of the unlock.
      const double half = 0.5 * u.head_turn_duration_s;
      EXPECT_NEAR(m.pose(k.time_s - half - 0.01).rate_body_radps.norm(), 0.0, 1e-9);
      EXPECT_NEAR(m.pose(k.time_s + half + 0.01).rate_body_radps.norm(), 0.0, 1e-9);
    } else {
      EXPECT_EQ(peak_degps, 0.0) << k.time_s;
    }
  }
  EXPECT_EQ(turns, static_cast<size_t>(std::lround(0.25 * static_cast<double>(plan.size()))));
  EXPECT_GT(plan.size(), 30u);
}

TEST(HeadMotion, CornersAreQuarterTurnsWhileWalking) {
  HeadParams p;
  p.small_yaw.rate_per_min = 0.0;
  p.large_yaw.rate_per_min = 0.0;
  p.walk.walk_s = Range{30.0, 60.0};
  p.walk.stand_s = Range{10.0, 20.0};
  p.corners.rate_per_min = 3.0;
  const HeadMotion m(p, 900.0, {}, Rng(4, "test"));
  const double start = m.body_heading_deg(0.0);
  int changes = 0;
  double previous = start;
  for (double t = 0.0; t < 900.0; t += 0.5) {
    const double h = m.body_heading_deg(t);
    const double turned = wrap180(h - start);
    if (std::abs(wrap180(h - previous)) > 1e-9 && std::abs(std::remainder(turned, 90.0)) < 1e-6) ++changes;
    if (std::abs(wrap180(h - previous)) > 1e-9) {
      EXPECT_TRUE(m.walking(t) || m.walking(t - 0.5)) << t;
    }
    previous = h;
  }
  EXPECT_GT(changes, 5);
}

TEST(HeadMotion, WalkingShakesAtTheStepFrequency) {
  HeadParams p;
  p.small_yaw.rate_per_min = 0.0;
  p.large_yaw.rate_per_min = 0.0;
  p.walk.walk_s = Range{100.0, 100.0};
  p.walk.start_walking = true;
  p.walk.step_hz_sigma = 0.0;
  const HeadMotion m(p, 100.0, {}, Rng(5, "test"));
  // Vertical acceleration over 80 s of walking: its spectrum peaks at 1.8 Hz.
  double best_hz = 0.0, best = 0.0;
  for (double f = 0.5; f <= 5.0; f += 0.05) {
    std::complex<double> acc = 0.0;
    for (double t = 10.0; t < 90.0; t += 0.01) acc += m.pose(t).accel_world_mps2.z() * std::polar(1.0, -2 * M_PI * f * t);
    if (std::abs(acc) > best) {
      best = std::abs(acc);
      best_hz = f;
    }
  }
  EXPECT_NEAR(best_hz, p.walk.step_hz, 0.03);
  double peak = 0.0;
  for (double t = 30.0; t < 31.0; t += 0.001) peak = std::max(peak, std::abs(m.pose(t).accel_world_mps2.z()));
  EXPECT_NEAR(peak, p.walk.vertical_accel_mps2, 0.01);
  EXPECT_TRUE(m.walking(50.0));
}

}  // namespace
}  // namespace earmag::sim
