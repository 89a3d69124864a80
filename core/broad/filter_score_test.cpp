// earmag's orientation filter on real data (BROAD), held to the bar the issue
// sets: on the shared trials, a heading RMSE no worse than the VQF filter's
// (../shared/reference/anchor-broad-vqf.md, measured with the authors' code,
// default parameters, causal) on every undisturbed and tapping trial, and
// within 1.2x of it near the stationary magnet; over the same scored samples.
// Without the shared trials those cases skip, saying so; the excerpt in
// tests/fixtures/broad always runs, against a per-sample compass given the
// true tilt on the same rows.
#include "broad/broad_test_support.h"
#include "broad/filter_score.h"
#include "broad/frames.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>

namespace earmag::broad {
namespace {

std::string shared_dir() {
  const char* env = std::getenv("EARMAG_BROAD_DIR");
  return env != nullptr ? env : "/work/shared/data/broad";
}

// The anchor's per-trial figures (scored samples, VQF-9D heading RMSE).
struct Anchor {
  const char* file;
  size_t scored;
  double vqf_rmse_deg;
  double allowed_ratio;  // 1.0: at least as good; 1.2 near the stationary magnet
};

class SharedTrial : public ::testing::TestWithParam<Anchor> {};

TEST_P(SharedTrial, HeadingRmseHoldsTheVqfAnchor) {
  const Anchor& a = GetParam();
  const std::string path = shared_dir() + "/" + a.file;
  if (!std::ifstream(path)) GTEST_SKIP() << path << " is absent (set EARMAG_BROAD_DIR to the BROAD CSVs)";
  auto trial = read_trial_csv(path);
  ASSERT_TRUE(trial) << trial.error().message;
  const FilterScore s = score_orientation_filter(*trial);
  std::printf("%s: %zu scored, heading RMSE %.3f deg (VQF-9D %.2f, ratio %.2f), tilt %.2f deg, "
              "%.1f%% within 3 sigma, latency %.1f ms\n",
              a.file, s.scored, s.rmse_deg, a.vqf_rmse_deg, s.rmse_deg / a.vqf_rmse_deg, s.tilt_rmse_deg,
              100 * s.within_3sigma, s.latency_ms);
  EXPECT_EQ(s.scored, a.scored) << "the scoring must match the anchor's";
  EXPECT_LE(s.rmse_deg, a.allowed_ratio * a.vqf_rmse_deg);
  // The reported 1-sigma is honest: nearly every error is within three of it.
  EXPECT_GE(s.within_3sigma, 0.95);
}

INSTANTIATE_TEST_SUITE_P(
    Anchor, SharedTrial,
    ::testing::Values(Anchor{"02_undisturbed_slow_rotation_B.csv", 26997, 1.28, 1.0},
                      Anchor{"10_undisturbed_slow_translation_A.csv", 34819, 1.77, 1.0},
                      Anchor{"14_undisturbed_slow_translation_with_breaks_B.csv", 26641, 0.62, 1.0},
                      Anchor{"24_disturbed_tapping_A.csv", 27605, 1.49, 1.0},
                      Anchor{"30_disturbed_stationary_magnet_C.csv", 22886, 2.18, 1.2}));

// A compass given the true tilt errs by the field's horizontal direction in the
// true frame (BROAD's y is magnetic north within 0.5°); the filter, using its
// own tilt, must still do better on the same rows.
TEST(FilterScore, BeatsATrueTiltCompassOnTheExcerpt) {
  const Trial& t = testing::excerpt();
  const FilterScore s = score_orientation_filter(t);
  double se = 0;
  size_t n = 0;
  for (const TrialRow& r : t.rows) {
    if (!r.moving || !r.has_truth || std::fabs(x_elevation_deg(r.q_truth)) > 45.0) continue;
    const Eigen::Vector3d m = r.q_truth * r.mag_ut;  // east, north, up
    const double e = std::atan2(m.x(), m.y()) * kDegPerRad;
    se += e * e;
    ++n;
  }
  ASSERT_EQ(s.scored, n);
  ASSERT_GT(n, 1000u);
  const double compass = std::sqrt(se / static_cast<double>(n));
  std::printf("excerpt: filter %.3f deg, true-tilt compass %.3f deg over %zu rows\n", s.rmse_deg, compass, n);
  EXPECT_LT(s.rmse_deg, compass);
}

// Slower sensors and a later magnetometer than BROAD's are still handled: the
// latency estimate follows an added delay.
TEST(FilterScore, TheLatencyEstimateFollowsAnAddedDelay) {
  const Trial& t = testing::excerpt();
  FeedOptions later;
  later.mag_shift = -4;  // 4 rows = 14 ms more latency
  const FilterScore base = score_orientation_filter(t);
  const FilterScore delayed = score_orientation_filter(t, {}, later);
  std::printf("excerpt latency: %.1f ms as published, %.1f ms with 14 ms added\n", base.latency_ms,
              delayed.latency_ms);
  EXPECT_GT(delayed.latency_ms, base.latency_ms + 5.0);
}

}  // namespace
}  // namespace earmag::broad
