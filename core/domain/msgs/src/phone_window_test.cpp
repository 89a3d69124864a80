// The phone window helpers shared by both detectors: circular statistics,
// validation, the bounded history.
#include "earmag/domain/phone_window.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace earmag::domain {
namespace {

constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kMs = 1'000'000;

Sample at(int64_t t, double heading) {
  Sample s;
  s.time_ns = t;
  s.heading_deg = heading;
  return s;
}

msg::PhoneState good_state() {
  msg::PhoneState s;
  s.user_id("u0");
  s.sample_time_ns(kT0);
  s.heading_deg(10);
  s.heading_accuracy_deg(5);
  s.field_x_ut(0);
  s.field_y_ut(19);
  s.field_z_ut(-45);
  s.gravity_y_mps2(8);
  s.gravity_z_mps2(5);
  return s;
}

TEST(CircularMean, AcrossNorth) {
  const double h[] = {358, 359, 1, 2};
  const CircularMean m = circular_mean(h, 4);
  // An arithmetic mean would give 180: the wrong side of the compass.
  EXPECT_NEAR(angle_diff_deg(m.mean_deg, 0.0), 0.0, 1e-9);
  EXPECT_GE(m.mean_deg, 0.0);
  EXPECT_LT(m.mean_deg, 360.0);
  EXPECT_NEAR(m.std_deg, 1.58, 0.01);  // the linear std of {-2,-1,1,2} is 1.58
}

TEST(CircularMean, StdOfTwoHeadingsIsHalfTheirDistance) {
  const double h[] = {350, 10};
  const CircularMean m = circular_mean(h, 2);
  EXPECT_NEAR(m.mean_deg, 0.0, 1e-9);
  EXPECT_NEAR(m.std_deg, 10.0, 0.1);
}

TEST(CircularMean, OppositeHeadingsHaveNoMeanAndCappedStd) {
  const double h[] = {90, 270};
  const CircularMean m = circular_mean(h, 2);
  EXPECT_DOUBLE_EQ(m.std_deg, 180.0);
  const CircularMean empty = circular_mean(nullptr, 0);
  EXPECT_DOUBLE_EQ(empty.std_deg, 0.0);
}

TEST(CircularMean, IdenticalHeadingsHaveZeroStd) {
  const double h[] = {123.0, 123.0, 123.0};
  const CircularMean m = circular_mean(h, 3);
  EXPECT_NEAR(m.mean_deg, 123.0, 1e-9);
  EXPECT_NEAR(m.std_deg, 0.0, 1e-5);
}

TEST(Angles, WrapAndDifference) {
  EXPECT_DOUBLE_EQ(wrap_360(-10), 350);
  EXPECT_DOUBLE_EQ(wrap_360(720), 0);
  EXPECT_LT(static_cast<float>(wrap_360(-1e-9)), 360.0f);
  EXPECT_DOUBLE_EQ(angle_diff_deg(1, 359), 2);
  EXPECT_DOUBLE_EQ(angle_diff_deg(359, 1), -2);
  EXPECT_DOUBLE_EQ(angle_diff_deg(0, 180), 180);
}

TEST(WindowStats, InclusiveBoundsAndMeans) {
  std::deque<Sample> d;
  for (int i = 0; i < 10; ++i) {
    Sample s = at(kT0 + i * 50 * kMs, i < 5 ? 359.0 : 1.0);
    s.field_ut = 40 + i;
    s.gravity_y_mps2 = 9;
    s.accuracy_deg = i % 2 == 0 ? 4.0 : -1.0;  // every other one unknown
    d.push_back(s);
  }
  // [100 ms, 300 ms]: samples 2..6, both ends included.
  const WindowStats w = window_stats(d, kT0 + 100 * kMs, kT0 + 300 * kMs);
  EXPECT_EQ(w.count, 5u);
  EXPECT_EQ(w.first_ns, kT0 + 100 * kMs);
  EXPECT_EQ(w.last_ns, kT0 + 300 * kMs);
  // Three at 359 and two at 1: just west of north.
  EXPECT_GT(w.heading_deg, 359.0);
  EXPECT_LT(w.heading_deg, 360.0);
  EXPECT_NEAR(w.heading_span_deg, 2.0, 1e-9);
  EXPECT_NEAR(w.field_ut, 44.0, 1e-9);       // mean of 42..46
  EXPECT_NEAR(w.gravity_y_mps2, 9.0, 1e-9);
  EXPECT_NEAR(w.accuracy_deg, 4.0, 1e-9);    // unknown ones do not count as 0
  EXPECT_NEAR(w.max_gap_s, 0.05, 1e-9);

  EXPECT_EQ(window_stats(d, kT0 + 600 * kMs, kT0 + 900 * kMs).count, 0u);
}

TEST(WindowStats, AllAccuraciesUnknownStaysUnknown) {
  std::deque<Sample> d{at(kT0, 10), at(kT0 + 50 * kMs, 11)};
  EXPECT_LT(window_stats(d, kT0, kT0 + kMs * 100).accuracy_deg, 0.0);
}

TEST(Validate, GoodStatePasses) { EXPECT_EQ(validate_state(good_state(), Limits{}, kT0), nullptr); }

TEST(Validate, EachFaultNamed) {
  Limits l;
  msg::PhoneState s = good_state();
  s.heading_deg(std::numeric_limits<float>::quiet_NaN());
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_not_finite");
  s = good_state();
  s.gravity_z_mps2(std::numeric_limits<float>::infinity());
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_not_finite");
  s = good_state();
  s.heading_deg(360.0f);
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_out_of_range");
  s.heading_deg(-0.5f);
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_out_of_range");
  s = good_state();
  s.field_x_ut(5000);
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_out_of_range");
  s = good_state();
  s.heading_accuracy_deg(1000);
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_out_of_range");
  s = good_state();
  s.heading_accuracy_deg(-1);  // unknown is fine
  EXPECT_EQ(validate_state(s, l, kT0), nullptr);
  s = good_state();
  s.sample_time_ns(kT0 + 3600LL * 1'000'000'000LL);
  EXPECT_STREQ(validate_state(s, l, kT0), "phone_state_time_implausible");
  for (const char* bad : {"", "u0/left", "has space", "tab\tid"}) {
    s = good_state();
    s.user_id(bad);
    EXPECT_STREQ(validate_state(s, l, kT0), "bad_user_id") << bad;
  }
  EXPECT_FALSE(is_valid_user_id(std::string(65, 'a')));
  EXPECT_TRUE(is_valid_user_id(std::string(64, 'a')));
}

TEST(History, BoundedByAgeAndCount) {
  History::Options o;
  o.keep_s = 1.0;
  o.max_samples = 1000;
  History h(o);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(h.offer(at(kT0 + i * 50 * kMs, 0)), History::Offer::kAccepted);
  // 1 s at 20 Hz: 21 samples including both ends.
  EXPECT_EQ(h.size(), 21u);
  EXPECT_EQ(h.samples().front().time_ns, kT0 + 79 * 50 * kMs);

  o.keep_s = 100.0;
  o.max_samples = 16;
  History small(o);
  for (int i = 0; i < 100; ++i) (void)small.offer(at(kT0 + i * kMs, 0));
  EXPECT_EQ(small.size(), 16u);
  EXPECT_EQ(small.newest_ns(), kT0 + 99 * kMs);
}

TEST(History, BackwardsRefusedThenClockReset) {
  History::Options o;
  o.time_reset_after = 3;
  History h(o);
  EXPECT_EQ(h.offer(at(kT0 + 10 * kMs, 0)), History::Offer::kAccepted);
  EXPECT_EQ(h.offer(at(kT0 + 10 * kMs, 0)), History::Offer::kBackwards);  // repeated
  EXPECT_EQ(h.offer(at(kT0 + 5 * kMs, 0)), History::Offer::kBackwards);
  EXPECT_EQ(h.offer(at(kT0 + 6 * kMs, 0)), History::Offer::kReset);       // third in a row
  EXPECT_EQ(h.size(), 1u);
  EXPECT_EQ(h.newest_ns(), kT0 + 6 * kMs);
  EXPECT_EQ(h.offer(at(kT0 + 7 * kMs, 0)), History::Offer::kAccepted);
}

TEST(CandidateId, IncreasingAndAboveTheWindowTime) {
  EXPECT_EQ(next_candidate_id(0, kT0), static_cast<uint64_t>(kT0));
  EXPECT_EQ(next_candidate_id(static_cast<uint64_t>(kT0), kT0), static_cast<uint64_t>(kT0) + 1);
  EXPECT_EQ(next_candidate_id(5, -3), 6u);
}

TEST(FillCandidate, CentreAndWrappedHeading) {
  WindowStats w;
  w.count = 4;
  w.heading_deg = 359.99999999;  // would round to 360.0f
  msg::AlignmentCandidate c;
  fill_candidate(w, kT0, kT0 + 500 * kMs, c);
  EXPECT_EQ(c.sample_time_ns(), kT0 + 250 * kMs);
  EXPECT_LT(c.phone_heading_deg(), 360.0f);
  EXPECT_EQ(c.phone_sample_count(), 4u);
}

}  // namespace
}  // namespace earmag::domain
