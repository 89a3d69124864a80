// Both detectors and the data checks on simulated sessions, judged against the
// simulator's answer key (Simulator::unlock_truth): landscape unlocks must be
// rejected as LANDSCAPE, anomalies as FIELD_MAGNITUDE, head turns as
// HEAD_MOVEMENT, and normal unlocks accepted — also while walking (head bob)
// and with the radio streaming (policy "flag"). The glance detector, which
// never sees the unlock events, must find the same interactions (except
// landscape ones, which it does not take for a glance) and get the same
// verdicts. Lockstep: the host clock is each message's publication time, as
// in `earmag replay` lockstep mode.
#include "glance_events_stage.h"
#include "reference_checks_stage.h"
#include "sim/simulator.h"
#include "unlock_events_stage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

namespace earmag::reference_checks {
namespace {

struct Outcome {
  sim::UnlockTruth truth;
  std::vector<msg::CalibrationReference> refs;
  float phone_heading_deg = -1;
};

enum class Detector { kUnlock, kGlance };

struct SimRun {
  std::vector<Outcome> unlocks;
  std::vector<msg::CalibrationReference> unmatched;
  std::map<std::string, int> rejects;
  int candidates = 0;
};

// Where a candidate of this detector is centred relative to its unlock.
bool belongs(Detector d, int64_t candidate_ns, int64_t unlock_ns) {
  if (d == Detector::kUnlock) return std::llabs(candidate_ns - unlock_ns) < 1'000'000;
  // The first still 0.5 s after the unlock: centred 0.25 s after it, a state or two later at most.
  return candidate_ns >= unlock_ns && candidate_ns - unlock_ns < 500'000'000;
}

SimRun simulate(const std::string& preset, uint64_t seed, double duration_s, RadioPolicy policy,
                Detector which = Detector::kUnlock) {
  SimRun run;
  auto scenario = sim::preset(preset);
  EXPECT_TRUE(scenario) << preset;
  sim::SimOptions so;
  so.seed = seed;
  so.duration_s = duration_s;
  auto simulator = sim::Simulator::create(*scenario, so);
  EXPECT_TRUE(simulator);
  for (const auto& t : simulator->unlock_truth()) run.unlocks.push_back({t, {}, -1});

  auto count = [&run](const char* r) { ++run.rejects[r]; };
  unlock_events::UnlockStage detector(unlock_events::StageOptions{}, count);
  glance_events::GlanceStage glance(glance_events::StageOptions{}, count);
  StageOptions o;
  o.radio_policy = policy;
  ReferenceChecksStage checks(o, *FieldReference::create(so.latitude_deg, so.longitude_deg, so.altitude_km, 0.0),
                              count);
  std::vector<msg::CalibrationReference> refs;
  auto take = [&](std::vector<msg::CalibrationReference> rs) { refs.insert(refs.end(), rs.begin(), rs.end()); };
  auto candidates = [&](const std::vector<msg::AlignmentCandidate>& cs, int64_t now) {
    for (const auto& c : cs) {
      ++run.candidates;
      for (auto& u : run.unlocks)
        if (belongs(which, c.sample_time_ns(), u.truth.time_ns)) u.phone_heading_deg = c.phone_heading_deg();
      take(checks.on_candidate(c, now));
    }
  };

  sim::OutMessage m;
  int64_t next_tick = 0;
  while (simulator->next(&m)) {
    const int64_t now = m.log_time_ns;
    if (now >= next_tick) {
      if (which == Detector::kUnlock) candidates(detector.tick(now), now);
      take(checks.tick(now));
      next_tick = now + 20'000'000;
    }
    if (m.topic == "phone/state") {
      msg::PhoneState s;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), s));
      candidates(which == Detector::kUnlock ? detector.on_state(s, now) : glance.on_state(s, now), now);
    } else if (m.topic == "phone/event") {
      msg::PhoneEvent e;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), e));
      if (which == Detector::kUnlock) {
        candidates(detector.on_event(e, now), now);
      } else {
        glance.on_event(e, now);
      }
    } else if (m.topic == "raw/mag") {
      msg::MagBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b));
      take(checks.on_mag(b, now));
    } else if (m.topic == "raw/imu") {
      msg::ImuBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b));
      take(checks.on_imu(b, now));
    }
  }
  for (const auto& r : refs) {
    bool matched = false;
    for (auto& u : run.unlocks) {
      if (u.truth.user_id == r.user_id().to_string() && belongs(which, r.sample_time_ns(), u.truth.time_ns)) {
        u.refs.push_back(r);
        matched = true;
      }
    }
    if (!matched) run.unmatched.push_back(r);
  }
  return run;
}

msg::RejectReason expected(sim::UnlockKind k) {
  switch (k) {
    case sim::UnlockKind::kNormal: return msg::REJECT_NONE;
    case sim::UnlockKind::kLandscape: return msg::REJECT_LANDSCAPE;
    case sim::UnlockKind::kAnomaly: return msg::REJECT_FIELD_MAGNITUDE;
    case sim::UnlockKind::kHeadTurn: return msg::REJECT_HEAD_MOVEMENT;
  }
  return msg::REJECT_OTHER;
}

const char* kind_name(sim::UnlockKind k) {
  switch (k) {
    case sim::UnlockKind::kNormal: return "normal";
    case sim::UnlockKind::kLandscape: return "landscape";
    case sim::UnlockKind::kAnomaly: return "anomaly";
    case sim::UnlockKind::kHeadTurn: return "head turn";
  }
  return "?";
}

double heading_error(double a, double b) {
  double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
  return std::abs(d);
}

// Every unlock gets one reference per bud; each verdict is the truth's, except
// that a bud in its charging case (no data) is STALE whatever the unlock was.
void expect_verdicts_match_truth(const SimRun& run, int* stale_out = nullptr, Detector which = Detector::kUnlock) {
  std::map<std::string, int> by_kind;
  int stale = 0;
  for (const Outcome& u : run.unlocks) {
    SCOPED_TRACE(std::string(kind_name(u.truth.kind)) + " unlock at " + std::to_string(u.truth.time_ns));
    ++by_kind[kind_name(u.truth.kind)];
    if (which == Detector::kGlance && u.truth.kind == sim::UnlockKind::kLandscape) {
      // A phone held sideways is not a glance: no candidate, so no references.
      EXPECT_TRUE(u.refs.empty());
      continue;
    }
    ASSERT_EQ(u.refs.size(), 2u) << "one reference per bud";
    EXPECT_NE(u.refs[0].device_id(), u.refs[1].device_id());
    for (const auto& r : u.refs) {
      if (r.reason() == msg::REJECT_STALE) {
        ++stale;
        continue;
      }
      EXPECT_EQ(r.reason(), expected(u.truth.kind)) << r.device_id().to_string() << ": " << r.detail().to_string();
      EXPECT_EQ(r.accepted(), u.truth.kind == sim::UnlockKind::kNormal);
    }
    // The candidate's phone heading is where the phone pointed (landscape: 90 deg off by design).
    if (u.truth.kind == sim::UnlockKind::kNormal || u.truth.kind == sim::UnlockKind::kHeadTurn) {
      EXPECT_LT(heading_error(u.phone_heading_deg, u.truth.facing_heading_deg), 2.0);
    }
  }
  EXPECT_TRUE(run.unmatched.empty()) << run.unmatched.size() << " references for no unlock";
  if (stale_out != nullptr) *stale_out = stale;
  for (const auto& [kind, n] : by_kind) std::printf("  %-10s %d unlocks\n", kind.c_str(), n);
  std::printf("  stale %d, candidates %d\n", stale, run.candidates);
}

TEST(SimulatedSessions, AdversarialVerdictsMatchTheTruth) {
  // 15 % each of landscape, anomaly and head-turn unlocks; walking through
  // unlocks, music on and off, packet loss, both buds in the case for 20 s.
  for (uint64_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const SimRun run = simulate("adversarial", seed, 300.0, RadioPolicy::kFlag);
    int by_kind[4] = {0, 0, 0, 0};
    for (const auto& u : run.unlocks) ++by_kind[static_cast<int>(u.truth.kind)];
    ASSERT_GT(run.unlocks.size(), 8u);
    ASSERT_GT(by_kind[1] + by_kind[2] + by_kind[3], 0) << "the preset has bad unlocks to catch";
    int stale = 0;
    expect_verdicts_match_truth(run, &stale);
    EXPECT_LE(stale, 4) << "only while the buds are in their case";
  }
}

TEST(SimulatedSessions, GlanceDetectorFindsTheSameMomentsWithoutEvents) {
  for (uint64_t seed : {1u, 2u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const SimRun run = simulate("adversarial", seed, 300.0, RadioPolicy::kFlag, Detector::kGlance);
    int landscape = 0;
    for (const auto& u : run.unlocks) landscape += u.truth.kind == sim::UnlockKind::kLandscape ? 1 : 0;
    expect_verdicts_match_truth(run, nullptr, Detector::kGlance);
    EXPECT_EQ(run.candidates, static_cast<int>(run.unlocks.size()) - landscape)
        << "one candidate per non-landscape interaction, none elsewhere";
  }
  const SimRun walk = simulate("wild-outdoor", 4, 300.0, RadioPolicy::kFlag, Detector::kGlance);
  expect_verdicts_match_truth(walk, nullptr, Detector::kGlance);
  EXPECT_EQ(walk.candidates, static_cast<int>(walk.unlocks.size()));
}

TEST(SimulatedSessions, WalkingOutdoorsWithMusic) {
  // Walking head bob through unlocks and long music sessions: every unlock is
  // normal and must be accepted under "flag", the radio ones flagged.
  const SimRun run = simulate("wild-outdoor", 4, 300.0, RadioPolicy::kFlag);
  ASSERT_GT(run.unlocks.size(), 5u);
  expect_verdicts_match_truth(run);
  int flagged = 0;
  for (const auto& u : run.unlocks)
    for (const auto& r : u.refs) flagged += r.radio_active() ? 1 : 0;
  EXPECT_GT(flagged, 0) << "music plays during some unlocks";

  // Under "reject" exactly the flagged ones become REJECT_RADIO_ACTIVE.
  const SimRun strict = simulate("wild-outdoor", 4, 300.0, RadioPolicy::kReject);
  int radio_rejects = 0;
  for (const auto& u : strict.unlocks)
    for (const auto& r : u.refs) radio_rejects += r.reason() == msg::REJECT_RADIO_ACTIVE ? 1 : 0;
  EXPECT_EQ(radio_rejects, flagged);
}

TEST(SimulatedSessions, CleanInputRejectsNothing) {
  const SimRun run = simulate("static", 5, 200.0, RadioPolicy::kReject);
  ASSERT_GT(run.unlocks.size(), 5u);
  expect_verdicts_match_truth(run);
  for (const auto& [reason, n] : run.rejects) ADD_FAILURE() << reason << " x" << n << " on clean simulated input";
}

}  // namespace
}  // namespace earmag::reference_checks
