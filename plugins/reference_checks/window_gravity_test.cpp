// The up direction of a walking, nodding, turning head: the gyro-carried span
// recovers it where the window's plain mean cannot; gaps and empty buffers.
#include "window_gravity.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>

namespace earmag::reference_checks {
namespace {

constexpr double kG = 9.80665;
constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;
constexpr double kPi = M_PI;

// Head attitude R(t) = Rz(yaw) · Ry(pitch): turning at 0.5 rad/s, nodding
// ±10° at 0.5 Hz; steps at 1.8 Hz push 2 m/s² up-down and 1 m/s² fore-aft.
struct Walk {
  double yaw(double t) const { return 0.5 * t; }
  double pitch(double t) const { return 10.0 * kPi / 180 * std::sin(2 * kPi * 0.5 * t); }
  Eigen::Matrix3d attitude(double t) const {
    return (Eigen::AngleAxisd(yaw(t), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch(t), Eigen::Vector3d::UnitY()))
        .toRotationMatrix();
  }
  ImuPoint sample(double t) const {
    const Eigen::Matrix3d r = attitude(t);
    const double step = 2 * kPi * 1.8 * t;
    const Eigen::Vector3d forward(std::cos(yaw(t)), std::sin(yaw(t)), 0);
    const Eigen::Vector3d accel_world = Eigen::Vector3d(0, 0, 2.0 * std::sin(step)) + 1.0 * std::sin(step + 1.0) * forward;
    const Eigen::Vector3d f = r.transpose() * (Eigen::Vector3d(0, 0, kG) + accel_world);
    const double pitch_rate = 10.0 * kPi / 180 * 2 * kPi * 0.5 * std::cos(2 * kPi * 0.5 * t);
    const Eigen::Vector3d w =
        Eigen::AngleAxisd(pitch(t), Eigen::Vector3d::UnitY()).toRotationMatrix().transpose() * Eigen::Vector3d(0, 0, 0.5) +
        Eigen::Vector3d(0, pitch_rate, 0);
    ImuPoint p;
    p.time_ns = kT0 + static_cast<int64_t>(std::llround(t * 1e9));
    p.ax_mps2 = static_cast<float>(f.x());
    p.ay_mps2 = static_cast<float>(f.y());
    p.az_mps2 = static_cast<float>(f.z());
    p.gx_radps = static_cast<float>(w.x());
    p.gy_radps = static_cast<float>(w.y());
    p.gz_radps = static_cast<float>(w.z());
    p.gyro_radps = static_cast<float>(w.norm());
    return p;
  }
  Eigen::Vector3d up(double t) const { return attitude(t).transpose() * Eigen::Vector3d::UnitZ(); }
};

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / kPi;
}

SampleRing<ImuPoint> ring_of(const Walk& w, double from_s, double to_s, double gap_from_s = -1, double gap_to_s = -1) {
  SampleRing<ImuPoint> ring({20.0, 100000, 40});
  for (int k = static_cast<int>(from_s * 100); k < static_cast<int>(to_s * 100); ++k) {
    const double t = k / 100.0;
    if (t >= gap_from_s && t < gap_to_s) continue;
    ring.offer(w.sample(t));
  }
  return ring;
}

Eigen::Vector3d vec(const double* v) { return {v[0], v[1], v[2]}; }

TEST(WindowGravity, AWalksStepsCancelOverTheSpanWhileThePlainWindowMeanIsTilted) {
  const Walk w;
  const double tc = 10.13;  // not a multiple of any period
  const auto ring = ring_of(w, 0, 20);
  const WindowGravity g = window_gravity(ring, kT0 + static_cast<int64_t>(tc * 1e9), 2.0, 0.25);
  EXPECT_EQ(g.samples, 401u);
  EXPECT_NEAR(g.span_s, 4.0, 0.011);
  const double carried = angle_deg(vec(g.up_mps2), w.up(tc));
  EXPECT_LT(carried, 0.3);
  // The same span without the gyro's rotation, and the 0.5 s window's mean:
  // both degrees off, which is what the reference's heading would inherit.
  const WindowGravity plain = window_gravity(ring, kT0 + static_cast<int64_t>(tc * 1e9), 0.25, 0.25);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : ring.samples())
    if (std::abs(static_cast<double>(p.time_ns - kT0) * 1e-9 - tc) <= 0.25) mean += Eigen::Vector3d(p.ax_mps2, p.ay_mps2, p.az_mps2);
  EXPECT_GT(angle_deg(mean, w.up(tc)), 0.5) << "carried " << carried;
  EXPECT_LT(carried * 3, angle_deg(mean, w.up(tc)));
  EXPECT_NEAR(angle_deg(vec(plain.up_mps2), mean), 0.0, 0.5) << "a 0.25 s half span is about the window's mean";
}

TEST(WindowGravity, TheSpanStopsAtAGapAndAtTheBuffersEnd) {
  const Walk w;
  // The bud was away over [7, 9) s: the rotation across the gap is unknown.
  const auto ring = ring_of(w, 0, 11, 7.0, 9.0);
  const WindowGravity g = window_gravity(ring, kT0 + 10'000'000'000LL, 2.0, 0.25);
  EXPECT_NEAR(g.span_s, 1.99, 0.011) << "from 9.00 s to the last sample at 10.99 s";
  EXPECT_EQ(g.samples, 200u);
  EXPECT_LT(angle_deg(vec(g.up_mps2), w.up(10.0)), 1.5);
}

TEST(WindowGravity, NoSampleNearTheCentreGivesNothing) {
  const Walk w;
  const auto ring = ring_of(w, 0, 5);
  EXPECT_EQ(window_gravity(ring, kT0 + 9'000'000'000LL, 2.0, 0.25).samples, 0u);
  EXPECT_EQ(window_gravity(SampleRing<ImuPoint>({10.0, 100, 40}), kT0, 2.0, 0.25).samples, 0u);
}

}  // namespace
}  // namespace earmag::reference_checks
