// The uncalibrated and oracle baselines on recordings whose raw magnetometer is
// made from the true sensor model, so the oracle must be exact and the
// uncalibrated error is known from the offsets alone.
#include "eval/baselines.h"
#include "eval/recording_metrics.h"

#include "eval/eval_test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

namespace earmag::eval {
namespace {

using testing::at;
using testing::SyntheticRecording;
using testing::temp_path;
using testing::times_80hz;

constexpr double kG = 9.80665;
constexpr double kHorizontalUt = 19.0;  // Earth field, roughly Cambridge UK
constexpr double kDownUt = 45.0;
constexpr double kDeg = M_PI / 180.0;

// Body-to-world rotation (world x north, y west, z up) of a bud whose x axis
// has heading psi (clockwise from north) and is pitched nose-up by theta.
Eigen::Matrix3d pose(double psi_deg, double pitch_deg) {
  return (Eigen::AngleAxisd(-psi_deg * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-pitch_deg * kDeg, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

struct Model {
  std::array<double, 3> offset{};
  std::array<double, 3> scale{1, 1, 1};
};

std::array<double, 3> raw_field(const Eigen::Matrix3d& r, const Model& m) {
  const Eigen::Vector3d body = r.transpose() * Eigen::Vector3d(kHorizontalUt, 0, -kDownUt);
  std::array<double, 3> raw{};
  for (int k = 0; k < 3; ++k) {
    const auto i = static_cast<size_t>(k);
    raw[i] = static_cast<float>(m.scale[i] * body[k] + m.offset[i]);  // as recorded: float32
  }
  return raw;
}

// One bud over [0, end): truth (with the model) at 20 Hz, IMU at 100 Hz, mag at 80 Hz.
void write_bud(SyntheticRecording& r, const std::string& device, double end_s,
               const std::function<double(double)>& psi, double pitch_deg,
               const std::function<Model(double)>& model, double mag_end_s = 1e9) {
  for (int i = 0; 0.05 * i <= end_s + 1e-9; ++i) {
    const double t = 0.05 * i;
    const Model m = model(t);
    r.truth_model(device, at(t), testing::wrap360(psi(t)), m.offset, m.scale);
  }
  for (int i = 0; 0.01 * i < end_s - 1e-9; ++i) {
    const double t = 0.01 * i;
    const Eigen::Vector3d up = pose(psi(t), pitch_deg).transpose() * Eigen::Vector3d::UnitZ();
    const double yaw_rate = (psi(t + 1e-3) - psi(t - 1e-3)) / 2e-3 * kDeg;  // clockwise: about -z
    r.imu(device, at(t), {kG * up.x(), kG * up.y(), kG * up.z()}, {0, 0, -yaw_rate});
  }
  for (double t : times_80hz(0.0, std::min(end_s, mag_end_s))) r.mag(device, at(t), raw_field(pose(psi(t), pitch_deg), model(t)));
}

RecordingMetrics evaluate_path(const std::string& path) {
  auto m = evaluate_file(path, {});
  EXPECT_TRUE(m.ok()) << (m ? "" : m.error().message);
  return m ? *m : RecordingMetrics{};
}

TEST(Baselines, OracleIsExactAndUncalibratedMatchesTheOffsetsForALevelNoiselessBud) {
  auto psi = [](double t) { return 10.0 + 15.0 * t; };
  const Model model{{30.0, -20.0, 10.0}, {1.04, 0.97, 1.0}};
  SyntheticRecording r(temp_path("level.mcap"));
  r.scramble = true;  // baselines must follow sample time, not file order
  write_bud(r, "u0/left", 20.0, psi, 0.0, [&](double) { return model; });
  r.heading("u0/left", at(1.0), psi(1.0), true);
  r.calibration("u0/left", at(1.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  const EntityMetrics d = evaluate_path(r.path()).devices.at("u0/left");

  // Level: the heading of a raw field is atan2(y, x); no gravity estimate needed.
  double sq = 0;
  uint64_t n = 0;
  for (double t : times_80hz(1.0, 20.0)) {
    const auto raw = raw_field(pose(psi(t), 0.0), model);
    const double e = domain::angle_diff_deg(std::atan2(raw[1], raw[0]) / kDeg, psi(t));
    sq += e * e;
    ++n;
  }
  EXPECT_EQ(d.uncalibrated.samples, n);
  EXPECT_NEAR(*d.uncalibrated.rmse_deg, std::sqrt(sq / static_cast<double>(n)), 1e-3);
  EXPECT_GT(*d.uncalibrated.rmse_deg, 30.0);
  // The compass with the true calibration is exact on every sample; the
  // orientation filter once settled (its tilt low-pass fills over 3 s from the
  // first IMU sample at t = 0, the heading 0.5 s later), then exact too.
  EXPECT_EQ(d.compass_oracle.samples, n);
  EXPECT_LT(*d.compass_oracle.rmse_deg, 1e-3);
  EXPECT_GE(d.oracle.samples, n - 80 * 3);
  EXPECT_LT(d.oracle.samples, n);
  EXPECT_LT(*d.oracle.rmse_deg, 0.01);
  EXPECT_DOUBLE_EQ(*d.uncalibrated.valid_fraction, 1.0);  // baselines are all valid
}

TEST(Baselines, KnownOffsetGivesAKnownUncalibratedError) {
  // Facing north, an offset of |B_h| along y turns the raw field by exactly 45 deg.
  SyntheticRecording r(temp_path("offset45.mcap"));
  write_bud(r, "u0/left", 10.0, [](double) { return 0.0; }, 0.0,
            [](double) { return Model{{0.0, kHorizontalUt, 0.0}, {1, 1, 1}}; });
  r.heading("u0/left", at(1.0), 0.0, true);
  r.calibration("u0/left", at(1.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  const EntityMetrics d = evaluate_path(r.path()).devices.at("u0/left");
  EXPECT_NEAR(*d.uncalibrated.rmse_deg, 45.0, 1e-3);
  EXPECT_NEAR(*d.uncalibrated.mean_abs_deg, 45.0, 1e-3);
  EXPECT_NEAR(*d.uncalibrated.p95_deg, 45.0, 1e-3);
  EXPECT_LT(*d.oracle.rmse_deg, 1e-3);
  EXPECT_FALSE(d.oracle_ratio().has_value());  // a zero oracle RMSE has no ratio
}

TEST(Baselines, TiltedBudIsCompensatedWithTheRecordedImu) {
  const Model model{{-12.0, 25.0, 5.0}, {0.98, 1.03, 1.01}};
  SyntheticRecording r(temp_path("tilted.mcap"));
  write_bud(r, "u0/left", 10.0, [](double) { return 70.0; }, 30.0, [&](double) { return model; });
  r.heading("u0/left", at(1.0), 70.0, true);
  r.calibration("u0/left", at(1.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  const EntityMetrics d = evaluate_path(r.path()).devices.at("u0/left");
  EXPECT_LT(*d.oracle.rmse_deg, 1e-3);
  // Without tilt compensation the oracle field would give atan2(y, x) of the
  // pitched body field: far from 70 deg.
  Model none;
  const auto body = raw_field(pose(70.0, 30.0), none);
  EXPECT_GT(std::abs(domain::angle_diff_deg(std::atan2(body[1], body[0]) / kDeg, 70.0)), 5.0);
  // Uncalibrated: the raw field seen in the world frame points az (clockwise)
  // away from north, so the heading it gives is off by -az.
  const auto raw = raw_field(pose(70.0, 30.0), model);
  const Eigen::Vector3d w = pose(70.0, 30.0) * Eigen::Vector3d(raw[0], raw[1], raw[2]);
  const double az = std::atan2(-w.y(), w.x()) / kDeg;
  EXPECT_NEAR(*d.uncalibrated.rmse_deg, std::abs(az), 1e-3);
  EXPECT_GT(std::abs(std::abs(az) - std::abs(domain::angle_diff_deg(std::atan2(raw[1], raw[0]) / kDeg, 70.0))), 1.0);
}

TEST(Baselines, OracleUsesTheTrueModelAtOrBeforeEachSample) {
  // The offset jumps at 10 s (a bud back from its case); truth says so from 10 s.
  auto model = [](double t) {
    return t < 10.0 - 1e-9 ? Model{{30.0, -20.0, 10.0}, {1, 1, 1}} : Model{{45.0, -5.0, 10.0}, {1, 1, 1}};
  };
  SyntheticRecording r(temp_path("jump.mcap"));
  write_bud(r, "u0/left", 20.0, [](double t) { return 200.0 - 12.0 * t; }, 0.0, model);
  r.heading("u0/left", at(1.0), 188.0, true);
  r.calibration("u0/left", at(1.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  const EntityMetrics d = evaluate_path(r.path()).devices.at("u0/left");
  EXPECT_LT(*d.oracle.max_deg, 1e-3);
}

// A still head facing 100 deg; the left bud sits 10 deg right of it, the right
// bud 10 deg left. Left is exact uncalibrated (no offset); right's offset makes
// its uncalibrated heading e_r off, so the facing directions they give are 100
// and 100 + e_r, and their circular mean is e_r / 2 off.
double right_uncalibrated_error(const Model& right) {
  const auto raw = raw_field(pose(90.0, 0.0), right);
  return domain::angle_diff_deg(std::atan2(raw[1], raw[0]) / kDeg, 90.0);
}

void write_still_user(SyntheticRecording& r, const Model& right, double right_mag_end_s) {
  testing::truth_track(r, "u0/head", 0.0, 20.0, [](double) { return 100.0; });
  write_bud(r, "u0/left", 20.0, [](double) { return 110.0; }, 0.0, [](double) { return Model{}; });
  write_bud(r, "u0/right", 20.0, [](double) { return 90.0; }, 0.0, [&](double) { return right; }, right_mag_end_s);
  for (double t : times_80hz(0.0, 20.0)) r.fused("u0", at(t), 100.0, t >= 1.0 - 1e-9);
  r.calibration("u0/left", at(1.0), msg::CALIBRATION_COMMITTED, 1);
  r.calibration("u0/right", at(1.0), msg::CALIBRATION_COMMITTED, 1);
}

TEST(Baselines, FusedBaselinesMoveEachBudToTheFacingDirectionWithTheTrueMountingYaw) {
  const Model right{{8.0, 0.0, 0.0}, {1, 1, 1}};
  const double e_r = right_uncalibrated_error(right);
  ASSERT_GT(std::abs(e_r), 10.0);
  SyntheticRecording r(temp_path("fusedbase.mcap"));
  write_still_user(r, right, 1e9);
  ASSERT_TRUE(r.close());
  const RecordingMetrics m = evaluate_path(r.path());
  EXPECT_NEAR(*m.devices.at("u0/right").uncalibrated.rmse_deg, std::abs(e_r), 1e-3);
  EXPECT_LT(*m.devices.at("u0/left").uncalibrated.rmse_deg, 1e-3);
  const EntityMetrics& f = m.fused.at("u0");
  EXPECT_NEAR(*f.uncalibrated.rmse_deg, std::abs(e_r) / 2.0, 1e-3);
  EXPECT_NEAR(*f.uncalibrated.mean_abs_deg, std::abs(e_r) / 2.0, 1e-3);
  EXPECT_LT(*f.oracle.rmse_deg, 1e-3);
  EXPECT_NEAR(*f.errors.rmse_deg, 0.0, 1e-3);
}

TEST(Baselines, FusedBaselinesPairOnlyBudsAtMostTwoHundredMillisecondsApart) {
  // The right bud's magnetometer stops at 10 s: from 10.2 s the left bud is alone.
  const Model right{{8.0, 0.0, 0.0}, {1, 1, 1}};
  const double e_r = right_uncalibrated_error(right);
  SyntheticRecording r(temp_path("fusedskew.mcap"));
  write_still_user(r, right, 10.0);
  ASSERT_TRUE(r.close());
  const EntityMetrics f = evaluate_path(r.path()).fused.at("u0");
  // One fused baseline per bud sample from 1 s: both buds in [1, 10) (2 x 720),
  // left samples up to 10.1875 s still pair with right's last (16), the
  // remaining 784 left samples are alone and exact.
  const double paired = 2 * 720 + 16, total = paired + 784;
  EXPECT_EQ(f.uncalibrated.samples, static_cast<uint64_t>(total));
  EXPECT_NEAR(*f.uncalibrated.rmse_deg, std::abs(e_r) / 2.0 * std::sqrt(paired / total), 1e-3);
}

}  // namespace
}  // namespace earmag::eval
