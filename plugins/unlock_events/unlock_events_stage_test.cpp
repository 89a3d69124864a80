// The unlock detector: window assembly, when it publishes, timeouts, bounds and rejections.
#include "unlock_events_stage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

namespace earmag::unlock_events {
namespace {

constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kMs = 1'000'000;

msg::PhoneState state(const std::string& user, int64_t t, double heading) {
  msg::PhoneState s;
  s.user_id(user);
  s.sample_time_ns(t);
  s.receive_time_ns(t);
  s.heading_deg(static_cast<float>(heading));
  s.heading_accuracy_deg(5);
  s.field_x_ut(0);
  s.field_y_ut(30);
  s.field_z_ut(-40);  // |B| = 50
  s.gravity_x_mps2(0.5f);
  s.gravity_y_mps2(8.0f);
  s.gravity_z_mps2(5.0f);
  s.screen_on(true);
  s.locked(false);
  return s;
}

msg::PhoneEvent event(const std::string& user, int64_t t, uint32_t id,
                      msg::PhoneEventKind kind = msg::PHONE_UNLOCK) {
  msg::PhoneEvent e;
  e.user_id(user);
  e.sample_time_ns(t);
  e.receive_time_ns(t);
  e.kind(kind);
  e.event_id(id);
  return e;
}

class UnlockTest : public ::testing::Test {
 protected:
  UnlockTest() : stage_(StageOptions{}, counter()) {}
  UnlockStage::Reject counter() {
    return [this](const char* r) { ++rejects_[r]; };
  }
  // States every 50 ms over [from, to], heading chosen per index.
  template <typename Heading>
  std::vector<msg::AlignmentCandidate> feed(UnlockStage& st, const std::string& user, int64_t from, int64_t to,
                                            Heading heading) {
    std::vector<msg::AlignmentCandidate> all;
    int i = 0;
    for (int64_t t = from; t <= to; t += 50 * kMs, ++i) {
      auto out = st.on_state(state(user, t, heading(i)), t);
      all.insert(all.end(), out.begin(), out.end());
    }
    return all;
  }

  std::map<std::string, int> rejects_;
  UnlockStage stage_;
};

TEST_F(UnlockTest, WindowAroundTheUnlockAcrossNorth) {
  const int64_t t = kT0 + 2000 * kMs;
  // Outside the window the phone points east; inside, it alternates 358/2.
  auto before = feed(stage_, "u0", kT0, t - 300 * kMs, [](int) { return 90.0; });
  EXPECT_TRUE(before.empty());
  EXPECT_TRUE(stage_.on_event(event("u0", t, 2), t).empty());
  // The window [t-250, t+250] ms holds the states at t-250, -200, ..., +250.
  auto inside = feed(stage_, "u0", t - 250 * kMs, t + 250 * kMs, [](int i) { return i % 2 ? 2.0 : 358.0; });
  EXPECT_TRUE(inside.empty()) << "a state at the window end does not close it: one later might still be inside";
  auto after = stage_.on_state(state("u0", t + 300 * kMs, 90.0), t + 300 * kMs);
  ASSERT_EQ(after.size(), 1u);
  const msg::AlignmentCandidate& c = after[0];
  EXPECT_EQ(c.user_id().to_string(), "u0");
  EXPECT_EQ(c.source(), msg::CANDIDATE_UNLOCK);
  EXPECT_EQ(c.window_start_ns(), t - 250 * kMs);
  EXPECT_EQ(c.window_end_ns(), t + 250 * kMs);
  EXPECT_EQ(c.sample_time_ns(), t);
  EXPECT_EQ(c.phone_sample_count(), 11u);
  EXPECT_NEAR(std::min<double>(c.phone_heading_deg(), 360.0 - c.phone_heading_deg()), 0.0, 0.25);
  EXPECT_NEAR(c.phone_heading_spread_deg(), 2.0, 0.05);
  EXPECT_NEAR(c.phone_heading_accuracy_deg(), 5.0, 1e-6);
  EXPECT_NEAR(c.phone_field_magnitude_ut(), 50.0, 1e-4);
  EXPECT_NEAR(c.phone_gravity_x_mps2(), 0.5, 1e-6);
  EXPECT_NEAR(c.phone_gravity_y_mps2(), 8.0, 1e-6);
  EXPECT_NEAR(c.phone_gravity_z_mps2(), 5.0, 1e-6);
  EXPECT_EQ(c.receive_time_ns(), t + 300 * kMs);
  EXPECT_EQ(stage_.pending("u0"), 0u);
  // Published once: later states and ticks add nothing.
  EXPECT_TRUE(stage_.on_state(state("u0", t + 350 * kMs, 90.0), t + 350 * kMs).empty());
  EXPECT_TRUE(stage_.tick(t + 10'000 * kMs).empty());
}

TEST_F(UnlockTest, LateEventClosesAtOnce) {
  const int64_t t = kT0 + 1000 * kMs;
  feed(stage_, "u0", kT0, t + 500 * kMs, [](int) { return 200.0; });
  auto out = stage_.on_event(event("u0", t, 1), t + 520 * kMs);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].phone_heading_deg(), 200.0, 1e-3);
  EXPECT_EQ(out[0].phone_sample_count(), 11u);
}

TEST_F(UnlockTest, AsymmetricWindowCentre) {
  StageOptions o;
  o.before_s = 0.5;
  o.after_s = 0.1;
  UnlockStage st(o, counter());
  const int64_t t = kT0 + 1000 * kMs;
  feed(st, "u0", kT0, t + 200 * kMs, [](int) { return 10.0; });
  auto out = st.on_event(event("u0", t, 1), t + 200 * kMs);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].sample_time_ns(), t - 200 * kMs);  // the centre of [t-500, t+100]
  EXPECT_EQ(out[0].phone_sample_count(), 13u);
}

TEST_F(UnlockTest, TimeoutClosesWithWhatIsThere) {
  const int64_t t = kT0 + 1000 * kMs;
  feed(stage_, "u0", kT0, t + 100 * kMs, [](int) { return 45.0; });  // the stream stops mid-window
  EXPECT_TRUE(stage_.on_event(event("u0", t, 1), t + 100 * kMs).empty());
  EXPECT_TRUE(stage_.tick(t + 100 * kMs + 999 * kMs).empty()) << "before the 1 s timeout";
  auto out = stage_.tick(t + 100 * kMs + 1000 * kMs);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].phone_sample_count(), 8u);  // t-250 .. t+100
  EXPECT_EQ(out[0].window_end_ns(), t + 250 * kMs);
  EXPECT_EQ(stage_.pending("u0"), 0u);
}

TEST_F(UnlockTest, TooFewSamplesNotPublished) {
  const int64_t t = kT0 + 1000 * kMs;
  stage_.on_state(state("u0", t - 400 * kMs, 10), t - 400 * kMs);
  stage_.on_state(state("u0", t, 10), t);
  stage_.on_state(state("u0", t + 100 * kMs, 10), t + 100 * kMs);
  stage_.on_event(event("u0", t, 1), t);
  // Two states inside, one before: below min_samples = 3 when the window closes.
  EXPECT_TRUE(stage_.on_state(state("u0", t + 600 * kMs, 10), t + 600 * kMs).empty());
  EXPECT_EQ(rejects_["too_few_phone_samples"], 1);
  // And an unlock with no phone data at all times out the same way.
  stage_.on_event(event("u1", t, 1), t);
  EXPECT_TRUE(stage_.tick(t + 2000 * kMs).empty());
  EXPECT_EQ(rejects_["too_few_phone_samples"], 2);
}

TEST_F(UnlockTest, OtherEventsOpenNoWindow) {
  const int64_t t = kT0 + 1000 * kMs;
  stage_.on_event(event("u0", t - 400 * kMs, 1, msg::PHONE_SCREEN_ON), t);
  stage_.on_event(event("u0", t + 3000 * kMs, 2, msg::PHONE_LOCK), t);
  stage_.on_event(event("u0", t + 3000 * kMs, 3, msg::PHONE_SCREEN_OFF), t);  // same time: fine
  EXPECT_EQ(stage_.pending("u0"), 0u);
  EXPECT_TRUE(feed(stage_, "u0", kT0, t + 4000 * kMs, [](int) { return 1.0; }).empty());
  EXPECT_TRUE(rejects_.empty());
}

TEST_F(UnlockTest, IdsUniqueAndIncreasingPerUser) {
  std::vector<msg::AlignmentCandidate> all;
  for (int k = 0; k < 3; ++k) {
    const int64_t t = kT0 + (1000 + 2000 * k) * kMs;
    for (const char* u : {"u0", "u1"}) {
      auto a = stage_.on_event(event(u, t, static_cast<uint32_t>(k + 1)), t);
      all.insert(all.end(), a.begin(), a.end());
    }
    for (int64_t s = t - 300 * kMs; s <= t + 300 * kMs; s += 50 * kMs)
      for (const char* u : {"u0", "u1"}) {
        auto a = stage_.on_state(state(u, s, 0), s);
        all.insert(all.end(), a.begin(), a.end());
      }
  }
  ASSERT_EQ(all.size(), 6u);
  std::map<std::string, uint64_t> last;
  for (const auto& c : all) {
    const std::string u = c.user_id().to_string();
    EXPECT_GT(c.candidate_id(), last[u]) << u;
    last[u] = c.candidate_id();
  }
  // Two unlocks at the same instant still get distinct ids.
  const int64_t t = kT0 + 10'000 * kMs;
  stage_.on_event(event("u0", t, 10), t);
  stage_.on_event(event("u0", t, 11), t);
  auto same = feed(stage_, "u0", t - 300 * kMs, t + 300 * kMs, [](int) { return 0.0; });
  ASSERT_EQ(same.size(), 2u);
  EXPECT_LT(same[0].candidate_id(), same[1].candidate_id());
}

TEST_F(UnlockTest, BadStatesRejectedAndCounted) {
  msg::PhoneState s = state("u0", kT0, 10);
  s.heading_deg(std::numeric_limits<float>::quiet_NaN());
  stage_.on_state(s, kT0);
  s = state("u0", kT0, 10);
  s.heading_deg(400);
  stage_.on_state(s, kT0);
  stage_.on_state(state("u0/left", kT0, 10), kT0);
  stage_.on_state(state("", kT0, 10), kT0);
  stage_.on_state(state("u0", kT0 + 100 * kMs, 10), kT0);
  stage_.on_state(state("u0", kT0 + 50 * kMs, 10), kT0);  // backwards
  stage_.on_state(state("u0", kT0 + 100 * kMs, 10), kT0);  // repeated
  stage_.on_state(state("u0", kT0 + 7200LL * 1000 * kMs, 10), kT0);
  EXPECT_EQ(rejects_["phone_state_not_finite"], 1);
  EXPECT_EQ(rejects_["phone_state_out_of_range"], 1);
  EXPECT_EQ(rejects_["bad_user_id"], 2);
  EXPECT_EQ(rejects_["phone_state_time_backwards"], 2);
  EXPECT_EQ(rejects_["phone_state_time_implausible"], 1);
  EXPECT_EQ(stage_.buffered("u0"), 1u);
}

TEST_F(UnlockTest, BadEventsRejectedAndCounted) {
  const int64_t t = kT0 + 1000 * kMs;
  stage_.on_event(event("u0", t, 1), t);
  stage_.on_event(event("u0", t, 1), t);                  // redelivered
  stage_.on_event(event("u0", t - 500 * kMs, 2), t);      // back in time
  stage_.on_event(event("a/b", t, 3), t);
  stage_.on_event(event("u0", t + 10, 4, static_cast<msg::PhoneEventKind>(17)), t);
  stage_.on_event(event("u0", t + 7200LL * 1000 * kMs, 5), t);
  EXPECT_EQ(rejects_["phone_event_duplicate"], 1);
  EXPECT_EQ(rejects_["phone_event_time_backwards"], 1);
  EXPECT_EQ(rejects_["bad_user_id"], 1);
  EXPECT_EQ(rejects_["phone_event_unknown_kind"], 1);
  EXPECT_EQ(rejects_["phone_event_time_implausible"], 1);
  EXPECT_EQ(stage_.pending("u0"), 1u);
  // A restarted bridge counts from 1 again, at a later time: accepted.
  stage_.on_event(event("u0", t + 5000 * kMs, 1), t + 5000 * kMs);
  EXPECT_EQ(stage_.pending("u0"), 2u);
}

TEST_F(UnlockTest, ClockResetDropsOpenWindows) {
  StageOptions o;
  o.history.time_reset_after = 3;
  UnlockStage st(o, counter());
  const int64_t t = kT0 + 1000 * kMs;
  st.on_state(state("u0", t, 10), t);
  st.on_event(event("u0", t + 100 * kMs, 1), t);
  for (int i = 1; i <= 3; ++i) st.on_state(state("u0", kT0 + i * kMs, 10), t);
  EXPECT_EQ(rejects_["phone_state_time_backwards"], 2);
  EXPECT_EQ(rejects_["phone_state_time_reset"], 1);
  EXPECT_EQ(st.pending("u0"), 0u);
  // After the reset, an event on the new timeline is not "backwards".
  st.on_event(event("u0", kT0 + 200 * kMs, 2), t);
  EXPECT_EQ(st.pending("u0"), 1u);
}

TEST_F(UnlockTest, BuffersAndTablesBounded) {
  StageOptions o;
  o.history.max_samples = 16;
  o.max_users = 2;
  o.max_pending = 2;
  UnlockStage st(o, counter());
  for (int i = 0; i < 200; ++i) st.on_state(state("u0", kT0 + i * 50 * kMs, 0), kT0);
  EXPECT_EQ(st.buffered("u0"), 16u);
  st.on_state(state("u1", kT0, 0), kT0);
  st.on_state(state("u2", kT0, 0), kT0);
  EXPECT_EQ(st.user_count(), 2u);
  EXPECT_EQ(rejects_["too_many_users"], 1);
  const int64_t t = kT0 + 20'000 * kMs;
  for (uint32_t k = 0; k < 3; ++k) st.on_event(event("u0", t + k * 10, k + 1), kT0);
  EXPECT_EQ(st.pending("u0"), 2u);
  EXPECT_EQ(rejects_["too_many_pending_windows"], 1);

  // The default age bound: 10 s of states at 20 Hz.
  for (int i = 0; i < 400; ++i) stage_.on_state(state("u9", kT0 + i * 50 * kMs, 0), kT0);
  EXPECT_EQ(stage_.buffered("u9"), 201u);
}

TEST_F(UnlockTest, IdleUserMakesRoom) {
  StageOptions o;
  o.max_users = 1;
  o.user_idle_timeout_s = 10;
  UnlockStage st(o, counter());
  st.on_state(state("a", kT0, 0), kT0);
  st.on_state(state("b", kT0 + 20'000 * kMs, 0), kT0 + 20'000 * kMs);
  EXPECT_EQ(rejects_["user_evicted_idle"], 1);
  EXPECT_EQ(st.user_count(), 1u);
  EXPECT_EQ(st.buffered("b"), 1u);
}

}  // namespace
}  // namespace earmag::unlock_events
