// An imported trial through the pipeline's own detector and data checks
// (plugins/unlock_events, plugins/reference_checks), in lockstep on the
// recording's log times, as `earmag replay` lockstep and `earmag eval` run
// them: every good unlock becomes an accepted reference, every bad one is
// rejected for its own reason.
#include "broad/import.h"
#include "support/recorded_messages.h"
#include "broad_test_support.h"
#include "mcap/mcap_reader.h"
#include "reference_checks_stage.h"
#include "unlock_events_stage.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <map>

namespace earmag::broad {
namespace {

// The BROAD lab: TU Berlin (D. Laidig et al., Data 6(7), 2021).
constexpr double kBerlinLat = 52.51, kBerlinLon = 13.32;

struct Verdicts {
  std::map<int64_t, msg::CalibrationReference> by_time;  // reference sample time -> reference
  std::map<int64_t, msg::AlignmentCandidate> candidates;
  std::map<std::string, int> rejects;
};

Verdicts run_checks(const std::string& path, double field_tolerance) {
  Verdicts v;
  auto count = [&v](const char* r) { ++v.rejects[r]; };
  unlock_events::UnlockStage detector(unlock_events::StageOptions{}, count);
  reference_checks::StageOptions o;
  o.field_tolerance = field_tolerance;
  auto field = reference_checks::FieldReference::create(kBerlinLat, kBerlinLon, 0.0, 0.0);
  EXPECT_TRUE(field);
  reference_checks::ReferenceChecksStage checks(o, *field, count);
  auto take = [&](const std::vector<msg::CalibrationReference>& rs) {
    for (const auto& r : rs) {
      EXPECT_EQ(v.by_time.count(r.sample_time_ns()), 0u) << "one reference per unlock";
      v.by_time[r.sample_time_ns()] = r;
    }
  };
  auto candidates = [&](const std::vector<msg::AlignmentCandidate>& cs, int64_t now) {
    for (const auto& c : cs) {
      v.candidates[c.sample_time_ns()] = c;
      take(checks.on_candidate(c, now));
    }
  };
  auto r = mcap::Reader::open(path);
  EXPECT_TRUE(r);
  if (!r) return v;
  int64_t next_tick = 0;
  for (const mcap::MessageView& m : earmag::testing::recorded_messages_by_log_time(*r).views) {
    const auto now = static_cast<int64_t>(m.log_time);
    if (now >= next_tick) {
      candidates(detector.tick(now), now);
      take(checks.tick(now));
      next_tick = now + 20'000'000;
    }
    const std::string& topic = r->channels().at(m.channel_id).topic;
    if (topic == "phone/state") {
      msg::PhoneState s;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, s));
      candidates(detector.on_state(s, now), now);
    } else if (topic == "phone/event") {
      msg::PhoneEvent e;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, e));
      candidates(detector.on_event(e, now), now);
    } else if (topic == "raw/mag") {
      msg::MagBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, b));
      take(checks.on_mag(b, now));
    } else if (topic == "raw/imu") {
      msg::ImuBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, b));
      take(checks.on_imu(b, now));
    }
  }
  return v;
}

msg::RejectReason expected(UnlockKind k) {
  switch (k) {
    case UnlockKind::kGood: return msg::REJECT_NONE;
    case UnlockKind::kLandscape: return msg::REJECT_LANDSCAPE;
    case UnlockKind::kAnomaly: return msg::REJECT_FIELD_MAGNITUDE;
    case UnlockKind::kHeadTurn: return msg::REJECT_HEAD_MOVEMENT;
  }
  return msg::REJECT_OTHER;
}

// Checks every unlock's verdict; anomalies only when check_anomaly.
void expect_verdicts(const ImportSummary& s, const Verdicts& v, bool check_anomaly, int* anomalies_caught = nullptr) {
  ASSERT_EQ(v.candidates.size(), s.plan.unlocks.size()) << "one candidate per unlock";
  ASSERT_EQ(v.by_time.size(), s.plan.unlocks.size()) << "one reference per unlock (one bud)";
  int caught = 0;
  for (const Unlock& u : s.plan.unlocks) {
    const int64_t t = s.options.start_ns + u.t_ns;
    SCOPED_TRACE(std::string(kind_name(u.kind)) + " unlock at t_s " + std::to_string(u.t_ns * 1e-9));
    auto c = v.candidates.find(t);
    ASSERT_NE(c, v.candidates.end()) << "the candidate is centred on the unlock";
    EXPECT_EQ(c->second.window_start_ns(), s.options.start_ns + u.window_start_ns);
    EXPECT_EQ(c->second.window_end_ns(), s.options.start_ns + u.window_end_ns);
    EXPECT_EQ(c->second.phone_sample_count(), 11u);
    EXPECT_NEAR(std::remainder(c->second.phone_heading_deg() - u.phone_heading_deg, 360.0), 0.0, 1e-3);
    EXPECT_NEAR(c->second.phone_field_magnitude_ut(), u.phone_field_ut, 1e-3);
    EXPECT_LT(c->second.phone_heading_spread_deg(), 0.01);
    auto r = v.by_time.find(t);
    ASSERT_NE(r, v.by_time.end());
    EXPECT_EQ(r->second.device_id().to_string(), s.options.device_id());
    if (u.kind == UnlockKind::kAnomaly) caught += r->second.reason() == msg::REJECT_FIELD_MAGNITUDE ? 1 : 0;
    if (u.kind == UnlockKind::kAnomaly && !check_anomaly) continue;
    EXPECT_EQ(r->second.reason(), expected(u.kind)) << r->second.detail().to_string();
    EXPECT_EQ(r->second.accepted(), u.kind == UnlockKind::kGood) << r->second.detail().to_string();
  }
  if (anomalies_caught != nullptr) *anomalies_caught = caught;
}

ImportOptions adversarial(uint64_t seed) {
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = 2.5;
  o.bad_phone = 0.5;
  o.seed = seed;
  return o;
}

TEST(DataChecks, GoodUnlocksAreAcceptedAndBadOnesRejectedForTheirReason) {
  for (uint64_t seed : {3u, 4u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const auto im = testing::import_and_decode(testing::excerpt(), adversarial(seed), "checks.mcap");
    int n[4] = {0, 0, 0, 0};
    for (const Unlock& u : im.summary.plan.unlocks) ++n[static_cast<int>(u.kind)];
    ASSERT_GT(n[0], 0);
    ASSERT_GT(n[1] + n[3], 0);
    // At the data checks' default tolerance (25 % of WMM's 50.1 uT at
    // Berlin) the lab's 44 uT (-12 %) passes, and so does x1.4 of it
    // (62 uT, +24 %): the protocol's anomaly is caught only by a tighter
    // tolerance (docs/broad-import.md). Everything else must hold as is.
    const Verdicts def = run_checks(im.path, 0.25);
    int caught_default = 0;
    expect_verdicts(im.summary, def, false, &caught_default);
    std::printf("  seed %llu: %d good, %d landscape, %d anomaly (%d caught at 25 %%), %d head-turn\n",
                static_cast<unsigned long long>(seed), n[0], n[1], n[2], caught_default, n[3]);
    // With 20 %: the lab field still passes, every anomaly is caught.
    const Verdicts tight = run_checks(im.path, 0.20);
    expect_verdicts(im.summary, tight, true);
  }
}

TEST(DataChecks, CleanImportRejectsNothing) {
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = 2.5;
  const auto im = testing::import_and_decode(testing::excerpt(), o, "clean.mcap");
  ASSERT_GT(im.summary.plan.unlocks.size(), 3u);
  const Verdicts v = run_checks(im.path, 0.25);
  expect_verdicts(im.summary, v, true);
  for (const auto& [reason, n] : v.rejects) ADD_FAILURE() << reason << " x" << n << " on a clean import";
}

}  // namespace
}  // namespace earmag::broad
