// sphere_fit: recovers the offsets (and R) from samples covering the sphere,
// refuses the flat arcs a head turning about the vertical produces, and its
// stage keeps, rejects and publishes as documented.
#include "sphere_fit_stage.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <map>
#include <random>

namespace earmag::sphere_fit {
namespace {

using fit::synthetic::Attitude;
using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;

Bud test_bud() {
  Bud b;
  b.offset_ut = {24.0, -17.0, 35.0};
  b.scale = {1.0, 0.96, 1.02};  // calibrated y = R (y − y_off) with R = 1/0.96
  return b;
}

// Raw samples at the given attitudes with 0.3 µT noise per axis.
std::vector<Eigen::Vector3d> samples(Generator& g, const std::vector<Attitude>& attitudes) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& a : attitudes)
    out.push_back(g.raw_field(a) + Eigen::Vector3d(g.normal(0.3), g.normal(0.3), g.normal(0.3)));
  return out;
}

std::vector<Attitude> everywhere(Generator& g, int n) {
  std::vector<Attitude> a;
  for (int i = 0; i < n; ++i) a.push_back({g.uniform(0, 360), g.uniform(-89, 89), g.uniform(-180, 180)});
  return a;
}

// A level head turning through the given headings: the field's direction in
// the bud frame sweeps a cone — a circle of points.
std::vector<Attitude> turning(Generator& g, int n, double h0, double span, double tilt) {
  std::vector<Attitude> a;
  for (int i = 0; i < n; ++i) a.push_back({h0 + span * i / (n - 1), g.uniform(-tilt, tilt), g.uniform(-tilt, tilt)});
  return a;
}

TEST(SphereSolver, RecoversOffsetsAndScaleRatioFromAWellCoveredSphere) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Generator g(test_bud(), EarthField{}, Noise{}, seed);
    const SphereFit f = fit_sphere(samples(g, everywhere(g, 200)), SphereOptions{});
    ASSERT_TRUE(f.ok) << f.reason;
    EXPECT_LT((f.center_ut - test_bud().offset_ut).norm(), 0.3) << "seed " << seed;
    ASSERT_TRUE(f.gains_fitted);
    EXPECT_NEAR(f.gains.y(), 1.0 / 0.96, 0.01);
    EXPECT_NEAR(f.gains.z(), 1.0 / 1.02, 0.01);
    EXPECT_NEAR(f.radius_ut, EarthField{}.total(), 0.3);
    EXPECT_LT(f.rms_ut, 0.6);
    EXPECT_GT(f.coverage(0), 0.15);
  }
}

TEST(SphereSolver, SphereOnlyWhenGainsAreNotWanted) {
  Bud bud = test_bud();
  bud.scale = Eigen::Vector3d::Ones();
  Generator g(bud, EarthField{}, Noise{}, 9);
  SphereOptions o;
  o.fit_gains = false;
  const SphereFit f = fit_sphere(samples(g, everywhere(g, 150)), o);
  ASSERT_TRUE(f.ok) << f.reason;
  EXPECT_FALSE(f.gains_fitted);
  EXPECT_EQ(f.gains, Eigen::Vector3d::Ones());
  EXPECT_LT((f.center_ut - bud.offset_ut).norm(), 0.3);
}

TEST(SphereSolver, RefusesFlatArcs) {
  Generator g(test_bud(), EarthField{}, Noise{}, 2);
  // A full turn at one tilt: a circle, on infinitely many spheres.
  SphereFit f = fit_sphere(samples(g, turning(g, 120, 0, 359, 0)), SphereOptions{});
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.reason.rfind("poor coverage", 0), 0u) << f.reason;
  // A partial turn with a little head wobble: still no sphere.
  f = fit_sphere(samples(g, turning(g, 120, 30, 120, 3)), SphereOptions{});
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.reason.rfind("poor coverage", 0), 0u) << f.reason;
  EXPECT_LT(f.coverage(0), 0.02);
  // The same number of samples covering the sphere is fine.
  EXPECT_TRUE(fit_sphere(samples(g, everywhere(g, 120)), SphereOptions{}).ok);
}

TEST(SphereSolver, CoverageEigenvaluesOfAFullSphereAreAThird) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 20000; ++i) pts.push_back(Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * 50);
  const Eigen::Vector3d e = direction_coverage(pts, Eigen::Vector3d::Zero());
  EXPECT_NEAR(e(0), 1.0 / 3, 0.02);
  EXPECT_NEAR(e(2), 1.0 / 3, 0.02);
}

class SphereStageTest : public ::testing::Test {
 protected:
  std::unique_ptr<SphereFitStage> make(StageOptions o = StageOptions{}) {
    return std::make_unique<SphereFitStage>(o, [this](const char* r) { ++rejects_[r]; }, [](const std::string&) {});
  }
  // Batches of 4 samples, 12.5 ms apart, from t0; host clock at each batch.
  std::vector<msg::Calibration> feed(SphereFitStage& s, const std::vector<Eigen::Vector3d>& pts, int64_t t0) {
    std::vector<msg::Calibration> all;
    for (size_t i = 0; i < pts.size(); i += 4) {
      msg::MagBatch b;
      b.device_id("u0/left");
      b.user_id("u0");
      for (size_t k = i; k < std::min(pts.size(), i + 4); ++k) {
        msg::MagSample m;
        m.sample_time_ns(t0 + static_cast<int64_t>(k) * 12'500'000LL);
        m.x_ut(static_cast<float>(pts[k].x()));
        m.y_ut(static_cast<float>(pts[k].y()));
        m.z_ut(static_cast<float>(pts[k].z()));
        b.samples().push_back(m);
      }
      auto out = s.on_mag(b, b.samples().back().sample_time_ns());
      all.insert(all.end(), out.begin(), out.end());
    }
    return all;
  }
  static constexpr int64_t kT0 = 1767225600000000000LL;
  std::map<std::string, int> rejects_;
};

TEST_F(SphereStageTest, PublishesTheFitOfWellSpreadSamplesOnce) {
  auto stage = make();
  Generator g(test_bud(), EarthField{}, Noise{}, 4);
  auto out = feed(*stage, samples(g, everywhere(g, 400)), kT0);
  ASSERT_FALSE(out.empty());
  const msg::Calibration& c = out.back();
  EXPECT_EQ(c.state(), msg::CALIBRATION_COMMITTED);
  EXPECT_EQ(c.fitter().to_string(), "sphere_fit");
  EXPECT_LT((Eigen::Vector3d(c.offset_x_ut(), c.offset_y_ut(), c.offset_z_ut()) - test_bud().offset_ut).norm(), 0.5);
  EXPECT_TRUE(c.scale_ratio_estimated());
  EXPECT_NEAR(c.scale_ratio(), 1.0 / 0.96, 0.015);
  EXPECT_GT(c.heading_spread_deg(), 300.0f);
  EXPECT_LE(stage->sample_count("u0/left"), 300u);
  // More of the same does not republish: the offset did not move.
  const size_t published = out.size();
  EXPECT_LE(published, 6u);
  out = feed(*stage, samples(g, everywhere(g, 200)), kT0 + 60'000'000'000LL);
  EXPECT_LE(out.size(), 1u);
}

TEST_F(SphereStageTest, RefusesAHeadThatOnlyTurnsAndSaysWhy) {
  Generator g(test_bud(), EarthField{}, Noise{}, 5);
  std::vector<Eigen::Vector3d> pts;
  for (int rep = 0; rep < 5; ++rep) {
    auto arc = samples(g, turning(g, 100, 0, 359, 2));
    pts.insert(pts.end(), arc.begin(), arc.end());
  }
  // By default the circle never yields enough spread-out samples to fit.
  auto stage = make();
  EXPECT_TRUE(feed(*stage, pts, kT0).empty());
  EXPECT_EQ(stage->last_reason("u0/left")->rfind("collecting:", 0), 0u) << *stage->last_reason("u0/left");
  // Asked to fit anyway, the coverage check refuses it.
  StageOptions o;
  o.min_samples = 20;
  stage = make(o);
  const auto out = feed(*stage, pts, kT0);
  EXPECT_TRUE(out.empty());
  EXPECT_GT(rejects_["sphere_poor_coverage"], 0);
  ASSERT_NE(stage->last_reason("u0/left"), nullptr);
  EXPECT_EQ(stage->last_reason("u0/left")->rfind("poor coverage", 0), 0u) << *stage->last_reason("u0/left");
}

TEST_F(SphereStageTest, RejectsBadSamplesAndRadioBatches) {
  auto stage = make();
  msg::MagBatch b;
  b.device_id("u0/left");
  msg::MagSample s;
  s.sample_time_ns(kT0);
  s.x_ut(10);
  b.samples().push_back(s);
  s.sample_time_ns(kT0 - 1);  // backwards
  b.samples().push_back(s);
  s.sample_time_ns(kT0 + 1);
  s.x_ut(std::nanf(""));
  b.samples().push_back(s);
  s.sample_time_ns(kT0 + 2);
  s.x_ut(5000);
  b.samples().push_back(s);
  s.sample_time_ns(kT0 + 3'600'000'000'000LL);
  s.x_ut(10);
  b.samples().push_back(s);
  stage->on_mag(b, kT0);
  EXPECT_EQ(stage->sample_count("u0/left"), 1u);
  b.radio_active(true);
  stage->on_mag(b, kT0);
  b.radio_active(false);
  b.device_id("nobody");
  stage->on_mag(b, kT0);
  const std::map<std::string, int> expected = {{"mag_time_backwards", 1}, {"mag_not_finite", 1},
                                               {"mag_out_of_range", 1},   {"mag_time_implausible", 1},
                                               {"mag_radio_active", 1},   {"bad_device_id", 1}};
  EXPECT_EQ(rejects_, expected);
}

TEST_F(SphereStageTest, HealthInvalidDropsAndForgetsTheSamples) {
  auto stage = make();
  Generator g(test_bud(), EarthField{}, Noise{}, 6);
  const auto out = feed(*stage, samples(g, everywhere(g, 300)), kT0);
  ASSERT_FALSE(out.empty());
  msg::CalibrationHealth h;
  h.device_id("u0/left");
  h.state(msg::HEALTH_INVALID);
  h.calibration_version(out.back().version());
  h.sample_time_ns(kT0 + 3'600'000'000'000LL);
  const auto dropped = stage->on_health(h, kT0 + 3'600'000'000'000LL);
  ASSERT_EQ(dropped.size(), 1u);
  EXPECT_EQ(dropped[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(dropped[0].version(), out.back().version() + 1);
  EXPECT_EQ(stage->sample_count("u0/left"), 0u);
}

}  // namespace
}  // namespace earmag::sphere_fit
