// Unit tests of earmag::domain::OrientationFilter on synthetic data with known truth.
//
// Build and run (from the repository root):
//   nice -n 10 g++ -O2 -std=c++17 -I/usr/include/eigen3 -Icore/domain/include core/domain/src/orientation_filter_test.cpp core/domain/src/orientation_filter.cpp -lgtest -lgtest_main -pthread -o /tmp/ofilter/orientation_filter_test && /tmp/ofilter/orientation_filter_test
//
// The synthetic body: world frame north-west-up, field 48 µT with 60° dip pointing
// north; the body turns its head (yaw sweeps, pitch and roll nods) with a known
// quaternion q(t). Gyro = exact incremental rotation / dt + bias + noise; accelerometer
// = gravity in body (+ optional acceleration) + noise; magnetometer = q(t − latency)⁻¹·B
// (+ optional disturbance) + noise, stamped t. IMU and magnetometer have their own
// rates and clocks and can be delivered in batches.
#include "earmag/domain/orientation_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

namespace earmag::domain {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
using Vec3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;

double wrap180(double d) {
  d = std::fmod(d + 180.0, 360.0);
  if (d < 0) d += 360.0;
  return d - 180.0;
}

double heading_of(const Quat& q) {
  const Vec3 x = q * Vec3::UnitX();
  double h = std::atan2(-x.y(), x.x()) / kDeg;
  return h < 0 ? h + 360.0 : h;
}

double tilt_error_deg(const Quat& est, const Quat& truth) {
  const Vec3 a = est.conjugate() * Vec3::UnitZ(), b = truth.conjugate() * Vec3::UnitZ();
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

// Truth motion: heading sweeps plus slow drift, nods; `still` returns true where the
// body is held still (the motion is frozen there).
struct Motion {
  double yaw0_deg = 30, yaw_amp_deg = 60, yaw_hz = 0.25, yaw_drift_dps = 3, tilt_amp_deg = 12;
  std::function<bool(double)> still = [](double) { return false; };
};

struct SimConfig {
  double duration_s = 120;
  double imu_hz = 100, mag_hz = 80;
  double mag_latency_s = 0;
  Vec3 gyro_bias_dps = Vec3::Zero();
  double gyro_noise_dps = 0.05, acc_noise = 0.03, mag_noise_ut = 0.3;
  double field_ut = 48, dip_deg = 60;
  int imu_batch = 1, mag_batch = 1;  // samples delivered together
  // disturbance: world-frame field added at time t (µT)
  std::function<Vec3(double)> disturbance = [](double) { return Vec3::Zero(); };
  std::function<Vec3(double)> extra_accel_world = [](double) { return Vec3::Zero(); };
  unsigned seed = 7;
};

struct Sample {
  double t;
  bool imu;
  Vec3 a, b;  // imu: gyro, acc; mag: mag
};

// Generates the two streams, merged in delivery order (batches: a stream's samples are
// delivered when its batch is full, so magnetometer samples can be older than the newest IMU).
std::vector<Sample> simulate(const SimConfig& c, const Motion& m, std::vector<std::pair<double, Quat>>* truth) {
  std::mt19937 rng(c.seed);
  std::normal_distribution<double> n01(0, 1);
  const Vec3 B(c.field_ut * std::cos(c.dip_deg * kDeg), 0, -c.field_ut * std::sin(c.dip_deg * kDeg));
  const double g = 9.80665;
  // precompute truth on a fine grid for speed
  const double grid = 0.001;
  const int ng = static_cast<int>(c.duration_s / grid) + 2;
  std::vector<Quat> qs(static_cast<size_t>(ng));
  {
    // incremental version of Motion::at (same formula, moving-time accumulated once)
    double tm = 0;
    for (int i = 0; i < ng; ++i) {
      const double t = i * grid;
      if (i > 0 && !m.still(t)) tm += grid;
      const double yaw =
          m.yaw0_deg * kDeg + m.yaw_amp_deg * kDeg * std::sin(2 * kPi * m.yaw_hz * tm) + m.yaw_drift_dps * kDeg * tm;
      const double pitch = m.tilt_amp_deg * kDeg * std::sin(2 * kPi * 0.13 * tm + 0.4);
      const double roll = 0.7 * m.tilt_amp_deg * kDeg * std::sin(2 * kPi * 0.21 * tm + 1.1);
      qs[static_cast<size_t>(i)] = Quat(Eigen::AngleAxisd(-yaw, Vec3::UnitZ()) *
                                        Eigen::AngleAxisd(-pitch, Vec3::UnitY()) * Eigen::AngleAxisd(roll, Vec3::UnitX()));
    }
  }
  auto q_at = [&](double t) {
    const double u = std::clamp(t / grid, 0.0, ng - 1.001);
    const int i = static_cast<int>(u);
    return qs[static_cast<size_t>(i)].slerp(u - i, qs[static_cast<size_t>(i + 1)]);
  };
  std::vector<Sample> imu, mag;
  const double t0 = 1.0;  // clocks start at 1 s
  for (int i = 0;; ++i) {
    const double t = t0 + i / c.imu_hz;
    if (t - t0 > c.duration_s) break;
    const double tr = t - t0;
    const Quat q = q_at(tr), qp = q_at(std::max(0.0, tr - 1 / c.imu_hz));
    const Eigen::AngleAxisd d(qp.conjugate() * q);
    Vec3 w = d.axis() * d.angle() * c.imu_hz;
    if (i == 0) w.setZero();
    Vec3 gyr = w + c.gyro_bias_dps * kDeg + c.gyro_noise_dps * kDeg * Vec3(n01(rng), n01(rng), n01(rng));
    Vec3 acc = q.conjugate() * (Vec3(0, 0, g) + c.extra_accel_world(tr)) + c.acc_noise * Vec3(n01(rng), n01(rng), n01(rng));
    imu.push_back({t, true, gyr, acc});
    if (truth) truth->push_back({t, q});
  }
  for (int i = 0;; ++i) {
    const double t = t0 + 0.0037 + i / c.mag_hz;  // its own clock phase
    if (t - t0 > c.duration_s) break;
    const double tr = t - t0;
    const Quat q = q_at(std::max(0.0, tr - c.mag_latency_s));
    const Vec3 mg = q.conjugate() * (B + c.disturbance(tr)) + c.mag_noise_ut * Vec3(n01(rng), n01(rng), n01(rng));
    mag.push_back({t, false, mg, Vec3::Zero()});
  }
  // merge by batches
  std::vector<Sample> out;
  size_t i = 0, j = 0;
  while (i < imu.size() || j < mag.size()) {
    const size_t ie = std::min(imu.size(), i + static_cast<size_t>(c.imu_batch));
    const size_t je = std::min(mag.size(), j + static_cast<size_t>(c.mag_batch));
    // deliver whichever batch completes first (its last sample's time)
    const double ti = i < imu.size() ? imu[ie - 1].t : 1e300;
    const double tj = j < mag.size() ? mag[je - 1].t : 1e300;
    if (ti <= tj) {
      for (; i < ie; ++i) out.push_back(imu[i]);
    } else {
      for (; j < je; ++j) out.push_back(mag[j]);
    }
  }
  return out;
}

int64_t ns(double t) { return static_cast<int64_t>(std::llround(t * 1e9)); }

struct RunStats {
  double heading_rms = 0, tilt_rms = 0, max_heading_err = 0;
  double innovation_rms = 0;  // magnetometer heading innovations, degrees
  long n = 0, n_mag = 0;
  double frac_within_3sigma = 0;
};

// Runs the filter; `each` is called after every IMU sample with (t, filter, truth q).
RunStats run(OrientationFilter& f, const std::vector<Sample>& s, const std::vector<std::pair<double, Quat>>& truth,
             double score_from_s, std::function<void(double, const OrientationFilter&, const Quat&)> each = nullptr) {
  RunStats r;
  size_t k = 0;
  double she = 0, ste = 0, sie = 0;
  long in3 = 0;
  for (const Sample& x : s) {
    if (x.imu) {
      EXPECT_EQ(f.update_imu(ns(x.t), x.a, x.b), FilterInput::kAccepted);
      while (k < truth.size() && truth[k].first < x.t - 1e-9) ++k;
      const Quat& qt = truth[k].second;
      if (each) each(x.t, f, qt);
      if (x.t - 1.0 >= score_from_s) {
        const double he = wrap180(f.heading_deg() - heading_of(qt));
        const double te = tilt_error_deg(f.orientation(), qt);
        she += he * he;
        ste += te * te;
        r.max_heading_err = std::max(r.max_heading_err, std::fabs(he));
        if (std::fabs(he) <= 3 * f.heading_sigma_deg()) ++in3;
        ++r.n;
      }
    } else {
      const FilterInput res = f.update_mag(ns(x.t), x.a);
      EXPECT_TRUE(res == FilterInput::kAccepted || res == FilterInput::kNoImuYet) << to_string(res);
      if (x.t - 1.0 >= score_from_s && f.heading_initialized()) {
        sie += f.last_heading_innovation_deg() * f.last_heading_innovation_deg();
        ++r.n_mag;
      }
    }
  }
  if (r.n) {
    r.heading_rms = std::sqrt(she / r.n);
    r.tilt_rms = std::sqrt(ste / r.n);
    r.frac_within_3sigma = static_cast<double>(in3) / r.n;
    if (r.n_mag) r.innovation_rms = std::sqrt(sie / r.n_mag);
  }
  return r;
}

TEST(OrientationFilter, ConvergesAndTracksHeadingAndTilt) {
  SimConfig c;
  Motion m;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  const RunStats r = run(f, s, truth, 30.0);
  EXPECT_TRUE(f.tilt_initialized());
  EXPECT_TRUE(f.heading_initialized());
  EXPECT_LT(r.heading_rms, 1.0);
  EXPECT_LT(r.max_heading_err, 3.0);
  EXPECT_LT(r.tilt_rms, 0.5);
  EXPECT_GT(r.frac_within_3sigma, 0.95);
  EXPECT_LT(f.heading_sigma_deg(), 4.0);
  EXPECT_GT(f.heading_sigma_deg(), 0.05);
  EXPECT_NEAR(f.mag_ref_norm_ut(), 48.0, 1.0);
  EXPECT_NEAR(f.mag_ref_dip_deg(), 60.0, 1.0);
}

TEST(OrientationFilter, HeadingFromAnyStartHeading) {
  for (double yaw0 : {0.0, 100.0, 200.0, 300.0, 359.0}) {
    SimConfig c;
    c.duration_s = 40;
    Motion m;
    m.yaw0_deg = yaw0;
    m.yaw_drift_dps = 0;
    m.yaw_amp_deg = 20;
    std::vector<std::pair<double, Quat>> truth;
    const auto s = simulate(c, m, &truth);
    OrientationFilter f;
    const RunStats r = run(f, s, truth, 15.0);
    EXPECT_LT(r.heading_rms, 1.0) << "start heading " << yaw0;
  }
}

TEST(OrientationFilter, EstimatesGyroBiasAtRestAndInMotion) {
  SimConfig c;
  c.duration_s = 150;
  c.gyro_bias_dps = Vec3(0.4, -0.3, 0.5);
  Motion m;
  // still for 10 s at the start and 8 s in the middle
  m.still = [](double t) { return t < 10 || (t > 80 && t < 88); };
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  bool saw_rest = false;
  Vec3 bias_after_first_rest = Vec3::Zero();
  const RunStats r = run(f, s, truth, 40.0, [&](double t, const OrientationFilter& g, const Quat&) {
    saw_rest = saw_rest || g.at_rest();
    if (std::fabs(t - 1.0 - 10.0) < 0.005) bias_after_first_rest = g.gyro_bias_radps() / kDeg;
  });
  EXPECT_TRUE(saw_rest);
  // after the first 10 s rest (8.5 s detected): all three axes within 0.1 °/s
  EXPECT_LT((bias_after_first_rest - c.gyro_bias_dps).cwiseAbs().maxCoeff(), 0.1) << bias_after_first_rest.transpose();
  const Vec3 b = f.gyro_bias_radps() / kDeg;
  EXPECT_LT((b - c.gyro_bias_dps).cwiseAbs().maxCoeff(), 0.05) << b.transpose();
  EXPECT_LT(r.heading_rms, 1.0);
  EXPECT_LT(r.tilt_rms, 0.5);
}

TEST(OrientationFilter, EstimatesHorizontalBiasInMotionWithoutRest) {
  // No rest at all: the horizontal bias (in the world frame) is observable from the tilt
  // correction; with the body nodding, all body axes get horizontal at times.
  SimConfig c;
  c.duration_s = 200;
  c.gyro_bias_dps = Vec3(0.5, -0.4, 0.0);
  Motion m;
  m.tilt_amp_deg = 30;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  const RunStats r = run(f, s, truth, 60.0);
  const Vec3 b = f.gyro_bias_radps() / kDeg;
  EXPECT_NEAR(b.x(), 0.5, 0.15) << b.transpose();
  EXPECT_NEAR(b.y(), -0.4, 0.15) << b.transpose();
  EXPECT_LT(r.tilt_rms, 0.7);
}

TEST(OrientationFilter, LearnsVerticalBiasWithoutRest) {
  // No rest, a vertical-axis bias (not observable from gravity while level): the head's
  // nods make it observable through the tilt's motion updates, and the heading must lag
  // far less than the b·tau_mag a heading-only correction would leave (0.4 °/s × 3 s).
  // The magnetometer's own vertical-bias update (an option) learns it too.
  SimConfig c;
  c.duration_s = 400;
  c.gyro_bias_dps = Vec3(0, 0, 0.4);
  Motion m;
  m.tilt_amp_deg = 5;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  for (const bool from_mag : {false, true}) {
    OrientationFilterOptions o;
    o.mag_bias_estimation = from_mag;
    OrientationFilter f(o);
    const RunStats r = run(f, s, truth, 300.0);
    EXPECT_GT(f.gyro_bias_radps().z() / kDeg, 0.15) << from_mag;
    EXPECT_LT(f.gyro_bias_radps().z() / kDeg, 0.45) << from_mag;
    EXPECT_LT(r.heading_rms, 0.6 * 0.4 * o.tau_mag_min_s) << from_mag;
    EXPECT_GT(r.frac_within_3sigma, 0.95) << from_mag;
  }
}

TEST(OrientationFilter, CoastsThroughDisturbanceWithGrowingSigmaAndRecovers) {
  SimConfig c;
  c.duration_s = 130;
  // a 25 µT disturbance from 70 s to 95 s whose direction changes (walking past steel,
  // a magnet moved about): not a homogeneous new field, so it must not be accepted
  c.disturbance = [](double t) {
    return (t > 70 && t < 95) ? Vec3(25 * std::cos(0.7 * t), 25 * std::sin(0.7 * t), 8) : Vec3::Zero();
  };
  Motion m;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  double sigma_start = -1, sigma_prev = 0, sigma_end = 0, max_err_coast = 0, sigma_after = 0;
  bool monotone = true, coasted = false, undisturbed_after = false;
  long coast_samples = 0, coast_within3 = 0;
  run(f, s, truth, 0.0, [&](double t, const OrientationFilter& g, const Quat& q) {
    const double tr = t - 1.0;
    const double err = std::fabs(wrap180(g.heading_deg() - heading_of(q)));
    if (tr > 71 && tr < 95) {
      if (g.mag_state() == MagState::kDisturbedCoasting) {
        coasted = true;
        if (sigma_start < 0) sigma_start = g.heading_sigma_deg();
        if (g.heading_sigma_deg() + 1e-9 < sigma_prev) monotone = false;
        sigma_prev = g.heading_sigma_deg();
        sigma_end = g.heading_sigma_deg();
        max_err_coast = std::max(max_err_coast, err);
        ++coast_samples;
        if (err <= 3 * g.heading_sigma_deg()) ++coast_within3;
      }
    }
    if (tr > 125) {
      undisturbed_after = undisturbed_after || g.mag_state() == MagState::kUndisturbed;
      sigma_after = g.heading_sigma_deg();
    }
  });
  EXPECT_TRUE(coasted);
  EXPECT_GT(coast_samples, 20 * 100);  // coasting for (almost) the whole disturbance
  EXPECT_TRUE(monotone);
  EXPECT_GT(sigma_end, sigma_start * 1.2);  // grows while coasting...
  // ...bounded: no faster than the vertical-bias prior (0.5 °/s) plus the scale error allows
  EXPECT_LT(sigma_end, sigma_start + 0.6 * 25 + 1.0);
  EXPECT_LT(max_err_coast, 2.0);            // the gyro holds the heading
  EXPECT_GT(static_cast<double>(coast_within3) / coast_samples, 0.99);
  EXPECT_TRUE(undisturbed_after);
  EXPECT_LT(sigma_after, sigma_end);
  EXPECT_LT(std::fabs(wrap180(f.heading_deg() - heading_of(truth.back().second))), 1.5);
}

TEST(OrientationFilter, CoastingIsBoundedInTime) {
  // A disturbance that does not end (a field 10–50 % too strong, changing, for 110 s):
  // the filter coasts for at most mag_max_rejection_s, then re-converges on the
  // magnetometer at a reduced gain.
  SimConfig c;
  c.duration_s = 160;
  c.disturbance = [](double t) {
    const Vec3 B(48 * std::cos(60 * kDeg), 0, -48 * std::sin(60 * kDeg));
    return t > 50 ? Vec3((0.3 + 0.2 * std::sin(0.5 * t)) * B) : Vec3::Zero();
  };
  Motion m;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  double first_coast = -1, stretch_start = -1, longest = 0;
  bool reconverging_after = false;
  run(f, s, truth, 0.0, [&](double t, const OrientationFilter& g, const Quat&) {
    const double tr = t - 1.0;
    if (g.mag_state() == MagState::kDisturbedCoasting && tr > 45) {
      if (first_coast < 0) first_coast = tr;
      if (stretch_start < 0) stretch_start = tr;
      longest = std::max(longest, tr - stretch_start);
    } else {
      stretch_start = -1;
    }
    if (tr > 130) reconverging_after = reconverging_after || g.mag_state() == MagState::kReconverging;
  });
  ASSERT_GT(first_coast, 0);
  EXPECT_LT(first_coast, 52);
  // no coasting stretch longer than the bound (brief undisturbed moments pay back the
  // rejection budget at mag_rejection_factor × the rate it was spent [VQF])
  EXPECT_LE(longest, f.options().mag_max_rejection_s + 1.0);
  EXPECT_GT(longest, f.options().mag_max_rejection_s - 2.0);
  EXPECT_TRUE(reconverging_after);
}

TEST(OrientationFilter, AcceptsANewHomogeneousField) {
  // The field's norm changes for good (another building): 20 % stronger, same azimuth.
  // The filter must coast first, then accept the new field while the head turns.
  SimConfig c;
  c.duration_s = 160;
  c.disturbance = [](double t) {
    const Vec3 B(48 * std::cos(60 * kDeg), 0, -48 * std::sin(60 * kDeg));
    return t > 60 ? Vec3(0.2 * B) : Vec3::Zero();
  };
  Motion m;
  m.yaw_amp_deg = 90;  // turns ≥ 20 °/s most of the time
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  bool coasted = false;
  run(f, s, truth, 0.0, [&](double, const OrientationFilter& g, const Quat&) {
    coasted = coasted || g.mag_state() == MagState::kDisturbedCoasting;
  });
  EXPECT_TRUE(coasted);
  EXPECT_NE(f.mag_state(), MagState::kDisturbedCoasting);
  EXPECT_NEAR(f.mag_ref_norm_ut(), 48 * 1.2, 2.0);
  EXPECT_LT(std::fabs(wrap180(f.heading_deg() - heading_of(truth.back().second))), 1.5);
}

// A head that moves without turning (a walk straight on: |ω| well below
// mag_new_min_gyro_dps, never at rest) after the field was forgotten (a new
// calibration): the first field is learned within mag_new_first_time_s, not
// left at the reduced re-converging gain for as long as the walk lasts.
TEST(OrientationFilter, LearnsTheFirstFieldWhileMovingWithoutTurning) {
  auto disturbed_after_restart = [](bool in_motion) {
    SimConfig c;
    c.duration_s = 40;
    Motion m;
    m.yaw_amp_deg = 3;
    m.yaw_drift_dps = 0;
    m.tilt_amp_deg = 4;
    std::vector<std::pair<double, Quat>> truth;
    const auto s = simulate(c, m, &truth);
    OrientationFilterOptions o;
    o.mag_first_field_in_motion = in_motion;
    OrientationFilter f(o);
    bool restarted = false, rested = false;
    run(f, s, truth, 0.0, [&](double t, const OrientationFilter& g, const Quat&) {
      if (t >= 20 && !restarted) {
        const_cast<OrientationFilter&>(g).restart_heading();
        restarted = true;
      }
      if (t >= 20) rested = rested || g.at_rest();
    });
    EXPECT_FALSE(rested);
    return f.mag_disturbed();  // no field learned yet counts as disturbed
  };
  EXPECT_FALSE(disturbed_after_restart(true));
  EXPECT_TRUE(disturbed_after_restart(false));  // VQF's rule: waits for a turn
}

// relearn_field() forgets the field and keeps the heading: with a noisy
// magnetometer, the gyro-carried heading stays right where restart_heading()
// starts again from the magnetometer's first samples.
TEST(OrientationFilter, RelearningTheFieldKeepsTheHeading) {
  auto worst_after = [](bool relearn) {
    SimConfig c;
    c.duration_s = 70;
    c.mag_noise_ut = 4.0;  // ~10 deg of heading per sample
    Motion m;
    std::vector<std::pair<double, Quat>> truth;
    const auto s = simulate(c, m, &truth);
    OrientationFilter f;
    bool done = false;
    double worst = 0;
    run(f, s, truth, 0.0, [&](double t, const OrientationFilter& g, const Quat& q) {
      if (t >= 60 && !done) {
        auto& h = const_cast<OrientationFilter&>(g);
        relearn ? h.relearn_field() : h.restart_heading();
        done = true;
      }
      if (t >= 60 && t < 62) worst = std::max(worst, std::fabs(wrap180(g.heading_deg() - heading_of(q))));
    });
    EXPECT_TRUE(f.heading_initialized());
    return worst;
  };
  const double kept = worst_after(true), restarted = worst_after(false);
  EXPECT_LT(kept, 1.5);
  EXPECT_GT(restarted, 2.0 * kept);
}

class Latency : public ::testing::TestWithParam<double> {};

TEST_P(Latency, RecoversInjectedMagnetometerLatency) {
  const double lag = GetParam();
  SimConfig c;
  c.duration_s = 120;
  c.mag_latency_s = lag;
  Motion m;
  m.yaw_amp_deg = 45;
  m.yaw_hz = 0.4;  // head turns up to ~110 °/s
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f;
  const RunStats with = run(f, s, truth, 60.0);
  EXPECT_NEAR(f.mag_latency_s(), lag, 0.003) << "injected " << lag;
  OrientationFilterOptions o;
  o.estimate_mag_latency = false;
  OrientationFilter g(o);
  const RunStats without = run(g, s, truth, 60.0);
  // What the estimate is for: each magnetometer sample is compared with the
  // orientation when it was measured, so its heading innovation shrinks (the
  // filtered heading averages a lag's ± innovations over a head turn either way).
  if (std::fabs(lag) > 0.01) {
    EXPECT_LT(with.innovation_rms, 0.8 * without.innovation_rms) << with.innovation_rms << " vs " << without.innovation_rms;
  }
  EXPECT_LT(with.heading_rms, 1.0);
}

INSTANTIATE_TEST_SUITE_P(Lags, Latency, ::testing::Values(0.0, 0.015, 0.030, -0.010));

TEST(OrientationFilter, WorksAtBroadRateAndWithBatches) {
  Motion m;
  for (int mode = 0; mode < 4; ++mode) {
    SimConfig c;
    c.duration_s = 90;
    c.mag_latency_s = 0.015;
    if (mode == 0) {  // BROAD-like: 285.7 Hz synchronous
      c.imu_hz = c.mag_hz = 285.714;
    } else if (mode == 1) {  // earmag simulator: IMU 100 Hz, mag 80 Hz, independent clocks
      c.imu_hz = 100;
      c.mag_hz = 80;
    } else if (mode == 2) {  // batches: 20 IMU samples (200 ms), 8 mag samples (100 ms)
      c.imu_batch = 20;
      c.mag_batch = 8;
    } else {  // magnetometer batches up to 0.5 s ahead of the IMU's: queued, not extrapolated
      c.imu_batch = 50;
      c.mag_batch = 4;
    }
    std::vector<std::pair<double, Quat>> truth;
    const auto s = simulate(c, m, &truth);
    OrientationFilter f;
    const RunStats r = run(f, s, truth, 30.0);
    EXPECT_LT(r.heading_rms, 1.0) << "mode " << mode;
    EXPECT_LT(r.tilt_rms, 0.5) << "mode " << mode;
    EXPECT_EQ(f.mag_state(), MagState::kUndisturbed) << "mode " << mode;
    EXPECT_NEAR(f.mag_latency_s(), 0.015, 0.004) << "mode " << mode;
  }
}

// A tram or bus: strong zero-mean vibration (~5 m/s² RMS per axis) while the head moves
// only a little. The trust must fall and the tilt must stay better than without it.
struct VibrationRun {
  double min_trust = 1, max_tilt_err = 0, tilt_rms = 0, tilt_sigma_quiet = 0, tilt_sigma_vib = 0;
};
VibrationRun run_vibration(const OrientationFilterOptions& o) {
  SimConfig c;
  c.duration_s = 100;
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<Vec3> vib(200000);
  for (auto& v : vib) v = 5.0 * Vec3(n(rng), n(rng), n(rng));
  c.extra_accel_world = [&](double t) {
    return (t > 40 && t < 80) ? vib[static_cast<size_t>(t * 1000) % vib.size()] : Vec3::Zero();
  };
  Motion m;
  m.yaw_amp_deg = 10;
  m.yaw_drift_dps = 0;
  m.tilt_amp_deg = 3;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter f(o);
  VibrationRun v;
  double se = 0;
  long k = 0;
  run(f, s, truth, 0.0, [&](double t, const OrientationFilter& g, const Quat& q) {
    const double tr = t - 1.0;
    const double e = tilt_error_deg(g.orientation(), q);
    if (tr > 42 && tr < 80) {
      v.max_tilt_err = std::max(v.max_tilt_err, e);
      se += e * e;
      ++k;
      v.min_trust = std::min(v.min_trust, g.accel_trust());
    }
    if (std::fabs(tr - 39) < 0.005) v.tilt_sigma_quiet = g.tilt_sigma_deg();
    if (std::fabs(tr - 79) < 0.005) v.tilt_sigma_vib = g.tilt_sigma_deg();
  });
  v.tilt_rms = std::sqrt(se / std::max(k, 1L));
  return v;
}

TEST(OrientationFilter, VibrationLowersAccelTrustAndTiltSurvives) {
  const VibrationRun with = run_vibration(OrientationFilterOptions());
  OrientationFilterOptions no_trust;
  no_trust.accel_dynamic_mps2 = 1e6;  // trust always 1: VQF's fixed tau_acc
  const VibrationRun without = run_vibration(no_trust);
  EXPECT_LT(with.min_trust, 0.5);
  EXPECT_DOUBLE_EQ(without.min_trust, 1.0);
  // the averaging time grows as rms(|f| − g)/accel_dynamic (≈2.6×): noise falls ≈ √2.6×
  EXPECT_LT(with.max_tilt_err, 4.0);
  EXPECT_LT(with.tilt_rms, 0.85 * without.tilt_rms) << with.tilt_rms << " vs " << without.tilt_rms;
  EXPECT_GT(with.tilt_sigma_vib, with.tilt_sigma_quiet)
      << "rms " << with.tilt_rms << " max " << with.max_tilt_err << " quiet sigma " << with.tilt_sigma_quiet;
}

TEST(OrientationFilter, RejectsBadInputsWithoutChangingState) {
  SimConfig c;
  c.duration_s = 20;
  Motion m;
  std::vector<std::pair<double, Quat>> truth;
  const auto s = simulate(c, m, &truth);
  OrientationFilter clean, dirty;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(dirty.update_mag(ns(0.5), Vec3(20, 0, -40)), FilterInput::kNoImuYet);
  int64_t last_imu = 0, last_mag = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const Sample& x = s[i];
    if (x.imu) {
      clean.update_imu(ns(x.t), x.a, x.b);
      ASSERT_EQ(dirty.update_imu(ns(x.t), x.a, x.b), FilterInput::kAccepted);
      last_imu = ns(x.t);
    } else {
      clean.update_mag(ns(x.t), x.a);
      ASSERT_EQ(dirty.update_mag(ns(x.t), x.a), FilterInput::kAccepted);
      last_mag = ns(x.t);
    }
    if (i % 97 == 50) {
      EXPECT_EQ(dirty.update_imu(last_imu + 1000, Vec3(nan, 0, 0), Vec3(0, 0, 9.8)), FilterInput::kNonFinite);
      EXPECT_EQ(dirty.update_imu(last_imu + 1000, Vec3(0, 0, 0), Vec3(0, inf, 9.8)), FilterInput::kNonFinite);
      EXPECT_EQ(dirty.update_imu(last_imu, Vec3(0, 0, 0), Vec3(0, 0, 9.8)), FilterInput::kTimeNotIncreasing);
      EXPECT_EQ(dirty.update_imu(last_imu - 5000000, Vec3(0, 0, 0), Vec3(0, 0, 9.8)), FilterInput::kTimeNotIncreasing);
      EXPECT_EQ(dirty.update_imu(last_imu + 1000, Vec3(1e3, 0, 0), Vec3(0, 0, 9.8)), FilterInput::kOutOfRange);
      EXPECT_EQ(dirty.update_imu(last_imu + 1000, Vec3(0, 0, 0), Vec3(0, 0, 0)), FilterInput::kZeroVector);
      if (last_mag > 0) {
        EXPECT_EQ(dirty.update_mag(last_mag + 1000, Vec3(nan, 1, 1)), FilterInput::kNonFinite);
        EXPECT_EQ(dirty.update_mag(last_mag, Vec3(20, 0, -40)), FilterInput::kTimeNotIncreasing);
        EXPECT_EQ(dirty.update_mag(last_mag + 1000, Vec3(1e5, 0, 0)), FilterInput::kOutOfRange);
        EXPECT_EQ(dirty.update_mag(last_mag + 1000, Vec3(0, 0, 0)), FilterInput::kZeroVector);
      }
    }
  }
  // a magnetometer sample from far before the IMU history is too old
  EXPECT_EQ(dirty.update_mag(last_mag + 1, Vec3(20, 0, -40)), FilterInput::kAccepted);
  OrientationFilter h;
  h.update_imu(ns(10.0), Vec3::Zero(), Vec3(0, 0, 9.8));
  h.update_imu(ns(10.01), Vec3::Zero(), Vec3(0, 0, 9.8));
  EXPECT_EQ(h.update_mag(ns(9.0), Vec3(20, 0, -40)), FilterInput::kTooOld);
  // the rejected samples left no trace
  clean.update_mag(last_mag + 1, Vec3(20, 0, -40));
  EXPECT_EQ(clean.orientation().coeffs(), dirty.orientation().coeffs());
  EXPECT_EQ(clean.gyro_bias_radps(), dirty.gyro_bias_radps());
  EXPECT_EQ(clean.heading_sigma_deg(), dirty.heading_sigma_deg());
  EXPECT_TRUE(std::isfinite(dirty.heading_deg()));
  EXPECT_STREQ(to_string(FilterInput::kTimeNotIncreasing), "time_not_increasing");
  EXPECT_STREQ(to_string(MagState::kDisturbedCoasting), "disturbed_coasting");
}

TEST(OrientationFilter, GapInImuGrowsSigma) {
  OrientationFilter f;
  const Vec3 B(24, 0, -41.6);
  int64_t t = ns(1.0);
  for (int i = 0; i < 2000; ++i, t += 10000000) {
    f.update_imu(t, Vec3::Zero(), Vec3(0, 0, 9.80665));
    f.update_mag(t + 1, B);
  }
  const double before = f.heading_sigma_deg();
  t += ns(2.0);  // 2 s without IMU samples
  EXPECT_EQ(f.update_imu(t, Vec3::Zero(), Vec3(0, 0, 9.80665)), FilterInput::kAccepted);
  EXPECT_GT(f.heading_sigma_deg(), before + 10.0);
  EXPECT_NEAR(f.heading_deg(), 0.0, 0.5);
}

// An earbud back from its case: it turned by 90° while no IMU sample came. Tilt and
// heading start again (restart_gap_s), so the heading is the new one within seconds
// instead of being corrected slowly from the old one.
TEST(OrientationFilter, ALongGapRestartsTiltAndHeading) {
  for (const bool restart : {true, false}) {
    OrientationFilterOptions o;
    if (!restart) o.restart_gap_s = 1e9;
    OrientationFilter f(o);
    int64_t t = ns(1.0);
    for (int i = 0; i < 2000; ++i, t += 10000000) {
      f.update_imu(t, Vec3::Zero(), Vec3(0, 0, 9.80665));
      f.update_mag(t + 1, Vec3(24, 0, -41.6));  // facing north
    }
    const Vec3 bias = f.gyro_bias_radps();
    t += ns(2.0);
    for (int i = 0; i < 500; ++i, t += 10000000) {  // 5 s facing east
      f.update_imu(t, Vec3::Zero(), Vec3(0, 0, 9.80665));
      f.update_mag(t + 1, Vec3(0, 24, -41.6));
    }
    if (restart) {
      EXPECT_TRUE(f.heading_initialized());
      EXPECT_NEAR(f.heading_deg(), 90.0, 1.0);
      EXPECT_NEAR((f.gyro_bias_radps() - bias).norm(), 0.0, 1e-3);  // the sensor's bias is kept
    } else {
      EXPECT_GT(std::abs(wrap180(f.heading_deg() - 90.0)), 10.0);
    }
  }
}

}  // namespace
}  // namespace earmag::domain
