// offset_fit's solver against references with a known answer
// (fit_common/synthetic_references.h): offsets, z, R and the facing offset are
// recovered, the robust loss earns its place, the magnitude residual makes z
// observable without tilt, and the observability measures say so when the
// references cannot tell the parameters apart.
#include "offset_solver.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <cmath>

namespace earmag::offset_fit {
namespace {

using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;

// Head pitch and roll of the references and of the attitudes the calibration
// is judged at: enough gravity diversity to observe z from headings alone.
constexpr double kTilt = 8.0;

// The fit as offset_fit runs it by default: z, φ free, the Earth's field
// magnitude as an extra residual.
SolveOptions with_magnitude(SolveOptions o) {
  o.expected_field_ut = EarthField{}.total();
  return o;
}

Bud test_bud() {
  Bud b;
  b.offset_ut = {31.0, -22.0, 17.0};
  b.mount_yaw_deg = 4.0;  // the bud points 4° left of where the user (and phone) faces
  b.mount_pitch_deg = 3.0;
  b.mount_roll_deg = 10.0;
  return b;
}

Noise phone_noise(double deg) {
  Noise n;
  n.phone_heading_deg = deg;
  return n;
}

SolveOptions full_model() {
  SolveOptions o;
  o.estimate_z = true;
  o.estimate_facing_offset = true;
  return o;
}

// With the head level at every reference, "bud heading = phone heading + φ"
// holds exactly whatever the mounting, so noise-free references pin every
// parameter; z comes from the exact field magnitude (one tilt cannot place it).
TEST(OffsetSolver, ExactOnNoiseFreeReferences) {
  Bud bud = test_bud();
  bud.scale = {1.0, 1.0 / 1.04, 1.0};
  Noise none;
  none.phone_heading_deg = 0;
  none.mag_ut = 0;
  none.gravity_mps2 = 0;
  Generator exact(bud, EarthField{}, none, 1);
  const auto refs = exact.references(12, 0, 340, 0);
  SolveOptions o = full_model();
  o.estimate_scale_ratio = true;
  o.expected_field_ut = EarthField{}.total();
  const SolveResult r = solve(refs, o);
  ASSERT_TRUE(r.converged) << r.message;
  EXPECT_NEAR(r.calibration.offset_ut.x(), bud.offset_ut.x(), 1e-3);
  EXPECT_NEAR(r.calibration.offset_ut.y(), bud.offset_ut.y(), 1e-3);
  EXPECT_NEAR(r.calibration.offset_ut.z(), bud.offset_ut.z(), 1e-3);
  EXPECT_NEAR(r.calibration.scale_ratio, 1.04, 1e-5);
  // φ is bud minus facing: +4° (the brief's δ, phone minus bud, is −4°).
  EXPECT_NEAR(r.facing_offset_deg, 4.0, 1e-3);
  EXPECT_LT(r.rms_deg, 1e-3);
  EXPECT_EQ(r.outliers, 0);
  EXPECT_EQ(r.free_parameters, 5);
}

// The brief's acceptance case: random bud orientations, mounting yaw 4°,
// phone noise 1°: offsets within ~1 µT, calibrated heading within 1.5° of the
// bud's true heading everywhere (not only at the references), on every seed.
// The mounting also pitches and rolls the bud, so bud-minus-head heading is
// only constant for a level head: within ±0.6° at the ±10° head tilts used
// here (kTilt), which the fit absorbs as noise.
TEST(OffsetSolver, RecoversOffsetsAndFacingOffsetAtOneDegreeNoise) {
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    Generator g(test_bud(), EarthField{}, phone_noise(1.0), seed);
    const auto refs = g.references(15, g.uniform(0, 360), 330, kTilt);
    const SolveResult r = solve(refs, with_magnitude(full_model()));
    ASSERT_TRUE(r.converged) << r.message;
    EXPECT_LT((r.calibration.offset_ut - test_bud().offset_ut).norm(), 1.0) << "seed " << seed;
    EXPECT_NEAR(r.facing_offset_deg, 4.0, 1.0) << "seed " << seed;
    EXPECT_LT(g.max_heading_error_deg(r.calibration, kTilt), 1.5) << "seed " << seed;
    EXPECT_LT(r.condition_number, 10) << "seed " << seed;
    EXPECT_LT(r.rms_deg, 2.0) << "seed " << seed;
  }
}

// Forcing φ = 0 (the paper's assumption) on the same data bends the offsets
// and leaves a heading-dependent error of the order of the mounting yaw.
TEST(OffsetSolver, IgnoringTheFacingOffsetLeavesABias) {
  double worst_with = 0, worst_without = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Generator g(test_bud(), EarthField{}, phone_noise(0.5), seed);
    const auto refs = g.references(12, 0, 330, kTilt);
    SolveOptions without = with_magnitude(full_model());
    without.estimate_facing_offset = false;
    const SolveResult a = solve(refs, with_magnitude(full_model()));
    const SolveResult b = solve(refs, without);
    ASSERT_TRUE(a.converged && b.converged);
    worst_with = std::max(worst_with, g.max_heading_error_deg(a.calibration, kTilt));
    worst_without = std::max(worst_without, g.max_heading_error_deg(b.calibration, kTilt));
    EXPECT_GT(b.rms_deg, a.rms_deg);
  }
  EXPECT_LT(worst_with, 1.0);
  EXPECT_GT(worst_without, 1.8);
  EXPECT_GT(worst_without, 2 * worst_with);
}

TEST(OffsetSolver, RecoversTheScaleRatioFromManyWellSpreadReferences) {
  Bud bud = test_bud();
  bud.scale = {1.02, 1.02 / 1.05, 1.02};  // R = S_x/S_y in the simulator's terms = 1.05
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Generator g(bud, EarthField{}, phone_noise(1.0), seed);
    const auto refs = g.references(30, 0, 350, kTilt);
    SolveOptions o = with_magnitude(full_model());
    o.estimate_scale_ratio = true;
    o.reference_noise_deg = 1.0;
    const SolveResult r = solve(refs, o);
    ASSERT_TRUE(r.converged);
    EXPECT_NEAR(r.calibration.scale_ratio, 1.05, 0.015) << "seed " << seed;
    EXPECT_LT(r.sigma(kScaleRatio), 0.015);
    EXPECT_LT(g.max_heading_error_deg(r.calibration, kTilt), 1.5) << "seed " << seed;
  }
}

// One reference 40° off (a landscape phone or an anomaly the data checks let
// through): the robust loss keeps the fit; plain least squares does not.
TEST(OffsetSolver, RobustLossSurvivesOneOutlierReference) {
  for (RobustLoss loss : {RobustLoss::kHuber, RobustLoss::kCauchy}) {
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      Generator g(test_bud(), EarthField{}, phone_noise(1.0), seed);
      auto refs = g.references(12, 0, 330, kTilt);
      refs[5].phone_heading_deg = domain::wrap_360(refs[5].phone_heading_deg + 40.0);
      SolveOptions robust = with_magnitude(full_model());
      robust.loss = loss;
      SolveOptions plain = with_magnitude(full_model());
      plain.loss = RobustLoss::kNone;
      const SolveResult a = solve(refs, robust);
      const SolveResult b = solve(refs, plain);
      ASSERT_TRUE(a.converged && b.converged);
      EXPECT_LT((a.calibration.offset_ut - test_bud().offset_ut).norm(), 1.5) << "seed " << seed;
      EXPECT_LT(g.max_heading_error_deg(a.calibration, kTilt), 2.0) << "seed " << seed;
      EXPECT_GT((b.calibration.offset_ut - test_bud().offset_ut).norm(), 2.0) << "seed " << seed;
      EXPECT_EQ(a.outliers, 1) << "seed " << seed;
      EXPECT_GT(std::abs(a.residuals_deg[5]), 30.0);
      EXPECT_LT(a.rms_deg, 2.5);  // the outlier is left out of the RMS
    }
  }
}

// References at one tilt cannot place z (moving the offset along up changes
// no heading); the field-magnitude residual can.
TEST(OffsetSolver, MagnitudeResidualMakesZObservableAtOneTilt) {
  Generator g(test_bud(), EarthField{}, phone_noise(1.0), 3);
  const auto refs = g.references(12, 0, 330, 2);
  SolveOptions no_magnitude = full_model();
  const SolveResult a = solve(refs, no_magnitude);
  SolveOptions with_magnitude = full_model();
  with_magnitude.expected_field_ut = EarthField{}.total();
  const SolveResult b = solve(refs, with_magnitude);
  ASSERT_TRUE(a.converged && b.converged);
  EXPECT_GT(a.sigma(kOffsetZ), 5.0);
  EXPECT_LT(b.sigma(kOffsetZ), 3.0);
  EXPECT_NEAR(b.calibration.offset_ut.z(), test_bud().offset_ut.z(), 1.5);
  EXPECT_LT(g.max_heading_error_deg(b.calibration, kTilt), 2.0);
}

// Without a magnitude, z needs references at different tilts: the heading
// of a tilted bud depends on the offset along its (changing) up direction.
TEST(OffsetSolver, GravityDiversityMakesZObservable) {
  Bud bud = test_bud();
  bud.mount_pitch_deg = 0;
  bud.mount_roll_deg = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Generator g(bud, EarthField{}, phone_noise(0.5), seed);
    const auto refs = g.references(20, 0, 340, 25);
    const SolveResult r = solve(refs, full_model());
    ASSERT_TRUE(r.converged);
    EXPECT_LT(r.sigma(kOffsetZ), 3.0);
    EXPECT_NEAR(r.calibration.offset_ut.z(), bud.offset_ut.z(), 2.5) << "seed " << seed;
  }
}

// Without the z offset free, a wrong z is absorbed into x/y for the
// references' tilt only; it is held at the prior exactly.
TEST(OffsetSolver, FixedParametersStayAtTheirPriors) {
  Generator g(test_bud(), EarthField{}, phone_noise(1.0), 4);
  const auto refs = g.references(10, 0, 330, 2);
  SolveOptions o;
  o.prior_offset_ut = {0, 0, 17.0};
  o.prior_scale_ratio = 1.01;
  o.prior_facing_offset_deg = 3.5;
  const SolveResult r = solve(refs, o);
  ASSERT_TRUE(r.converged);
  EXPECT_DOUBLE_EQ(r.calibration.offset_ut.z(), 17.0);
  EXPECT_DOUBLE_EQ(r.calibration.scale_ratio, 1.01);
  EXPECT_DOUBLE_EQ(r.facing_offset_deg, 3.5);
  EXPECT_EQ(r.free_parameters, 2);
  EXPECT_TRUE(std::isnan(r.sigma(kOffsetZ)));
  EXPECT_TRUE(std::isnan(r.sigma(kFacingOffset)));
}

// Over a 10° arc a constant heading error (φ) and an offset error look
// alike: the condition number and the σ's say the fit cannot separate them.
TEST(OffsetSolver, NarrowArcIsReportedAsPoorlyConditioned) {
  Generator g(test_bud(), EarthField{}, phone_noise(1.0), 5);
  const auto wide = g.references(10, 0, 330, 2);
  const auto narrow = g.references(10, 100, 10, 2);
  SolveOptions o;
  o.estimate_facing_offset = true;
  const SolveResult a = solve(wide, o);
  const SolveResult b = solve(narrow, o);
  ASSERT_TRUE(a.converged && b.converged);
  EXPECT_LT(a.condition_number, 5);
  EXPECT_GT(b.condition_number, 50);
  EXPECT_GT(b.sigma(kFacingOffset), 10 * a.sigma(kFacingOffset));
}

TEST(OffsetSolver, ResidualMatchesTheHeadingStageFormula) {
  Generator g(test_bud(), EarthField{}, phone_noise(0.0), 6);
  const auto refs = g.references(3, 0, 200, kTilt);
  const domain::FieldCalibration cal{test_bud().offset_ut, 1.0};
  for (const auto& r : refs) {
    const auto h = domain::tilt_compensated_heading(domain::apply_calibration(r.field_ut, cal), r.up, 1e-3);
    ASSERT_TRUE(h);
    // The bud's heading is the phone's plus the mounting yaw, up to the
    // measurement noise of the generator.
    EXPECT_NEAR(domain::angle_diff_deg(h->heading_deg, r.phone_heading_deg), 4.0, 0.7);
    EXPECT_NEAR(heading_residual_deg(r, cal, 4.0),
                domain::angle_diff_deg(h->heading_deg, r.phone_heading_deg) - 4.0, 1e-9);
  }
}

TEST(OffsetSolver, RefusesTooFewReferences) {
  Generator g(test_bud(), EarthField{}, phone_noise(1.0), 7);
  const auto refs = g.references(1, 0, 0, 0);
  EXPECT_FALSE(solve(refs, SolveOptions{}).converged);
}

}  // namespace
}  // namespace earmag::offset_fit
