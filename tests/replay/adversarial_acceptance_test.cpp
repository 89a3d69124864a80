// Issue 4's acceptance on `adversarial`, through the whole chain of
// deploy/gateway.yaml in lockstep (the plugins a gateway loads, fed a
// simulated recording in timestamp order), judged against the simulator's
// answer key and the recording's ground truth:
//  - every landscape, anomaly and head-turn unlock is rejected, for each bud,
//    with its reason (LANDSCAPE, FIELD_MAGNITUDE, HEAD_MOVEMENT);
//  - every offset jump that matters (a bud back from its case re-magnetised,
//    a magnet at the ear) finds the bud's health INVALID within 10 s of
//    simulated time, whenever a heading would be more than 10° off;
//  - no heading is valid while its error exceeds 10° for more than 1 % of
//    the counted samples, per bud and fused (`earmag eval`'s silent error).
// Six seeds over 1200 s, so that on most of them a calibration is in force
// when the drift events come (at 35 %, 55 % and 75 % of the run; asserted).
// Issue 14's on `bad-first-unlock` (the first unlock a mild anomaly the data
// checks let through), six seeds over 600 s: the first valid heading comes
// with the first accepted reference, and the bad one costs no silent error
// beyond 1 % before the second reference or the gyro check catches it.
#include "config/host_config.h"
#include "support/recorded_headings.h"
#include "support/recorded_messages.h"
#include "earmag/messages.hpp"
#include "eval/recording_metrics.h"
#include "mcap/mcap_reader.h"
#include "replay/lockstep_replay.h"
#include "sim/simulator.h"
#include "support/gateway_lockstep.h"
#include "support/sim_recording.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

namespace earmag {
namespace {

constexpr double kDurationS = 1200;
constexpr int64_t kSec = 1'000'000'000LL;

struct TruthPoint {
  int64_t t_ns;
  double heading_deg;
  Eigen::Vector3d offset_ut;
};

struct ChainRun {
  std::vector<sim::UnlockTruth> unlocks;
  std::map<std::string, std::vector<msg::CalibrationReference>> refs;                  // per device
  std::map<std::string, std::vector<std::pair<int64_t, msg::HealthState>>> health;      // per device, in order
  std::map<std::string, std::vector<TruthPoint>> truth;                                // per bud
  std::map<std::string, std::vector<std::pair<int64_t, double>>> heading;              // per bud: (t, deg), valid or not
  std::map<std::string, std::vector<std::pair<int64_t, double>>> mag_heading;          // the same, the magnetometer's own
  std::map<std::string, int64_t> first_commit_ns;  // per bud
  eval::RecordingMetrics metrics;
};

ChainRun run_chain(uint64_t seed, const test::TempDir& dir, const std::string& preset = "adversarial",
                   double duration_s = kDurationS) {
  ChainRun out;
  auto scenario = sim::preset(preset);
  EXPECT_TRUE(scenario.ok());
  sim::SimOptions so;
  so.seed = seed;
  so.duration_s = duration_s;
  auto simulator = sim::Simulator::create(*scenario, so);
  EXPECT_TRUE(simulator);
  out.unlocks = simulator->unlock_truth();
  const std::string in = dir.path() + "/" + preset + "-" + std::to_string(seed) + ".mcap";
  const std::string result = dir.path() + "/" + preset + "-" + std::to_string(seed) + "-out.mcap";
  const Status st = test::write_simulation(in, preset, so);
  EXPECT_TRUE(st) << st.message();
  const Status replayed = test::run_gateway_lockstep(in, result);
  EXPECT_TRUE(replayed) << replayed.message();

  auto r = mcap::Reader::open(result);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  if (!r) return out;
  for (const auto& m : earmag::testing::recorded_messages_by_log_time(*r).views) {
    const std::string& topic = r->channels().at(m.channel_id).topic;
    if (topic == "calibration/reference") {
      msg::CalibrationReference ref;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, ref));
      out.refs[ref.device_id().to_string()].push_back(ref);
    } else if (topic == "calibration/health") {
      msg::CalibrationHealth h;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, h));
      out.health[h.device_id().to_string()].emplace_back(static_cast<int64_t>(m.log_time), h.state());
    } else if (topic == "calibration") {
      msg::Calibration c;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, c));
      if (c.state() == msg::CALIBRATION_COMMITTED && !out.first_commit_ns.count(c.device_id().to_string()))
        out.first_commit_ns[c.device_id().to_string()] = c.sample_time_ns();
    } else if (topic == "truth") {
      msg::GroundTruth g;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, g));
      const std::string id = g.entity_id().to_string();
      if (id.find("/left") != std::string::npos || id.find("/right") != std::string::npos)
        out.truth[id].push_back({g.sample_time_ns(), g.heading_deg(),
                                 Eigen::Vector3d(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut())});
    } else if (topic == "heading") {
      for (const msg::Heading& h : earmag::testing::recorded_headings(m)) {
        // Headings computed with a calibration that follow the head (not those
        // without gravity or at a vertical x axis, whose value means nothing).
        const auto why = h.invalid_reason();
        const bool follows = why == msg::HEADING_OK || why == msg::HEADING_HEALTH_INVALID ||
                             why == msg::HEADING_CALIBRATION_PROVISIONAL || why == msg::HEADING_FIELD_ANOMALY ||
                             why == msg::HEADING_CALIBRATION_DROPPED;
        if (h.calibration_version() > 0 && follows) {
          out.heading[h.device_id().to_string()].emplace_back(h.sample_time_ns(), h.heading_deg());
          out.mag_heading[h.device_id().to_string()].emplace_back(h.sample_time_ns(), h.mag_heading_deg());
        }
      }
    }
  }
  auto metrics = eval::evaluate_file(result, eval::EvalOptions{});
  EXPECT_TRUE(metrics) << (metrics ? "" : metrics.error().message);
  if (metrics) out.metrics = std::move(*metrics);
  return out;
}

const std::vector<uint64_t> kSeeds = {1, 2, 3, 4, 5, 6};

// The chain run once per suite on every seed of a preset.
template <const char* kPreset, int kSeconds>
class ChainRuns : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    for (uint64_t seed : kSeeds) runs_[seed] = run_chain(seed, *dir_, kPreset, kSeconds);
  }
  static void TearDownTestSuite() {
    runs_.clear();
    delete dir_;
  }
  static inline test::TempDir* dir_ = nullptr;
  static inline std::map<uint64_t, ChainRun> runs_;
};

constexpr char kAdversarialPreset[] = "adversarial";
constexpr char kBadFirstUnlockPreset[] = "bad-first-unlock";
class Adversarial : public ChainRuns<kAdversarialPreset, static_cast<int>(kDurationS)> {};

TEST_F(Adversarial, EveryBadUnlockIsRejectedWithItsReason) {
  int bad = 0, stale = 0;
  for (const auto& [seed, r] : runs_) {
    for (const auto& u : r.unlocks) {
      if (u.kind == sim::UnlockKind::kNormal) continue;
      const msg::RejectReason want = u.kind == sim::UnlockKind::kLandscape ? msg::REJECT_LANDSCAPE
                                     : u.kind == sim::UnlockKind::kAnomaly ? msg::REJECT_FIELD_MAGNITUDE
                                                                            : msg::REJECT_HEAD_MOVEMENT;
      for (const char* side : {"/left", "/right"}) {
        const std::string dev = u.user_id + side;
        const msg::CalibrationReference* found = nullptr;
        for (const auto& ref : r.refs.at(dev))
          if (std::llabs(ref.sample_time_ns() - u.time_ns) < kSec / 2) found = &ref;
        ++bad;
        ASSERT_NE(found, nullptr) << "seed " << seed << " " << dev << ": no reference for the bad unlock at "
                                  << (u.time_ns - r.unlocks.front().time_ns) / kSec << " s";
        EXPECT_FALSE(found->accepted()) << "seed " << seed << " " << dev;
        // A bud in its case has no data at all: that, not the unlock, is then the reason.
        if (found->reason() == msg::REJECT_STALE) {
          ++stale;
          continue;
        }
        EXPECT_EQ(found->reason(), want) << "seed " << seed << " " << dev << ": " << found->detail().to_string();
      }
    }
  }
  EXPECT_GE(bad, 30) << "the preset must produce bad unlocks to reject";
  EXPECT_LE(stale * 10, bad) << "most bad unlocks must meet a bud with data";
  std::printf("bad unlock references checked: %d (%d with the bud in its case)\n", bad, stale);
}

// The state of a device's health at time t (VALID before any verdict).
msg::HealthState state_at(const std::vector<std::pair<int64_t, msg::HealthState>>& h, int64_t t) {
  msg::HealthState s = msg::HEALTH_VALID;
  for (const auto& [when, state] : h) {
    if (when > t) break;
    s = state;
  }
  return s;
}

double wrap180(double d) { return std::remainder(d, 360.0); }

TEST_F(Adversarial, EveryHarmfulOffsetJumpIsInvalidWithinTenSeconds) {
  int harmful = 0;
  for (const auto& [seed, r] : runs_) {
    for (const auto& [dev, truth] : r.truth) {
      for (size_t i = 1; i < truth.size(); ++i) {
        // A jump: the true offset moves by more than 5 uT from one truth sample to the next (50 ms).
        if ((truth[i].offset_ut - truth[i - 1].offset_ut).norm() < 5.0) continue;
        const int64_t t0 = truth[i].t_ns;
        // Harmful: the bud's magnetometer heading more than 10 deg off within
        // 10 s after it. (The published heading of the orientation filter may
        // coast through the jump on the gyro, for a bounded time: the monitor
        // must see the jump all the same.)
        bool harms = false;
        size_t k = i;
        for (const auto& [t, deg] : r.mag_heading.count(dev) ? r.mag_heading.at(dev) : std::vector<std::pair<int64_t, double>>{}) {
          // The simulated magnetometer lags its stamps by up to 20 ms
          // (buds.mag_latency_ms): a sample stamped in the first 50 ms after
          // the jump may have measured the field before it.
          if (t < t0 + kSec / 20 || t > t0 + 10 * kSec) continue;
          while (k + 1 < truth.size() && truth[k + 1].t_ns <= t) ++k;
          if (std::abs(wrap180(deg - truth[k].heading_deg)) > 10) {
            harms = true;
            break;
          }
        }
        if (!harms) continue;
        ++harmful;
        // INVALID already, or an INVALID verdict within 10 s (the fitter then
        // drops the calibration, whose new version starts VALID again while
        // its headings are invalid for want of offsets).
        const auto& h = r.health.count(dev) ? r.health.at(dev) : std::vector<std::pair<int64_t, msg::HealthState>>{};
        bool invalid = state_at(h, t0) == msg::HEALTH_INVALID;
        for (const auto& [when, state] : h)
          invalid = invalid || (when >= t0 && when <= t0 + 10 * kSec && state == msg::HEALTH_INVALID);
        EXPECT_TRUE(invalid) << "seed " << seed << " " << dev << ": jump at "
                             << (t0 - truth.front().t_ns) / 1e9 << " s not INVALID within 10 s";
      }
    }
  }
  EXPECT_GE(harmful, static_cast<int>(2 * runs_.size())) << "the jumps must matter for the test to test something";
  std::printf("harmful offset jumps checked: %d\n", harmful);
}

TEST_F(Adversarial, SilentErrorBelowOnePercentPerBudAndFused) {
  size_t calibrated_before_drift = 0;
  for (const auto& [seed, r] : runs_) {
    ASSERT_FALSE(r.metrics.devices.empty()) << "seed " << seed;
    int calibrated = 0;
    for (const auto* group : {&r.metrics.devices, &r.metrics.fused}) {
      for (const auto& [id, m] : *group) {
        if (!m.calibrated()) continue;
        ++calibrated;
        ASSERT_TRUE(m.errors.silent_error_fraction.has_value()) << id;
        EXPECT_LT(*m.errors.silent_error_fraction, 0.01)
            << "seed " << seed << " " << id << ": valid and > 10 deg off for "
            << 100 * *m.errors.silent_error_fraction << " % of " << m.errors.samples;
      }
    }
    EXPECT_GE(calibrated, 2) << "seed " << seed << ": a chain that never calibrates has no silent error to show";
    // A calibration in force before the first drift event (35 % of the run), on some bud.
    for (const auto& [id, t] : r.first_commit_ns)
      if (t < r.truth.begin()->second.front().t_ns + static_cast<int64_t>(0.35 * kDurationS * 1e9)) {
        ++calibrated_before_drift;
        break;
      }
  }
  // The drift events must meet calibrations on most seeds for this to test the drift monitor.
  EXPECT_GE(2 * calibrated_before_drift, runs_.size()) << calibrated_before_drift << " of " << runs_.size();
  std::printf("seeds with a calibration before the first drift event: %zu of %zu\n", calibrated_before_drift,
              runs_.size());
}

class BadFirstUnlock : public ChainRuns<kBadFirstUnlockPreset, 600> {};

TEST_F(BadFirstUnlock, TheBadFirstReferenceIsAcceptedYetCostsNoSilentError) {
  int fooled = 0;
  for (const auto& [seed, r] : runs_) {
    ASSERT_FALSE(r.unlocks.empty());
    ASSERT_EQ(r.unlocks.front().kind, sim::UnlockKind::kAnomaly) << "seed " << seed;
    for (const auto& [dev, refs] : r.refs) {
      // The checks let the mild anomaly through: the bud's first reference is the bad one.
      const msg::CalibrationReference* first = nullptr;
      for (const auto& ref : refs)
        if (ref.accepted()) {
          first = &ref;
          break;
        }
      ASSERT_NE(first, nullptr) << "seed " << seed << " " << dev;
      if (std::llabs(first->sample_time_ns() - r.unlocks.front().time_ns) < kSec / 2) ++fooled;
      // And from it on the bud has a valid heading.
      const auto& m = r.metrics.devices.at(dev);
      ASSERT_TRUE(m.refs_to_first_valid.has_value()) << "seed " << seed << " " << dev;
      EXPECT_EQ(*m.refs_to_first_valid, 1u) << "seed " << seed << " " << dev;
    }
    for (const auto* group : {&r.metrics.devices, &r.metrics.fused})
      for (const auto& [id, m] : *group) {
        ASSERT_TRUE(m.errors.silent_error_fraction.has_value()) << "seed " << seed << " " << id;
        EXPECT_LT(*m.errors.silent_error_fraction, 0.01)
            << "seed " << seed << " " << id << ": valid and > 10 deg off for "
            << 100 * *m.errors.silent_error_fraction << " % of " << m.errors.samples;
      }
  }
  EXPECT_GE(fooled, static_cast<int>(runs_.size())) << "the bad first unlock must pass the data checks";
  std::printf("buds whose first accepted reference was the bad unlock: %d\n", fooled);
}

}  // namespace
}  // namespace earmag
