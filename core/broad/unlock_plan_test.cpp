// The unlock plan: unlocks at the protocol's times and still (or turning)
// moments — checked against a brute-force search written independently here —
// the phone's heading against the truth, and the bad-phone shares.
#include "broad/frames.h"
#include "broad/trial_stats.h"
#include "broad/unlock_plan.h"
#include "broad_test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

namespace earmag::broad {
namespace {

double angle_diff(double a, double b) { return std::remainder(a - b, 360.0); }

int64_t ns_of(double s) { return std::llround(s * 1e9); }

// The protocol read literally, one row at a time: the first row instant t in
// [slot, slot + every) whose window [t − 0.25 s, t + 0.25 s] lies inside the
// data, starts after the previous unlock's window, and has truth on every row
// and, for a still unlock, |gyro| < 0.3 rad/s on every row; for a head turn
// |gyro(t)| >= 1 rad/s. Returns the row, or -1.
long brute_force(const Trial& t, double slot, double every, bool turn, int64_t previous_end_ns) {
  const auto& r = t.rows;
  for (size_t c = 0; c < r.size(); ++c) {
    const int64_t tc = ns_of(r[c].t_s);
    if (tc < ns_of(slot) || tc >= ns_of(slot + every)) continue;
    const int64_t start = tc - 250'000'000, end = tc + 250'000'000;
    if (start <= previous_end_ns || start < ns_of(r.front().t_s) || end > ns_of(r.back().t_s)) continue;
    bool ok = !turn || r[c].gyr_radps.norm() >= 1.0;
    for (size_t i = 0; ok && i < r.size(); ++i) {
      const int64_t ti = ns_of(r[i].t_s);
      if (ti < start || ti > end) continue;
      ok = r[i].has_truth && (turn || r[i].gyr_radps.norm() < 0.3);
    }
    if (ok) return static_cast<long>(c);
  }
  return -1;
}

void expect_plan_matches_brute_force(const Trial& t, const ImportOptions& o, const UnlockPlan& plan) {
  int64_t previous_end = INT64_MIN;
  ASSERT_FALSE(plan.slots.empty());
  for (size_t k = 0; k < plan.slots.size(); ++k) {
    const Slot& s = plan.slots[k];
    SCOPED_TRACE("slot " + std::to_string(s.t_s) + " " + kind_name(s.kind));
    EXPECT_DOUBLE_EQ(s.t_s, o.first_s + static_cast<double>(std::llround((s.t_s - o.first_s) / o.every_s)) * o.every_s);
    const long row = brute_force(t, s.t_s, o.every_s, s.kind == UnlockKind::kHeadTurn, previous_end);
    if (row < 0) {
      EXPECT_EQ(s.unlock, -1);
      continue;
    }
    ASSERT_GE(s.unlock, 0);
    const Unlock& u = plan.unlocks[static_cast<size_t>(s.unlock)];
    EXPECT_EQ(u.row, static_cast<size_t>(row));
    EXPECT_EQ(u.kind, s.kind);
    EXPECT_EQ(u.t_ns, ns_of(t.rows[u.row].t_s));
    EXPECT_EQ(u.window_start_ns, u.t_ns - 250'000'000);
    EXPECT_EQ(u.window_end_ns, u.t_ns + 250'000'000);
    EXPECT_GE(u.t_ns, ns_of(s.t_s));
    EXPECT_LT(u.t_ns, ns_of(s.t_s + o.every_s));
    double max_gyro = 0;
    for (size_t i = u.first_row; i <= u.last_row; ++i) max_gyro = std::max(max_gyro, t.rows[i].gyr_radps.norm());
    EXPECT_DOUBLE_EQ(u.max_gyro_radps, max_gyro);
    if (s.kind == UnlockKind::kHeadTurn) {
      EXPECT_GE(max_gyro, 1.0);
    } else {
      EXPECT_LT(max_gyro, 0.3);
    }
    previous_end = u.window_end_ns;
  }
}

ImportOptions dense(double every, double bad = 0.0, uint64_t seed = 1) {
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = every;
  o.bad_phone = bad;
  o.seed = seed;
  return o;
}

TEST(UnlockPlan, DefaultSlotsOnTheExcerpt) {
  const Trial& t = testing::excerpt();
  const ImportOptions o;  // from 5 s every 15 s: slots 95 (reaching into the data), 110, 125
  const UnlockPlan plan = plan_unlocks(t, o, trial_stats(t).median_field_ut);
  ASSERT_EQ(plan.slots.size(), 3u);
  EXPECT_EQ(plan.slots[0].t_s, 95.0);
  EXPECT_EQ(plan.slots[2].t_s, 125.0);
  EXPECT_EQ(plan.unlocks.size(), 3u) << "each slot reaches a still break of trial 14";
  expect_plan_matches_brute_force(t, o, plan);
}

TEST(UnlockPlan, StillAndTurningInstantsMatchTheProtocol) {
  const Trial& t = testing::excerpt();
  const double median = trial_stats(t).median_field_ut;
  size_t skipped = 0, turns = 0, still = 0;
  for (const ImportOptions& o : {dense(2.5), dense(2.5, 1.0, 3), dense(1.0, 0.5, 2)}) {
    const UnlockPlan plan = plan_unlocks(t, o, median);
    expect_plan_matches_brute_force(t, o, plan);
    for (const Slot& s : plan.slots) skipped += s.unlock < 0 ? 1 : 0;
    for (const Unlock& u : plan.unlocks) (u.kind == UnlockKind::kHeadTurn ? turns : still) += 1;
  }
  EXPECT_GT(skipped, 0u) << "the excerpt has motion without still moments: some slots get no unlock";
  EXPECT_GE(turns, 3u);
  EXPECT_GT(still, 10u);
}

TEST(UnlockPlan, PhoneHeadingIsTheTruthPlusItsNoise) {
  const Trial& t = testing::excerpt();
  const double median = trial_stats(t).median_field_ut;
  ImportOptions exact = dense(0.5);
  exact.phone_noise_deg = 0.0;
  const UnlockPlan p0 = plan_unlocks(t, exact, median);
  ASSERT_GT(p0.unlocks.size(), 10u);
  for (const Unlock& u : p0.unlocks) {
    // The circular mean of the truth heading over the window, from the quaternions.
    double s = 0, c = 0;
    for (size_t i = u.first_row; i <= u.last_row; ++i) {
      const Eigen::Vector3d x = t.rows[i].q_truth * Eigen::Vector3d::UnitX();
      const double h = std::atan2(x.x(), x.y());
      s += std::sin(h);
      c += std::cos(h);
    }
    EXPECT_NEAR(angle_diff(u.truth_heading_deg, std::atan2(s, c) * kDegPerRad), 0.0, 1e-9);
    EXPECT_NEAR(angle_diff(u.phone_heading_deg, u.truth_heading_deg), 0.0, 1e-9);
    EXPECT_GE(u.phone_heading_deg, 0.0);
    EXPECT_LT(u.phone_heading_deg, 360.0);
    EXPECT_LT(std::abs(u.phone_field_ut - median), 5.0) << "N(0, 1 uT)";
  }
  // With noise: the same windows, errors like N(0, 1°).
  const UnlockPlan p1 = plan_unlocks(t, dense(0.5), median);
  ASSERT_EQ(p1.unlocks.size(), p0.unlocks.size());
  double sum2 = 0;
  for (size_t i = 0; i < p1.unlocks.size(); ++i) {
    EXPECT_EQ(p1.unlocks[i].row, p0.unlocks[i].row);
    const double e = angle_diff(p1.unlocks[i].phone_heading_deg, p1.unlocks[i].truth_heading_deg);
    EXPECT_LT(std::abs(e), 4.5);
    sum2 += e * e;
  }
  const double sd = std::sqrt(sum2 / static_cast<double>(p1.unlocks.size()));
  EXPECT_GT(sd, 0.6);
  EXPECT_LT(sd, 1.5);
  ImportOptions noisy = dense(0.5);
  noisy.phone_noise_deg = 10.0;
  const UnlockPlan p10 = plan_unlocks(t, noisy, median);
  double sum10 = 0;
  for (const Unlock& u : p10.unlocks) sum10 += std::pow(angle_diff(u.phone_heading_deg, u.truth_heading_deg), 2);
  EXPECT_GT(std::sqrt(sum10 / static_cast<double>(p10.unlocks.size())), 6.0) << "--phone-noise is used";
}

TEST(UnlockPlan, BadUnlocksChangeOnlyWhatTheirKindChanges) {
  const Trial& t = testing::excerpt();
  const double median = trial_stats(t).median_field_ut;
  const UnlockPlan good = plan_unlocks(t, dense(1.0, 0.0, 5), median);
  const UnlockPlan bad = plan_unlocks(t, dense(1.0, 1.0, 5), median);
  ASSERT_EQ(good.slots.size(), bad.slots.size());
  size_t compared[4] = {0, 0, 0, 0};
  for (size_t k = 0; k < bad.slots.size(); ++k) {
    const Slot& sb = bad.slots[k];
    const Slot& sg = good.slots[k];
    if (sb.unlock < 0 || sg.unlock < 0) continue;
    const Unlock& b = bad.unlocks[static_cast<size_t>(sb.unlock)];
    const Unlock& g = good.unlocks[static_cast<size_t>(sg.unlock)];
    if (b.row != g.row) continue;  // an earlier slot placed differently
    ++compared[static_cast<int>(b.kind)];
    EXPECT_EQ(b.tilt_deg, g.tilt_deg);
    EXPECT_GE(b.tilt_deg, 20.0);
    EXPECT_LE(b.tilt_deg, 50.0);
    switch (b.kind) {
      case UnlockKind::kLandscape:
        EXPECT_EQ(b.facing_deg, g.phone_heading_deg);
        EXPECT_NEAR(angle_diff(b.phone_heading_deg, g.phone_heading_deg), 90.0 * b.landscape_sign, 1e-9);
        EXPECT_EQ(b.phone_field_ut, g.phone_field_ut);
        break;
      case UnlockKind::kAnomaly:
        EXPECT_EQ(b.phone_heading_deg, g.phone_heading_deg);
        EXPECT_DOUBLE_EQ(b.phone_field_ut, 1.4 * g.phone_field_ut);
        break;
      case UnlockKind::kHeadTurn:
      case UnlockKind::kGood: ADD_FAILURE() << "a still slot and a turn at the same row"; break;
    }
  }
  EXPECT_GT(compared[1], 0u);
  EXPECT_GT(compared[2], 0u);
  // A head turn faces the truth heading at its window's start.
  for (const Unlock& u : bad.unlocks)
    if (u.kind == UnlockKind::kHeadTurn) {
      EXPECT_NEAR(angle_diff(u.truth_heading_deg, heading_deg(t.rows[u.first_row].q_truth)), 0.0, 1e-9);
      EXPECT_LT(std::abs(angle_diff(u.phone_heading_deg, u.truth_heading_deg)), 4.5);
    }
}

// 1 s still, 1 s turning at 2 rad/s, repeated: every slot of 2 s has both a
// still moment and a turn, so every slot is placed whatever its kind.
Trial alternating(double duration_s) {
  return testing::synthetic_trial(duration_s, [](double t) { return std::fmod(t, 2.0) < 1.0 ? 0.0 : 2.0; });
}

std::map<UnlockKind, int> count_kinds(const UnlockPlan& p) {
  std::map<UnlockKind, int> n;
  for (const Unlock& u : p.unlocks) ++n[u.kind];
  return n;
}

TEST(UnlockPlan, BadPhoneSharesAreExactAndSeeded) {
  const Trial t = alternating(99.5);
  ImportOptions o;
  o.first_s = 0.0;
  o.every_s = 2.0;  // 50 slots, 0 .. 98 s
  o.bad_phone = 0.3;
  const UnlockPlan p = plan_unlocks(t, o, 44.0);
  ASSERT_EQ(p.slots.size(), 50u);
  ASSERT_EQ(p.unlocks.size(), 50u) << "every slot placed";
  auto n = count_kinds(p);
  EXPECT_EQ(n[UnlockKind::kGood], 35);
  EXPECT_EQ(n[UnlockKind::kLandscape], 5);
  EXPECT_EQ(n[UnlockKind::kAnomaly], 5);
  EXPECT_EQ(n[UnlockKind::kHeadTurn], 5);
  for (const Unlock& u : p.unlocks) {
    const double phase = std::fmod(t.rows[u.row].t_s, 2.0);
    if (u.kind == UnlockKind::kHeadTurn) {
      EXPECT_GE(phase, 1.0) << "turn unlock while turning";
    } else {
      EXPECT_GE(phase, 0.245) << "still window starts after the turn ended (last turning row 1.5 ms before)";
      EXPECT_LE(phase, 0.75);
    }
  }

  // 10 bad of 50: thirds 4/3/3, the extra one to a seeded kind.
  o.bad_phone = 0.2;
  std::vector<std::vector<UnlockKind>> orders;
  std::map<UnlockKind, int> got_four;
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
    o.seed = seed;
    const UnlockPlan q = plan_unlocks(t, o, 44.0);
    auto m = count_kinds(q);
    EXPECT_EQ(m[UnlockKind::kGood], 40);
    int fours = 0, threes = 0;
    for (UnlockKind k : {UnlockKind::kLandscape, UnlockKind::kAnomaly, UnlockKind::kHeadTurn}) {
      fours += m[k] == 4 ? 1 : 0;
      threes += m[k] == 3 ? 1 : 0;
      if (m[k] == 4) ++got_four[k];
    }
    EXPECT_EQ(fours, 1);
    EXPECT_EQ(threes, 2);
    std::vector<UnlockKind> kinds;
    for (const Slot& s : q.slots) kinds.push_back(s.kind);
    orders.push_back(kinds);
    // Same seed, same plan.
    const UnlockPlan again = plan_unlocks(t, o, 44.0);
    for (size_t i = 0; i < q.unlocks.size(); ++i) {
      EXPECT_EQ(again.unlocks[i].row, q.unlocks[i].row);
      EXPECT_EQ(again.unlocks[i].phone_heading_deg, q.unlocks[i].phone_heading_deg);
    }
  }
  for (size_t i = 1; i < orders.size(); ++i) EXPECT_NE(orders[i], orders[0]) << "seed changes which slots are bad";
  // Which slots are bad, whatever their kind: spread by the seed, not the first ten.
  std::set<std::vector<bool>> bad_sets;
  for (const auto& kinds : orders) {
    std::vector<bool> bad;
    size_t in_first_ten = 0;
    for (size_t i = 0; i < kinds.size(); ++i) {
      bad.push_back(kinds[i] != UnlockKind::kGood);
      in_first_ten += i < 10 && kinds[i] != UnlockKind::kGood ? 1 : 0;
    }
    EXPECT_LT(in_first_ten, 10u);
    bad_sets.insert(bad);
  }
  EXPECT_EQ(bad_sets.size(), orders.size()) << "every seed picks other slots";
  EXPECT_GE(got_four.size(), 2u) << "the remainder goes to a seeded kind, not always the same";

  o.bad_phone = 0.0;
  EXPECT_EQ(count_kinds(plan_unlocks(t, o, 44.0))[UnlockKind::kGood], 50);
  o.bad_phone = 1.0;
  auto all = count_kinds(plan_unlocks(t, o, 44.0));
  EXPECT_EQ(all[UnlockKind::kGood], 0);
  EXPECT_GE(all[UnlockKind::kLandscape], 16);
  EXPECT_LE(all[UnlockKind::kLandscape], 17);
}

TEST(UnlockPlan, AWindowNeedsDataThroughout) {
  // Still throughout, but 0.2 s of rows missing after 5.1 s: no window may
  // span the hole, so the first unlock at or after 5 s waits until a whole
  // window fits after it.
  Trial t = testing::synthetic_trial(10.0, [](double) { return 0.0; });
  Trial holed = t;
  holed.rows.clear();
  for (const TrialRow& r : t.rows)
    if (r.t_s < 5.1 || r.t_s > 5.3) holed.rows.push_back(r);
  holed.truth_rows = holed.rows.size();
  ImportOptions o;
  o.first_s = 5.0;
  o.every_s = 6.0;  // one slot
  const UnlockPlan whole = plan_unlocks(t, o, 44.0);
  ASSERT_EQ(whole.unlocks.size(), 1u);
  EXPECT_NEAR(whole.unlocks[0].t_ns * 1e-9, 5.0, 0.004) << "still from the start: the slot's own instant";
  const UnlockPlan p = plan_unlocks(holed, o, 44.0);
  ASSERT_EQ(p.unlocks.size(), 1u);
  const Unlock& u = p.unlocks[0];
  EXPECT_GT(u.window_start_ns * 1e-9, 5.3);
  EXPECT_LT(u.window_start_ns * 1e-9, 5.31);
}

TEST(UnlockPlan, SlotsAreClippedToTheData) {
  const Trial t = alternating(10.0);
  ImportOptions o;
  o.first_s = 5.0;
  o.every_s = 15.0;
  const UnlockPlan p = plan_unlocks(t, o, 44.0);
  ASSERT_EQ(p.slots.size(), 1u);
  ASSERT_EQ(p.unlocks.size(), 1u);
  EXPECT_EQ(p.unlocks[0].t_ns, ns_of(t.rows[p.unlocks[0].row].t_s));
  // 5-6 s turns; the first still window in the slot starts when it ends.
  EXPECT_NEAR(static_cast<double>(p.unlocks[0].t_ns) * 1e-9, 6.25, 0.004);
  o.first_s = 20.0;
  EXPECT_TRUE(plan_unlocks(t, o, 44.0).slots.empty()) << "a first slot after the data";
}

}  // namespace
}  // namespace earmag::broad
