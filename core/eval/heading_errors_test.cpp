// The error statistics on hand-computed cases.
#include "eval/heading_errors.h"

#include <gtest/gtest.h>

#include <cmath>

namespace earmag::eval {
namespace {

TEST(TruthSeries, InterpolatesTheShortWayAroundNorth) {
  TruthSeries t;
  t.add(0, 350);
  t.add(100, 10);
  EXPECT_NEAR(*t.at(50), 0.0, 1e-9);
  EXPECT_NEAR(*t.at(25), 355.0, 1e-9);
  EXPECT_FALSE(t.at(-1));
  EXPECT_FALSE(t.at(101));
}

TEST(TruthSeries, NoInterpolationAcrossGaps) {
  TruthSeries t(50);
  t.add(0, 10);
  t.add(100, 20);
  EXPECT_FALSE(t.at(50));
  EXPECT_NEAR(*t.at(100), 20, 1e-12);
}

TEST(TruthSeries, IgnoresBackwardsAndNan) {
  TruthSeries t;
  t.add(10, 1);
  t.add(5, 2);
  t.add(20, std::nan(""));
  t.add(30, 3);
  EXPECT_NEAR(*t.at(20), 2.0, 1e-12);  // between (10, 1) and (30, 3)
}

TEST(ErrorAccumulator, CountsOnlyAfterStartAndSummarises) {
  ErrorAccumulator a;
  a.add(0, 50, true);  // before start: ignored
  a.set_start(10);
  for (int i = 0; i < 18; ++i) a.add(10 + i, i % 2 ? 1.0 : -1.0, true);
  a.add(40, 20, true);    // valid and wrong: silent error
  a.add(41, 30, false);   // wrong but says so: counted, not silent
  const ErrorSummary s = a.summary();
  EXPECT_EQ(s.samples, 20u);
  EXPECT_EQ(s.valid, 19u);
  EXPECT_NEAR(s.mean_abs_deg, (18.0 + 20.0) / 19.0, 1e-12);
  EXPECT_NEAR(s.rmse_deg, std::sqrt((18.0 + 400.0) / 19.0), 1e-12);
  EXPECT_DOUBLE_EQ(s.max_deg, 20.0);
  EXPECT_DOUBLE_EQ(s.silent_error_fraction, 1.0 / 20.0);
}

TEST(ErrorAccumulator, WrapsErrors) {
  ErrorAccumulator a;
  a.set_start(0);
  a.add(1, 359, true);  // -1 degree
  EXPECT_NEAR(a.summary().mean_abs_deg, 1.0, 1e-12);
}

TEST(TruthSeries, MatchIsScoredOnlyWhenEveryBracketingSampleIs) {
  TruthSeries t;
  t.add(0, 10);
  t.add(100, 20, false);
  t.add(200, 30);
  EXPECT_TRUE(t.match(0)->scored);
  EXPECT_FALSE(t.match(50)->scored);   // between scored and unscored
  EXPECT_NEAR(t.match(50)->heading_deg, 15.0, 1e-12);
  EXPECT_FALSE(t.match(100)->scored);  // exactly the unscored sample
  EXPECT_FALSE(t.match(150)->scored);
  EXPECT_TRUE(t.match(200)->scored);
  EXPECT_NEAR(*t.at(150), 25.0, 1e-12);  // at() ignores scoring
}

TEST(ErrorAccumulator, P95IsTheNearestRank) {
  ErrorAccumulator a;
  a.set_start(0);
  for (int i = 1; i <= 100; ++i) a.add(i, i, true);
  EXPECT_DOUBLE_EQ(a.summary().p95_deg, 95.0);
  ErrorAccumulator b;
  b.set_start(0);
  for (int i = 1; i <= 21; ++i) b.add(i, i, true);
  EXPECT_DOUBLE_EQ(b.summary().p95_deg, 20.0);  // rank ceil(19.95) = 20
}

}  // namespace
}  // namespace earmag::eval
