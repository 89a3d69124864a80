// Sample-time timers and inline strands: the two pieces that make a lockstep
// replay one fixed sequence of plugin calls.
#include "host/sample_time_timers.h"
#include "host/strand.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

namespace earmag::host {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;

TEST(SampleTimeTimers, FireInDeadlineOrderWithTheClockAtEachDeadline) {
  ManualClock clock;
  clock.advance_to(kT0);
  std::vector<std::pair<std::string, int64_t>> fired;
  int drains = 0;
  SampleTimeTimers timers(clock, [&] { ++drains; });
  int a = 0, b = 0;
  timers.add(&a, 100 * kMs, [&](int64_t now) {
    EXPECT_EQ(now, clock.now_ns());
    fired.emplace_back("a", now - kT0);
  });
  timers.add(&b, 250 * kMs, [&](int64_t now) { fired.emplace_back("b", now - kT0); });
  timers.advance_to(kT0 + 99 * kMs);
  EXPECT_TRUE(fired.empty());
  timers.advance_to(kT0 + 500 * kMs);
  const std::vector<std::pair<std::string, int64_t>> want = {
      {"a", 100 * kMs}, {"a", 200 * kMs}, {"b", 250 * kMs}, {"a", 300 * kMs},
      {"a", 400 * kMs}, {"a", 500 * kMs}, {"b", 500 * kMs}};
  EXPECT_EQ(fired, want);  // equal deadlines: the timer added first fires first
  EXPECT_EQ(drains, 7);
  EXPECT_EQ(clock.now_ns(), kT0 + 500 * kMs);
  timers.remove_owner(&a);
  fired.clear();
  timers.advance_to(kT0 + 1000 * kMs);
  EXPECT_EQ(fired, (std::vector<std::pair<std::string, int64_t>>{{"b", 750 * kMs}, {"b", 1000 * kMs}}));
  EXPECT_EQ(timers.fired(), 9u);
}

TEST(SampleTimeTimers, ALongGapFiresABoundedNumberOfTimesAndCountsTheRest) {
  ManualClock clock;
  clock.advance_to(kT0);
  SampleTimeTimers timers(clock, nullptr);
  int owner = 0;
  uint64_t n = 0;
  timers.add(&owner, 1 * kMs, [&](int64_t) { ++n; });
  const int64_t gap = (SampleTimeTimers::kMaxCatchUp + 5000) * kMs;
  timers.advance_to(kT0 + gap);
  EXPECT_EQ(n, static_cast<uint64_t>(SampleTimeTimers::kMaxCatchUp));
  EXPECT_EQ(timers.skipped(), 5000u);
  // Back on the period grid after the skip.
  timers.advance_to(kT0 + gap + 1 * kMs);
  EXPECT_EQ(n, static_cast<uint64_t>(SampleTimeTimers::kMaxCatchUp) + 1);
}

TEST(SampleTimeTimers, StoppedTimersNeverFire) {
  ManualClock clock;
  clock.advance_to(kT0);
  SampleTimeTimers timers(clock, nullptr);
  int owner = 0, n = 0;
  timers.add(&owner, 10 * kMs, [&](int64_t) { ++n; });
  timers.stop();
  timers.advance_to(kT0 + 1000 * kMs);
  EXPECT_EQ(n, 0);
}

TEST(InlineStrand, RunsEachTaskBeforePostReturnsAndNeverReentersOne) {
  Strand strand(4, Strand::Mode::kInline);
  std::vector<std::string> order;
  EXPECT_TRUE(strand.post([&] {
    order.push_back("outer begins");
    EXPECT_TRUE(strand.post([&] { order.push_back("inner"); }));
    order.push_back("outer ends");
  }));
  order.push_back("after post");
  EXPECT_EQ(order, (std::vector<std::string>{"outer begins", "outer ends", "inner", "after post"}));
  // Never full: lockstep must not drop, whatever the capacity.
  int n = 0;
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(strand.post([&] { ++n; }));
  EXPECT_EQ(n, 100);
  int synced = 0;
  strand.run_sync([&] { synced = 1; });
  EXPECT_EQ(synced, 1);
  strand.stop();
  EXPECT_FALSE(strand.post([&] { ++n; }));
  EXPECT_EQ(n, 100);
}

}  // namespace
}  // namespace earmag::host
