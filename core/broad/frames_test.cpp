// BROAD's frame (x east, y north, z up) against earmag's (x north, y west,
// z up), and the heading both must agree on — checked on constructed
// rotations with known answers, numerically against the simulator's
// convention, and against the lab's field in the fixture.
#include "broad/frames.h"
#include "broad_test_support.h"
#include "sim/frames.h"
#include "sim/rng.h"

#include <gtest/gtest.h>

namespace earmag::broad {
namespace {

Eigen::Quaterniond about_z_deg(double deg) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg / kDegPerRad, Eigen::Vector3d::UnitZ()));
}

double angle_diff(double a, double b) { return std::abs(std::remainder(a - b, 360.0)); }

TEST(Frames, HeadingFollowsBroadsConventionYIsNorth) {
  // Identity: the sensor's x axis is BROAD's x, which is east.
  EXPECT_NEAR(heading_deg(Eigen::Quaterniond::Identity()), 90.0, 1e-12);
  // Turned +90° about up (counter-clockwise seen from above): x points along y, north.
  EXPECT_NEAR(angle_diff(heading_deg(about_z_deg(90.0)), 0.0), 0.0, 1e-12);
  EXPECT_NEAR(heading_deg(about_z_deg(180.0)), 270.0, 1e-12);  // west
  EXPECT_NEAR(heading_deg(about_z_deg(-90.0)), 180.0, 1e-12);  // south
  EXPECT_NEAR(heading_deg(about_z_deg(45.0)), 45.0, 1e-12);    // north-east
  // Pitch does not change the heading of x's horizontal projection.
  const Eigen::Quaterniond pitched = about_z_deg(90.0 - 30.0) *
                                     Eigen::Quaterniond(Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(heading_deg(pitched), 30.0, 1e-9);
  EXPECT_NEAR(x_elevation_deg(pitched), 0.7 * kDegPerRad, 1e-9);
}

TEST(Frames, ConversionRotatesBroadIntoNorthWestUp) {
  // x -> north in BROAD is x -> (1, 0, 0) in earmag's world; x -> east is (0, -1, 0).
  EXPECT_LT((sensor_to_world(about_z_deg(90.0)) * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((sensor_to_world(Eigen::Quaterniond::Identity()) * Eigen::Vector3d::UnitX() - Eigen::Vector3d(0, -1, 0))
                .norm(),
            1e-12);
  // For any rotation: v_world = Rz(-90°) v_broad, written out as a matrix.
  Eigen::Matrix3d enu_to_nwu;
  enu_to_nwu << 0, 1, 0, -1, 0, 0, 0, 0, 1;  // north = y_enu, west = -x_enu, up = z
  sim::Rng rng(7, "frames-test");
  for (int i = 0; i < 200; ++i) {
    Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    q.normalize();
    const Eigen::Quaterniond w = sensor_to_world(q);
    EXPECT_GE(w.w(), 0.0);
    EXPECT_NEAR(w.norm(), 1.0, 1e-12);
    const Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
    EXPECT_LT((w * v - enu_to_nwu * (q * v)).norm(), 1e-12);
    // The heading from BROAD's quaternion equals the simulator's heading of
    // the converted rotation (earmag: clockwise from north, east is -y).
    EXPECT_NEAR(angle_diff(heading_deg(q), sim::heading_of(w.toRotationMatrix())), 0.0, 1e-9);
    // Up is up in both frames.
    EXPECT_LT((up_in_sensor(q) - w.conjugate() * Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  }
}

TEST(Frames, LabFieldPointsNorthInTheConvertedFrame) {
  // The dataset's README: the field's azimuth in BROAD's frame is about −0.5°
  // (sd 3°) from its y axis. If the frame convention were wrong (x north, or
  // a sign flipped) the field would point 90° or 180° away.
  const Trial& t = testing::excerpt();
  ASSERT_FALSE(t.rows.empty());
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const TrialRow& r : t.rows) sum += sensor_to_world(r.q_truth) * r.mag_ut;
  const Eigen::Vector3d mean = sum / static_cast<double>(t.rows.size());
  const double azimuth = std::atan2(-mean.y(), mean.x()) * kDegPerRad;  // clockwise from north
  EXPECT_LT(std::abs(azimuth), 10.0) << "field azimuth " << azimuth << " deg";
  EXPECT_LT(mean.z(), 0.0) << "the northern-hemisphere field dips down";
}

TEST(Frames, Wrap360StaysInsideForFloats) {
  EXPECT_EQ(wrap360(-1e-12), 0.0);
  EXPECT_EQ(wrap360(360.0), 0.0);
  EXPECT_DOUBLE_EQ(wrap360(-90.0), 270.0);
  EXPECT_LT(static_cast<float>(wrap360(359.99999999)), 360.0f);
}

}  // namespace
}  // namespace earmag::broad
