// Issue 5's acceptance on real data: BROAD trials imported by the protocol,
// through deploy/broad.yaml in lockstep, scored by `earmag eval`'s metrics.
//  - trials 14 and 10 with --gt-tilt: RMSE after 5 references within 1.15x
//    of the oracle's (trial 10 with --every 5: its box moves without a still
//    0.5 s from 33 s to 155 s, so at the default 15 s only 6 unlocks come
//    and no scored sample follows the 5th; that fact is asserted too);
//  - trial 32 (a magnet attached for part of the run): silent error < 2 %;
//  - trial 14 again with another offset, the soft-iron scale and another
//    seed: nothing here may be tuned to the protocol's default offset.
// The trials are not part of the repository (CC BY 4.0, 10-60 MB each):
// skipped, saying so, without ../shared/data/broad or $EARMAG_BROAD_DIR. The
// project's own fixture (tests/fixtures/broad/) is too short for these.
#include "broad/import.h"
#include "support/recorded_messages.h"
#include "broad/trial_csv.h"
#include "config/host_config.h"
#include "earmag/messages.hpp"
#include "mcap/mcap_reader.h"
#include "eval/recording_metrics.h"
#include "replay/lockstep_replay.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>

namespace earmag {
namespace {

std::string broad_dir() {
  const char* env = std::getenv("EARMAG_BROAD_DIR");
  return env != nullptr ? env : test::source_dir() + "/../shared/data/broad";
}

struct Case {
  const char* name;
  const char* file;
  broad::ImportOptions options;
};

broad::ImportOptions gt_tilt(double every_s = 15.0) {
  broad::ImportOptions o;
  o.gt_tilt = true;
  o.every_s = every_s;
  return o;
}

// Imports, replays through deploy/broad.yaml and evaluates; nullopt (with a
// skip) when the trial is absent.
// When the device's last DROPPED calibration was published (log time), if any.
std::optional<int64_t> last_drop(const std::string& out, const std::string& device) {
  auto r = mcap::Reader::open(out);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  if (!r) return std::nullopt;
  std::optional<int64_t> when;
  for (const auto& m : earmag::testing::recorded_messages_by_log_time(*r).views) {
    if (r->channels().at(m.channel_id).topic != "calibration") continue;
    msg::Calibration c;
    EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, c));
    if (c.device_id().to_string() == device && c.state() == msg::CALIBRATION_DROPPED)
      when = static_cast<int64_t>(m.log_time);
  }
  return when;
}

std::optional<eval::RecordingMetrics> run_case(const Case& c, const test::TempDir& dir, bool traces = false) {
  const std::string path = broad_dir() + "/" + c.file;
  if (!std::ifstream(path)) return std::nullopt;
  auto trial = broad::read_trial_csv(path);
  EXPECT_TRUE(trial) << (trial ? "" : trial.error().message);
  if (!trial) return std::nullopt;
  const std::string in = dir.path() + "/" + c.name + ".mcap", out = dir.path() + "/" + c.name + "-out.mcap";
  auto imported = broad::import_trial(*trial, c.options, in);
  EXPECT_TRUE(imported) << (imported ? "" : imported.error().message);
  auto cfg = config::load_host_config(test::source_dir() + "/deploy/broad.yaml");
  EXPECT_TRUE(cfg) << (cfg ? "" : cfg.error().message);
  replay::LockstepOptions lo;
  lo.input = in;
  lo.output = out;
  auto lr = replay::run_lockstep(*cfg, lo, nullptr);
  EXPECT_TRUE(lr) << (lr ? "" : lr.error().message);
  eval::EvalOptions eo;
  eo.keep_traces = traces;
  auto m = eval::evaluate_file(out, eo);
  EXPECT_TRUE(m) << (m ? "" : m.error().message);
  if (!m) return std::nullopt;
  return std::move(*m);
}

void expect_after5_near_oracle(const Case& c) {
  test::TempDir dir;
  const auto m = run_case(c, dir);
  if (!m) GTEST_SKIP() << c.file << " is absent (set EARMAG_BROAD_DIR to the BROAD CSVs)";
  const auto& d = m->devices.at("u0/left");
  ASSERT_TRUE(d.calibrated()) << c.name;
  ASSERT_TRUE(d.after_k_rmse_deg.at(5).has_value()) << c.name << ": fewer than 5 references";
  // The oracle on the same samples: after the 5th reference.
  ASSERT_TRUE(d.after_k_oracle_rmse_deg.at(5).has_value()) << c.name;
  const double after5 = *d.after_k_rmse_deg.at(5), oracle = *d.after_k_oracle_rmse_deg.at(5);
  std::printf("%s: after-5 RMSE %.2f deg, oracle %.2f deg, ratio %.2f, silent %.2f %%\n", c.name, after5, oracle,
              after5 / oracle, 100 * d.errors.silent_error_fraction.value_or(0));
  EXPECT_LE(after5, 1.15 * oracle) << c.name;
  EXPECT_LT(d.errors.silent_error_fraction.value_or(1.0), 0.02) << c.name;
}

TEST(BroadAcceptance, Trial14GtTiltAfterFiveReferencesNearTheOracle) {
  expect_after5_near_oracle({"trial14-gt-tilt", "14_undisturbed_slow_translation_with_breaks_B.csv", gt_tilt()});
}

TEST(BroadAcceptance, Trial14WithAnotherOffsetScaleAndSeed) {
  broad::ImportOptions o = gt_tilt();
  o.offset_ut = Eigen::Vector3d(-31.0, 9.0, 27.0);
  o.scale = broad::soft_scale();
  o.seed = 7;
  expect_after5_near_oracle({"trial14-other", "14_undisturbed_slow_translation_with_breaks_B.csv", o});
}

TEST(BroadAcceptance, Trial10GtTiltAfterFiveReferencesNearTheOracle) {
  const Case dense{"trial10-gt-tilt-every5", "10_undisturbed_slow_translation_A.csv", gt_tilt(5.0)};
  expect_after5_near_oracle(dense);
  // At the default spacing: no scored sample after the 5th reference.
  test::TempDir dir;
  const auto m = run_case({"trial10-gt-tilt", "10_undisturbed_slow_translation_A.csv", gt_tilt()}, dir);
  if (!m) GTEST_SKIP();
  const auto& d = m->devices.at("u0/left");
  ASSERT_TRUE(d.calibrated());
  EXPECT_FALSE(d.after_k_rmse_deg.at(5).has_value()) << "the trial's facts changed: update the note above";
  ASSERT_TRUE(d.references.count("accepted"));
  EXPECT_EQ(d.references.at("accepted"), 6u) << "six unlocks, all in the rests";
}

// The share of counted samples marked valid, from the first valid one after t_ns on.
double valid_once_valid_after(const eval::EntityMetrics& e, int64_t t_ns) {
  uint64_t n = 0, valid = 0;
  bool started = false;
  for (const auto& p : e.trace.estimates) {
    if (!p.counted || p.t_ns <= t_ns) continue;
    started = started || p.valid;
    if (!started) continue;
    ++n;
    valid += p.valid ? 1 : 0;
  }
  return n == 0 ? 0.0 : static_cast<double>(valid) / static_cast<double>(n);
}

TEST(BroadAcceptance, Trial32MagnetAttachedSilentErrorBelowTwoPercent) {
  test::TempDir dir;
  const auto m = run_case({"trial32", "32_disturbed_attached_magnet_1cm.csv", broad::ImportOptions{}}, dir, true);
  if (!m) GTEST_SKIP() << "32_disturbed_attached_magnet_1cm.csv is absent (set EARMAG_BROAD_DIR)";
  const eval::EntityMetrics& e = m->devices.at("u0/left");
  ASSERT_TRUE(e.calibrated());
  ASSERT_TRUE(e.errors.silent_error_fraction.has_value());
  // Counted from the first valid heading (the first unlock): the calibration
  // dropped when the magnet came stays dropped while the box moves without a
  // still moment for an unlock (about 38-122 s), by design, so the valid
  // share of the whole run is low. Once the pipeline gives headings again,
  // they must stay valid: silent because valid, not because invalid.
  const auto dropped = last_drop(dir.path() + "/trial32-out.mcap", "u0/left");
  ASSERT_TRUE(dropped.has_value()) << "the magnet must be seen";
  const double valid = valid_once_valid_after(e, *dropped);
  std::printf("trial 32 u0/left: silent %.2f %% of %llu, valid %.0f %%, valid once valid again after the drop %.0f %%\n",
              100 * *e.errors.silent_error_fraction, static_cast<unsigned long long>(e.errors.samples),
              100 * e.errors.valid_fraction.value_or(0), 100 * valid);
  EXPECT_LT(*e.errors.silent_error_fraction, 0.02);
  EXPECT_GT(valid, 0.5) << "silent because valid, not because invalid";
  const eval::EntityMetrics& f = m->fused.at("u0");
  ASSERT_TRUE(f.errors.silent_error_fraction.has_value());
  EXPECT_LT(*f.errors.silent_error_fraction, 0.02);
}

}  // namespace
}  // namespace earmag
