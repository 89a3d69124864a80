// The heading math on known vectors: level, tilted, wrap-around, degenerate and NaN.
#include "earmag/domain/heading_math.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace earmag::domain {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Body -> world (x north, y west, z up) for heading ψ (clockwise), pitch up θ, roll right φ.
Eigen::Matrix3d pose(double heading_deg, double pitch_up_deg, double roll_right_deg) {
  return (Eigen::AngleAxisd(-heading_deg * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-pitch_up_deg * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_right_deg * kDeg, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Cambridge-like field: 19 µT north, 46 µT down.
const Eigen::Vector3d kFieldWorld(19.0, 0.0, -46.0);

struct Reading {
  Eigen::Vector3d field, up;
};
Reading read(const Eigen::Matrix3d& r) {
  return {r.transpose() * kFieldWorld, r.transpose() * Eigen::Vector3d(0, 0, kStandardGravity)};
}

TEST(Wrap, IntoZeroTo360) {
  EXPECT_DOUBLE_EQ(wrap_360(0), 0);
  EXPECT_DOUBLE_EQ(wrap_360(360), 0);
  EXPECT_DOUBLE_EQ(wrap_360(-10), 350);
  EXPECT_DOUBLE_EQ(wrap_360(725), 5);
  EXPECT_LT(wrap_360(-1e-15), 360.0);
  EXPECT_GE(wrap_360(-1e-15), 0.0);
}

TEST(AngleDiff, ShortestSignedWay) {
  EXPECT_DOUBLE_EQ(angle_diff_deg(1, 359), 2);
  EXPECT_DOUBLE_EQ(angle_diff_deg(359, 1), -2);
  EXPECT_DOUBLE_EQ(angle_diff_deg(180, 0), 180);
  EXPECT_DOUBLE_EQ(angle_diff_deg(90, 270), 180);
  EXPECT_DOUBLE_EQ(angle_diff_deg(10, 10), 0);
}

TEST(TiltCompensation, LevelCardinalDirections) {
  for (double h : {0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0}) {
    const Reading r = read(pose(h, 0, 0));
    const auto tc = tilt_compensated_heading(r.field, r.up, 0.1);
    ASSERT_TRUE(tc);
    EXPECT_NEAR(angle_diff_deg(tc->heading_deg, h), 0.0, 1e-9) << h;
    EXPECT_NEAR(tc->horizontal_ut, 19.0, 1e-9);
    EXPECT_NEAR(tc->vertical_ut, -46.0, 1e-9);
  }
}

TEST(TiltCompensation, FacingEastMeansFieldOnTheLeft) {
  // Level, facing east: north is on the body's left (+y).
  const auto tc = tilt_compensated_heading({0, 19, -46}, {0, 0, 9.8}, 0.1);
  ASSERT_TRUE(tc);
  EXPECT_NEAR(tc->heading_deg, 90.0, 1e-9);
}

TEST(TiltCompensation, TiltedPosesRecoverHeadingPitchAndRoll) {
  for (double h : {10.0, 100.0, 200.0, 300.0})
    for (double pitch : {-40.0, -15.0, 20.0, 50.0})
      for (double roll : {-30.0, 0.0, 25.0}) {
        const Reading r = read(pose(h, pitch, roll));
        const auto tc = tilt_compensated_heading(r.field, r.up, 0.1);
        ASSERT_TRUE(tc);
        EXPECT_NEAR(angle_diff_deg(tc->heading_deg, h), 0.0, 1e-9) << h << " " << pitch << " " << roll;
        EXPECT_NEAR(tc->pitch_deg, pitch, 1e-9);
        EXPECT_NEAR(tc->roll_deg, roll, 1e-9);
      }
}

TEST(TiltCompensation, IgnoringTiltWouldBeWrong) {
  // The same tilted reading taken as level gives a different heading: the
  // compensation is doing real work.
  const Reading r = read(pose(60, 30, 20));
  const auto level = tilt_compensated_heading(r.field, {0, 0, 1}, 0.1);
  ASSERT_TRUE(level);
  EXPECT_GT(std::abs(angle_diff_deg(level->heading_deg, 60)), 10.0);
}

TEST(TiltCompensation, WrapsAroundNorth) {
  for (double h : {359.99, 0.0, 0.01, 359.5, 0.5}) {
    const Reading r = read(pose(h, 10, -5));
    const auto tc = tilt_compensated_heading(r.field, r.up, 0.1);
    ASSERT_TRUE(tc);
    EXPECT_GE(tc->heading_deg, 0.0);
    EXPECT_LT(tc->heading_deg, 360.0);
    EXPECT_NEAR(angle_diff_deg(tc->heading_deg, h), 0.0, 1e-9);
  }
}

TEST(TiltCompensation, DegenerateWhenForwardAxisVertical) {
  const Reading r = read(pose(30, 89, 0));
  EXPECT_FALSE(tilt_compensated_heading(r.field, r.up, std::cos(75 * kDeg)));
  EXPECT_TRUE(tilt_compensated_heading(r.field, r.up, 0.0));
}

TEST(TiltCompensation, RejectsNanAndZeroGravity) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(tilt_compensated_heading({nan, 1, 2}, {0, 0, 1}, 0.1));
  EXPECT_FALSE(tilt_compensated_heading({1, 1, 2}, {0, nan, 1}, 0.1));
  EXPECT_FALSE(tilt_compensated_heading({1, 1, 2}, {0, 0, 0}, 0.1));
}

TEST(Calibration, OffsetsAndScaleRatio) {
  FieldCalibration cal;
  cal.offset_ut = {10, -20, 5};
  cal.scale_ratio = 1.1;
  const Eigen::Vector3d m = apply_calibration({30, 0, 5}, cal);
  EXPECT_DOUBLE_EQ(m.x(), 20);
  EXPECT_DOUBLE_EQ(m.y(), 22);
  EXPECT_DOUBLE_EQ(m.z(), 0);
}

TEST(Calibration, UndoesHardIronAndGain) {
  // Raw = diag(1, 0.95, 1)·B + b; calibration (b, R = 1/0.95) restores B's heading.
  const Eigen::Vector3d b(25, -31, 14);
  for (double h = 0; h < 360; h += 17) {
    const Reading r = read(pose(h, 5, -8));
    Eigen::Vector3d raw = r.field;
    raw.y() *= 0.95;
    raw += b;
    const auto uncal = tilt_compensated_heading(raw, r.up, 0.1);
    FieldCalibration cal{b, 1 / 0.95};
    const auto tc = tilt_compensated_heading(apply_calibration(raw, cal), r.up, 0.1);
    ASSERT_TRUE(tc && uncal);
    EXPECT_NEAR(angle_diff_deg(tc->heading_deg, h), 0.0, 1e-9);
  }
}

TEST(Gravity, InitialisesFromAccelerometer) {
  GravityEstimator g({});
  EXPECT_FALSE(g.initialized());
  g.update({0, 0, 9.81}, {0, 0, 0}, 1000);
  ASSERT_TRUE(g.initialized());
  EXPECT_NEAR((g.up() - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
}

TEST(Gravity, GyroPropagatesThroughAShock) {
  // Rotate about x at 1 rad/s for 0.5 s while the accelerometer is useless
  // (a 3 g shock); the gyro alone must carry the up vector through the turn.
  GravityEstimator::Options o;
  o.accel_tolerance_mps2 = 1.0;
  GravityEstimator g(o);
  const int64_t dt = 10'000'000;  // 10 ms
  g.update({0, 0, 9.81}, {0, 0, 0}, 0);
  for (int i = 1; i <= 50; ++i) g.update({0, 0, 30}, {1, 0, 0}, i * dt);
  // Body rolled by +0.5 rad about x: up seen from the body is (0, sin, cos)(0.5).
  EXPECT_NEAR(g.up().y(), std::sin(0.5), 1e-6);
  EXPECT_NEAR(g.up().z(), std::cos(0.5), 1e-6);
}

TEST(Gravity, AccelerometerCorrectsGyroBias) {
  // A gyro bias would turn the estimate; a still accelerometer keeps it level.
  GravityEstimator g({});
  const int64_t dt = 10'000'000;
  for (int i = 0; i <= 2000; ++i) g.update({0, 0, 9.81}, {0.02, 0, 0}, i * dt);
  const double tilt = std::acos(g.up().z());
  EXPECT_LT(tilt, 0.02);  // steady state ≈ bias·τ = 0.01 rad
}

TEST(Gravity, WithoutGyroFollowsAccelerometer) {
  GravityEstimator::Options o;
  o.use_gyro = false;
  GravityEstimator g(o);
  const int64_t dt = 10'000'000;
  g.update({0, 0, 9.81}, {0, 0, 0}, 0);
  const Eigen::Vector3d tilted = Eigen::Vector3d(0, 9.81 * std::sin(0.3), 9.81 * std::cos(0.3));
  for (int i = 1; i <= 300; ++i) g.update(tilted, {5, 5, 5}, i * dt);  // gyro ignored
  EXPECT_NEAR(g.up().y(), std::sin(0.3), 1e-3);
}

TEST(Gravity, LongGapRestartsFromAccelerometer) {
  GravityEstimator g({});
  g.update({0, 0, 9.81}, {0, 0, 0}, 0);
  g.update({9.81, 0, 0}, {0, 0, 0}, 2'000'000'000);  // 2 s later
  EXPECT_NEAR(g.up().x(), 1.0, 1e-12);
}

}  // namespace
}  // namespace earmag::domain
