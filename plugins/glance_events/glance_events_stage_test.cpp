// The glance detector: each heuristic triggered and not triggered, spacing, sessions, bounds, bad input.
#include "glance_events_stage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

namespace earmag::glance_events {
namespace {

constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;  // 2026-01-01
constexpr int64_t kMs = 1'000'000;
constexpr double kG = 9.80665;
constexpr double kDeg = M_PI / 180.0;

struct Pose {
  double heading = 100;
  double tilt_deg = 35;  // screen tilted back from vertical
  double roll_deg = 0;   // in the screen plane; 90 = landscape
  double g = kG;
  bool screen_on = true;
  bool locked = false;
};

msg::PhoneState state(const std::string& user, int64_t t, const Pose& p) {
  msg::PhoneState s;
  s.user_id(user);
  s.sample_time_ns(t);
  s.heading_deg(static_cast<float>(p.heading));
  s.heading_accuracy_deg(5);
  s.field_y_ut(20);
  s.field_z_ut(-45);
  s.gravity_x_mps2(static_cast<float>(p.g * std::sin(p.roll_deg * kDeg) * std::cos(p.tilt_deg * kDeg)));
  s.gravity_y_mps2(static_cast<float>(p.g * std::cos(p.roll_deg * kDeg) * std::cos(p.tilt_deg * kDeg)));
  s.gravity_z_mps2(static_cast<float>(p.g * std::sin(p.tilt_deg * kDeg)));
  s.screen_on(p.screen_on);
  s.locked(p.locked);
  return s;
}

msg::PhoneEvent event(const std::string& user, int64_t t, uint32_t id, msg::PhoneEventKind kind) {
  msg::PhoneEvent e;
  e.user_id(user);
  e.sample_time_ns(t);
  e.kind(kind);
  e.event_id(id);
  return e;
}

class GlanceTest : public ::testing::Test {
 protected:
  GlanceTest() : stage_(StageOptions{}, counter()) {}
  GlanceStage::Reject counter() {
    return [this](const char* r) { ++rejects_[r]; };
  }
  // States every 50 ms over [from, to); pose per time.
  template <typename PoseAt>
  std::vector<msg::AlignmentCandidate> feed(GlanceStage& st, int64_t from, int64_t to, PoseAt pose,
                                            const std::string& user = "u0") {
    std::vector<msg::AlignmentCandidate> all;
    for (int64_t t = from; t < to; t += 50 * kMs) {
      auto out = st.on_state(state(user, t, pose(t)), t);
      all.insert(all.end(), out.begin(), out.end());
    }
    return all;
  }
  std::vector<msg::AlignmentCandidate> feed(GlanceStage& st, int64_t from, int64_t to, Pose p) {
    return feed(st, from, to, [p](int64_t) { return p; });
  }

  std::map<std::string, int> rejects_;
  GlanceStage stage_;
};

TEST_F(GlanceTest, FirstStillWindowAfterUnlockAcrossNorth) {
  Pose locked;
  locked.locked = true;
  EXPECT_TRUE(feed(stage_, kT0, kT0 + 1000 * kMs, locked).empty()) << "held up but locked: not in use";
  const int64_t unlock = kT0 + 1000 * kMs;
  // Unlocked and still, the heading jittering either side of north.
  auto out = feed(stage_, unlock, unlock + 3000 * kMs, [&](int64_t t) {
    Pose p;
    p.heading = ((t - unlock) / (50 * kMs)) % 2 ? 1.0 : 359.0;
    return p;
  });
  ASSERT_EQ(out.size(), 1u) << "one candidate per session";
  const msg::AlignmentCandidate& c = out[0];
  EXPECT_EQ(c.source(), msg::CANDIDATE_GLANCE);
  EXPECT_EQ(c.user_id().to_string(), "u0");
  // The first window lying inside the session: [unlock, unlock + 0.5 s].
  EXPECT_EQ(c.window_start_ns(), unlock);
  EXPECT_EQ(c.window_end_ns(), unlock + 500 * kMs);
  EXPECT_EQ(c.sample_time_ns(), unlock + 250 * kMs);
  EXPECT_EQ(c.phone_sample_count(), 11u);
  EXPECT_NEAR(std::min<double>(c.phone_heading_deg(), 360.0 - c.phone_heading_deg()), 0.0, 0.2);
  EXPECT_NEAR(c.phone_heading_spread_deg(), 1.0, 0.05);
  EXPECT_NEAR(c.phone_gravity_z_mps2(), kG * std::sin(35 * kDeg), 1e-3);
  EXPECT_GT(c.candidate_id(), 0u);
  EXPECT_EQ(stage_.last_verdict("u0"), Verdict::kTooSoon);
}

TEST_F(GlanceTest, SpacingAndSessions) {
  Pose held, off;
  off.screen_on = false;
  off.locked = true;
  EXPECT_EQ(feed(stage_, kT0, kT0 + 2000 * kMs, held).size(), 1u);
  feed(stage_, kT0 + 2000 * kMs, kT0 + 3000 * kMs, off);
  // A new session 3 s later: within min_spacing_s = 10 of the last candidate.
  EXPECT_TRUE(feed(stage_, kT0 + 3000 * kMs, kT0 + 5000 * kMs, held).empty());
  EXPECT_EQ(stage_.last_verdict("u0"), Verdict::kTooSoon);
  feed(stage_, kT0 + 5000 * kMs, kT0 + 11'000 * kMs, off);
  auto later = feed(stage_, kT0 + 11'000 * kMs, kT0 + 13'000 * kMs, held);
  ASSERT_EQ(later.size(), 1u);
  EXPECT_EQ(later[0].window_start_ns(), kT0 + 11'000 * kMs);
}

TEST_F(GlanceTest, UnlimitedPerSessionStillSpaced) {
  StageOptions o;
  o.max_per_session = 0;
  o.min_spacing_s = 2.0;
  GlanceStage st(o, counter());
  auto out = feed(st, kT0, kT0 + 10'000 * kMs, Pose{});
  ASSERT_EQ(out.size(), 5u);  // centres at 0.25, 2.25, 4.25, 6.25, 8.25 s
  for (size_t i = 1; i < out.size(); ++i) {
    EXPECT_GE(out[i].sample_time_ns() - out[i - 1].sample_time_ns(), 2000 * kMs);
    EXPECT_GT(out[i].candidate_id(), out[i - 1].candidate_id());
  }
}

TEST_F(GlanceTest, TurningPhoneIsNotAGlance) {
  // 30 deg/s: 15 deg over the window.
  auto turning = [](int64_t t) {
    Pose p;
    p.heading = std::fmod(100 + 30.0 * static_cast<double>(t - kT0) * 1e-9, 360.0);
    return p;
  };
  EXPECT_TRUE(feed(stage_, kT0, kT0 + 3000 * kMs, turning).empty());
  EXPECT_EQ(stage_.last_verdict("u0"), Verdict::kMoving);

  // A slow steady turn keeps the standard deviation small; the span catches it.
  StageOptions o;
  o.max_heading_spread_deg = 100;
  GlanceStage st(o, counter());
  auto slow = [](int64_t t) {
    Pose p;
    p.heading = 100 + 20.0 * static_cast<double>(t - kT0) * 1e-9;  // 10 deg over the window
    return p;
  };
  EXPECT_TRUE(feed(st, kT0, kT0 + 3000 * kMs, slow).empty());
  EXPECT_EQ(st.last_verdict("u0"), Verdict::kMoving);
}

TEST_F(GlanceTest, PostureOutsideTheFaceIsNotAGlance) {
  struct Case {
    const char* what;
    Pose pose;
  };
  Pose landscape, flat, upright, swung, upside_down, face_down;
  landscape.roll_deg = 90;
  flat.tilt_deg = 88;
  upright.tilt_deg = 0;
  swung.g = 13.5;
  upside_down.roll_deg = 180;
  face_down.tilt_deg = -30;
  for (const Case& c : {Case{"landscape", landscape}, Case{"flat", flat}, Case{"upright", upright},
                        Case{"swung", swung}, Case{"upside down", upside_down}, Case{"face down", face_down}}) {
    GlanceStage st(StageOptions{}, counter());
    EXPECT_TRUE(feed(st, kT0, kT0 + 2000 * kMs, c.pose).empty()) << c.what;
    EXPECT_EQ(st.last_verdict("u0"), Verdict::kNotHeldUp) << c.what;
  }
  // Just inside each limit is a glance.
  Pose edge;
  edge.roll_deg = 25;
  edge.tilt_deg = 65;
  GlanceStage st(StageOptions{}, counter());
  EXPECT_EQ(feed(st, kT0, kT0 + 2000 * kMs, edge).size(), 1u);
}

TEST_F(GlanceTest, GapRestartsTheSession) {
  Pose held;
  // 0.3 s of states, a 0.4 s hole, then states again.
  EXPECT_TRUE(feed(stage_, kT0, kT0 + 300 * kMs, held).empty());
  auto out = feed(stage_, kT0 + 700 * kMs, kT0 + 2000 * kMs, held);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].window_start_ns(), kT0 + 700 * kMs);
}

TEST_F(GlanceTest, ScreenOffStateEndsTheSession) {
  Pose held, off;
  off.screen_on = false;
  std::vector<msg::AlignmentCandidate> out;
  for (int i = 0; i < 40; ++i) {
    const int64_t t = kT0 + i * 50 * kMs;
    // Every 8th state reports the screen off: no 0.5 s window is ever all in use.
    auto c = stage_.on_state(state("u0", t, i % 8 == 7 ? off : held), t);
    out.insert(out.end(), c.begin(), c.end());
  }
  EXPECT_TRUE(out.empty());
}

TEST_F(GlanceTest, LockEventInsideTheWindowVetoes) {
  Pose held;
  // The lock event arrives first; the states still say unlocked (lagging).
  stage_.on_event(event("u0", kT0 + 400 * kMs, 1, msg::PHONE_LOCK), kT0);
  EXPECT_TRUE(feed(stage_, kT0, kT0 + 950 * kMs, held).empty());
  EXPECT_EQ(stage_.last_verdict("u0"), Verdict::kPutAway);
  // Once the window has moved past the event, a glance is possible again.
  EXPECT_EQ(feed(stage_, kT0 + 950 * kMs, kT0 + 1000 * kMs, held).size(), 1u);
  // Unlock and screen-on events change nothing.
  GlanceStage st(StageOptions{}, counter());
  st.on_event(event("u0", kT0 + 200 * kMs, 1, msg::PHONE_UNLOCK), kT0);
  st.on_event(event("u0", kT0 + 200 * kMs, 2, msg::PHONE_SCREEN_ON), kT0);
  auto out = feed(st, kT0, kT0 + 1000 * kMs, held);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].window_start_ns(), kT0);
}

TEST_F(GlanceTest, TooFewSamples) {
  StageOptions o;
  o.max_gap_s = 0.3;  // states 0.2 s apart stay one session
  GlanceStage st(o, counter());
  std::vector<msg::AlignmentCandidate> out;
  for (int i = 0; i < 20; ++i) {
    auto c = st.on_state(state("u0", kT0 + i * 200 * kMs, Pose{}), kT0);
    out.insert(out.end(), c.begin(), c.end());
  }
  EXPECT_TRUE(out.empty());  // 3 states per 0.5 s window, 5 needed
  EXPECT_EQ(st.last_verdict("u0"), Verdict::kTooFewSamples);
}

TEST_F(GlanceTest, BadInputsCounted) {
  msg::PhoneState s = state("u0", kT0, Pose{});
  s.gravity_y_mps2(std::numeric_limits<float>::quiet_NaN());
  stage_.on_state(s, kT0);
  stage_.on_state(state("u0/right", kT0, Pose{}), kT0);
  stage_.on_state(state("u0", kT0 + 100 * kMs, Pose{}), kT0);
  stage_.on_state(state("u0", kT0 + 100 * kMs, Pose{}), kT0);
  Pose bad;
  bad.heading = 361;
  stage_.on_state(state("u0", kT0 + 200 * kMs, bad), kT0);
  stage_.on_event(event("u0", kT0, 1, static_cast<msg::PhoneEventKind>(99)), kT0);
  stage_.on_event(event("u0", kT0, 2, msg::PHONE_LOCK), kT0);
  stage_.on_event(event("u0", kT0, 2, msg::PHONE_LOCK), kT0);
  stage_.on_event(event("u0", kT0 - 10, 3, msg::PHONE_SCREEN_OFF), kT0);
  EXPECT_EQ(rejects_["phone_state_not_finite"], 1);
  EXPECT_EQ(rejects_["bad_user_id"], 1);
  EXPECT_EQ(rejects_["phone_state_time_backwards"], 1);
  EXPECT_EQ(rejects_["phone_state_out_of_range"], 1);
  EXPECT_EQ(rejects_["phone_event_unknown_kind"], 1);
  EXPECT_EQ(rejects_["phone_event_duplicate"], 1);
  EXPECT_EQ(rejects_["phone_event_time_backwards"], 1);
}

TEST_F(GlanceTest, BuffersAndUsersBounded) {
  StageOptions o;
  o.history.max_samples = 16;
  o.max_users = 1;
  GlanceStage st(o, counter());
  feed(st, kT0, kT0 + 10'000 * kMs, Pose{});
  EXPECT_EQ(st.buffered("u0"), 16u);
  st.on_state(state("u1", kT0 + 10'000 * kMs, Pose{}), kT0);
  EXPECT_EQ(rejects_["too_many_users"], 1);
  EXPECT_EQ(st.user_count(), 1u);
  // The default age bound: 5 s at 20 Hz.
  feed(stage_, kT0, kT0 + 20'000 * kMs, Pose{});
  EXPECT_EQ(stage_.buffered("u0"), 101u);
}

}  // namespace
}  // namespace earmag::glance_events
