// The metrics of the evaluation protocol on synthetic recordings whose right
// answer is known exactly: each test builds the recording message by message.
#include "eval/recording_metrics.h"

#include "eval/eval_test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

namespace earmag::eval {
namespace {

using testing::at;
using testing::SyntheticRecording;
using testing::temp_path;
using testing::times_80hz;

constexpr double kTol = 1e-3;  // headings travel as float32: ~1e-5 deg at 360

// The bud's true heading: a steady turn that crosses north at t = 3 s, so every
// error below is also a check of wrapping.
double ramp(double t) { return 300.0 + 20.0 * t; }

struct DeviceSpec {
  std::function<double(double)> error = [](double) { return 2.0; };
  std::function<bool(double)> valid = [](double) { return true; };
  std::function<bool(double)> unscored = [](double) { return false; };
  double commit_s = 4.0;
  double end_s = 20.0;
  // A pipeline marks headings valid before its commit only from a usable
  // provisional calibration; by default these are invalid, as they were.
  bool valid_before_commit = false;
};

// u0/left: truth at 20 Hz over [0, end], headings at 80 Hz over [0, end), one
// commit published 0.7 s after its sample time; written in time order, as a
// recorder would (so a prefix of the file is an earlier part of the run).
void write_device(SyntheticRecording& r, const DeviceSpec& s, const std::string& device = "u0/left") {
  int next_truth = 0;
  bool committed = false;
  for (double t : times_80hz(0.0, s.end_s + 0.05)) {
    for (; 0.05 * next_truth <= t + 1e-9 && 0.05 * next_truth <= s.end_s + 1e-9; ++next_truth) {
      const double tt = 0.05 * next_truth;
      r.truth(device, at(tt), testing::wrap360(ramp(tt)), s.unscored(tt));
    }
    if (!committed && t >= s.commit_s + 0.7 - 1e-9) {
      r.calibration(device, at(s.commit_s), msg::CALIBRATION_COMMITTED, 1, at(s.commit_s + 0.7));
      committed = true;
    }
    if (t < s.end_s - 1e-9)
      r.heading(device, at(t), ramp(t) + s.error(t), s.valid(t) && (s.valid_before_commit || t >= s.commit_s - 1e-9),
                msg::HEADING_CALIBRATION_DROPPED);
  }
  if (!committed) r.calibration(device, at(s.commit_s), msg::CALIBRATION_COMMITTED, 1, at(s.commit_s + 0.7));
}

RecordingMetrics evaluate_spec(const std::string& name, const DeviceSpec& s, EvalOptions o = {}) {
  SyntheticRecording r(temp_path(name));
  write_device(r, s);
  EXPECT_TRUE(r.close());
  auto m = evaluate_file(r.path(), o);
  EXPECT_TRUE(m.ok()) << (m ? "" : m.error().message);
  return m ? *m : RecordingMetrics{};
}

double rms(const std::vector<double>& v) {
  double sq = 0;
  for (double e : v) sq += e * e;
  return std::sqrt(sq / static_cast<double>(v.size()));
}

TEST(RecordingMetrics, ConstantErrorGivesExactStatisticsAfterTheFirstCommit) {
  DeviceSpec s;
  s.error = [](double t) { return t < 4.0 ? 50.0 : 2.0; };  // before the commit: not counted
  const RecordingMetrics m = evaluate_spec("constant.mcap", s);
  ASSERT_EQ(m.devices.count("u0/left"), 1u);
  const EntityMetrics& d = m.devices.at("u0/left");
  EXPECT_TRUE(d.calibrated());
  EXPECT_EQ(d.errors.samples, 16u * 80u);  // [4, 20) at 80 Hz
  EXPECT_EQ(d.errors.valid, 16u * 80u);
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.mean_abs_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.p95_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.max_deg, 2.0, kTol);
  EXPECT_DOUBLE_EQ(*d.errors.valid_fraction, 1.0);
  EXPECT_DOUBLE_EQ(*d.errors.silent_error_fraction, 0.0);
  EXPECT_NEAR(*d.first_commit_s, 4.0, 1e-9);
  EXPECT_EQ(*d.first_commit_ns, at(4.0));  // sample time, not the publication 0.7 s later
  EXPECT_TRUE(m.nothing_to_score().empty());
}

TEST(RecordingMetrics, NegativeErrorsCountByMagnitude) {
  DeviceSpec s;
  s.error = [](double) { return -2.0; };
  const EntityMetrics d = evaluate_spec("negative.mcap", s).devices.at("u0/left");
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.mean_abs_deg, 2.0, kTol);
}

TEST(RecordingMetrics, InvalidStretchCountsInValidFractionButNotInErrors) {
  DeviceSpec s;
  // Invalid before the commit too (no calibration yet): not counted at all.
  s.valid = [](double t) { return t >= 4.0 && !(t >= 8.0 && t < 10.0); };
  s.error = [](double t) { return t >= 8.0 && t < 10.0 ? 90.0 : 2.0; };  // wrong, and says so
  const EntityMetrics d = evaluate_spec("invalid.mcap", s).devices.at("u0/left");
  EXPECT_EQ(d.errors.samples, 1280u);
  EXPECT_EQ(d.errors.valid, 1280u - 160u);
  EXPECT_DOUBLE_EQ(*d.errors.valid_fraction, 1120.0 / 1280.0);
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.max_deg, 2.0, kTol);
  EXPECT_DOUBLE_EQ(*d.errors.silent_error_fraction, 0.0);
  EXPECT_EQ(d.invalid_reasons, (std::map<std::string, uint64_t>{{"HEADING_CALIBRATION_DROPPED", 160}}));
}

TEST(RecordingMetrics, SilentErrorsAreValidSamplesBeyondTenDegrees) {
  // Every 20th counted sample is 20 deg off while valid: 5 % silent.
  DeviceSpec s;
  s.error = [](double t) {
    const long i = std::lround((t - 4.0) / 0.0125);
    return t >= 4.0 && i % 20 == 0 ? 20.0 : 0.0;
  };
  const EntityMetrics d = evaluate_spec("silent.mcap", s).devices.at("u0/left");
  EXPECT_EQ(d.errors.samples, 1280u);
  EXPECT_NEAR(*d.errors.silent_error_fraction, 0.05, 1e-12);
  EXPECT_NEAR(*d.errors.rmse_deg, std::sqrt(20.0), kTol);  // sqrt(0.05 * 400)
  EXPECT_NEAR(*d.errors.mean_abs_deg, 1.0, kTol);
  EXPECT_NEAR(*d.errors.max_deg, 20.0, kTol);
  EXPECT_NEAR(*d.errors.p95_deg, 0.0, kTol);  // nearest rank: 95 % of samples are exact
}

TEST(RecordingMetrics, SilentMeansBeyondTenDegrees) {
  DeviceSpec s;
  s.error = [](double) { return 9.99; };
  EXPECT_DOUBLE_EQ(*evaluate_spec("nine.mcap", s).devices.at("u0/left").errors.silent_error_fraction, 0.0);
  s.error = [](double) { return 10.01; };
  EXPECT_DOUBLE_EQ(*evaluate_spec("ten.mcap", s).devices.at("u0/left").errors.silent_error_fraction, 1.0);
}

TEST(RecordingMetrics, UnscoredTruthExcludesEverySampleItBrackets) {
  // Truth samples at 5.00 .. 6.95 s are unscored: headings strictly between the
  // scored neighbours 4.95 and 7.00 do not count; they carry a 30 deg error.
  auto unscored = [](double t) { return t > 4.99 && t < 6.96; };
  DeviceSpec s;
  s.unscored = unscored;
  s.error = [](double t) { return t > 4.95 + 1e-9 && t < 7.0 - 1e-9 ? 30.0 : 2.0; };
  const EntityMetrics d = evaluate_spec("unscored.mcap", s).devices.at("u0/left");
  uint64_t excluded = 0;
  for (double t : times_80hz(4.0, 20.0)) excluded += t > 4.95 + 1e-9 && t < 7.0 - 1e-9;
  EXPECT_EQ(excluded, 163u);
  EXPECT_EQ(d.unscored, excluded);
  EXPECT_EQ(d.errors.samples, 1280u - excluded);
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
  EXPECT_NEAR(*d.errors.max_deg, 2.0, kTol);
}

TEST(RecordingMetrics, TruthIsNeverInterpolatedAcrossAGapOverTwoHundredMilliseconds) {
  SyntheticRecording r(temp_path("gap.mcap"));
  // Truth missing over (10.00, 10.30) (a 300 ms gap) and (12.00, 12.20) (exactly 200 ms).
  for (int i = 0; i <= 400; ++i) {
    const double t = 0.05 * i;
    if ((t > 10.01 && t < 10.29) || (t > 12.01 && t < 12.19)) continue;
    r.truth("u0/left", at(t), testing::wrap360(ramp(t)));
  }
  uint64_t in_long_gap = 0;
  for (double t : times_80hz(0.0, 20.0)) {
    const bool gap = t > 10.0 + 1e-9 && t < 10.3 - 1e-9;
    in_long_gap += gap && t >= 4.0;
    r.heading("u0/left", at(t), ramp(t) + (gap ? 45.0 : 2.0), t >= 4.0 - 1e-9);
  }
  r.calibration("u0/left", at(4.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  const EntityMetrics& d = m->devices.at("u0/left");
  EXPECT_EQ(in_long_gap, 23u);
  EXPECT_EQ(d.unmatched, in_long_gap);
  EXPECT_EQ(d.errors.samples, 1280u - in_long_gap);  // the 200 ms gap still interpolates
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
}

// References: accepted at 1..6 s, rejected in between; a provisional fit at 2 s,
// the first commit at 3 s (the time of the third reference). Errors: 8 deg up
// to 3 s, 4 deg up to 5 s, 1 deg after.
TEST(RecordingMetrics, RefsToFirstAndAfterK) {
  SyntheticRecording r(temp_path("refs.mcap"));
  testing::truth_track(r, "u0/left", 0.0, 20.0, ramp);
  auto error = [](double t) { return t <= 3.0 + 1e-9 ? 8.0 : t <= 5.0 + 1e-9 ? 4.0 : 1.0; };
  // Valid from the provisional calibration at 2 s: counted from then.
  for (double t : times_80hz(0.0, 20.0)) r.heading("u0/left", at(t), ramp(t) + error(t), t >= 2.0 - 1e-9);
  for (int i = 1; i <= 6; ++i) r.reference("u0/left", at(i), static_cast<uint64_t>(i), true);
  r.reference("u0/left", at(1.5), 11, false, msg::REJECT_LANDSCAPE);
  r.reference("u0/left", at(2.5), 12, false, msg::REJECT_LANDSCAPE);
  r.reference("u0/left", at(3.5), 13, false, msg::REJECT_HEAD_MOVEMENT);
  r.calibration("u0/left", at(2.0), msg::CALIBRATION_PROVISIONAL, 1);
  r.calibration("u0/left", at(3.0), msg::CALIBRATION_COMMITTED, 2, at(3.4));
  r.calibration("u0/left", at(6.0), msg::CALIBRATION_COMMITTED, 3);
  r.calibration("u0/right", at(1.0), msg::CALIBRATION_COMMITTED, 1);  // another device's commit
  ASSERT_TRUE(r.close());
  EvalOptions o;
  o.k = {2, 3, 5, 7};
  auto m = evaluate_file(r.path(), o);
  ASSERT_TRUE(m.ok());
  const EntityMetrics& d = m->devices.at("u0/left");
  EXPECT_EQ(*d.refs_to_first, 3u);
  EXPECT_NEAR(*d.first_commit_s, 3.0, 1e-9);
  EXPECT_EQ(*d.refs_to_first_valid, 2u);
  EXPECT_NEAR(*d.first_valid_s, 2.0, 1e-9);

  std::vector<double> counted, after2, after3;
  for (double t : times_80hz(0.0, 20.0)) {
    if (t >= 2.0 - 1e-9) counted.push_back(error(t));
    if (t > 2.0 + 1e-9) after2.push_back(error(t));
    if (t > 3.0 + 1e-9) after3.push_back(error(t));
  }
  EXPECT_EQ(d.errors.samples, counted.size());
  EXPECT_NEAR(*d.errors.rmse_deg, rms(counted), kTol);
  EXPECT_NEAR(*d.after_k_rmse_deg.at(2), rms(after2), kTol);
  EXPECT_NEAR(*d.after_k_rmse_deg.at(3), rms(after3), kTol);
  EXPECT_NEAR(*d.after_k_rmse_deg.at(5), 1.0, kTol);
  EXPECT_FALSE(d.after_k_rmse_deg.at(7).has_value());  // only 6 accepted
  EXPECT_GT(rms(after2), rms(after3));                  // the cases differ
  EXPECT_EQ(d.references, (std::map<std::string, uint64_t>{
                              {"accepted", 6}, {"REJECT_LANDSCAPE", 2}, {"REJECT_HEAD_MOVEMENT", 1}}));
}

// Fused: the user's first commit is its earliest bud's (right, 4 s); refs-to-first
// the least over buds; the k-th reference the k-th distinct accepted candidate.
TEST(RecordingMetrics, FusedCountsFromTheFirstBudCommitAndDistinctCandidates) {
  SyntheticRecording r(temp_path("fused.mcap"));
  auto head = [](double t) { return 100.0 + 10.0 * t; };
  testing::truth_track(r, "u0/head", 0.0, 20.0, head);
  testing::truth_track(r, "u0/left", 0.0, 20.0, [&](double t) { return head(t) + 10.0; });
  testing::truth_track(r, "u0/right", 0.0, 20.0, [&](double t) { return head(t) - 10.0; });
  auto error = [](double t) { return t <= 3.0 + 1e-9 ? 5.0 : t <= 5.0 + 1e-9 ? 3.0 : 1.0; };
  for (double t : times_80hz(0.0, 20.0)) r.fused("u0", at(t), head(t) + error(t), t >= 4.0 - 1e-9);
  // Left accepts candidates 1, 2, 3, 5, 6; right 2, 3, 4 (at the same times).
  for (int c : {1, 2, 3, 5, 6}) r.reference("u0/left", at(c), static_cast<uint64_t>(c), true);
  for (int c : {2, 3, 4}) r.reference("u0/right", at(c), static_cast<uint64_t>(c), true);
  r.reference("u0/right", at(1.0), 1, false, msg::REJECT_FIELD_MAGNITUDE);
  r.calibration("u0/left", at(6.0), msg::CALIBRATION_COMMITTED, 1);
  r.calibration("u0/right", at(4.0), msg::CALIBRATION_COMMITTED, 1);
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->fused.count("u0"), 1u);
  const EntityMetrics& f = m->fused.at("u0");
  EXPECT_EQ(*m->devices.at("u0/left").refs_to_first, 5u);
  EXPECT_EQ(*m->devices.at("u0/right").refs_to_first, 3u);
  EXPECT_EQ(*f.refs_to_first, 3u);
  EXPECT_NEAR(*f.first_commit_s, 4.0, 1e-9);
  EXPECT_EQ(f.references.at("accepted"), 6u);

  std::vector<double> counted, after3;
  for (double t : times_80hz(0.0, 20.0)) {
    if (t >= 4.0 - 1e-9) counted.push_back(error(t));
    if (t >= 4.0 - 1e-9) after3.push_back(error(t));  // after the 3rd distinct candidate (3 s, not 2 s), valid from 4 s
  }
  EXPECT_EQ(f.errors.samples, counted.size());
  EXPECT_NEAR(*f.errors.rmse_deg, rms(counted), kTol);
  EXPECT_NEAR(*f.after_k_rmse_deg.at(3), rms(after3), kTol);
  EXPECT_NEAR(*f.after_k_rmse_deg.at(5), 1.0, kTol);  // 5th distinct at 5 s (not 3 s)
}

TEST(RecordingMetrics, ValidHeadingsBeforeTheCommitCountFromTheFirstValidOne) {
  // A provisional calibration makes headings valid at 2 s, the commit comes
  // at 4 s: the provisional period is scored, its 30 deg errors included.
  SyntheticRecording r(temp_path("provisional.mcap"));
  DeviceSpec s;
  s.valid_before_commit = true;
  s.valid = [](double t) { return t >= 2.0; };
  s.error = [](double t) { return t < 4.0 ? 30.0 : 2.0; };
  r.reference("u0/left", at(1.5), 1, true);
  r.reference("u0/left", at(4.0), 2, true);
  write_device(r, s);
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  const EntityMetrics& d = m->devices.at("u0/left");
  EXPECT_TRUE(d.calibrated());
  EXPECT_EQ(d.errors.samples, 18u * 80u);  // [2, 20)
  EXPECT_NEAR(*d.first_valid_s, 2.0, 1e-6);
  EXPECT_NEAR(*d.first_commit_s, 4.0, 1e-6);
  EXPECT_EQ(*d.refs_to_first_valid, 1u);
  EXPECT_EQ(*d.refs_to_first, 2u);
  EXPECT_NEAR(*d.errors.silent_error_fraction, 2.0 / 18.0, kTol);  // [2, 4) valid and 30 deg off
  EXPECT_NEAR(*d.errors.rmse_deg, std::sqrt((2.0 * 900 + 16.0 * 4) / 18.0), kTol);
}

TEST(RecordingMetrics, NeverCalibratedDeviceHasNoMetrics) {
  SyntheticRecording r(temp_path("never.mcap"));
  write_device(r, DeviceSpec{});
  testing::truth_track(r, "u0/right", 0.0, 20.0, ramp);
  for (double t : times_80hz(0.0, 20.0)) r.heading("u0/right", at(t), ramp(t), false, msg::HEADING_CALIBRATION_PROVISIONAL);
  r.calibration("u0/right", at(5.0), msg::CALIBRATION_PROVISIONAL, 1);
  r.reference("u0/right", at(5.0), 1, true);
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  const EntityMetrics& d = m->devices.at("u0/right");
  EXPECT_FALSE(d.calibrated());
  EXPECT_EQ(d.estimates, 1600u);
  EXPECT_EQ(d.errors.samples, 0u);
  EXPECT_FALSE(d.errors.rmse_deg || d.errors.valid_fraction || d.refs_to_first || d.first_commit_s ||
               d.first_valid_s || d.refs_to_first_valid ||
               d.uncalibrated.rmse_deg || d.oracle.rmse_deg || d.after_k_rmse_deg.at(2));
  EXPECT_EQ(d.references.at("accepted"), 1u);
  EXPECT_TRUE(m->devices.at("u0/left").calibrated());
}

TEST(RecordingMetrics, LogTimeOrderDoesNotMatter) {
  DeviceSpec s;
  s.error = [](double t) { return 2.0 + std::sin(t); };
  SyntheticRecording ordered(temp_path("ordered.mcap"));
  write_device(ordered, s);
  ASSERT_TRUE(ordered.close());
  // Every message in a random file order, with log times unrelated to sample times.
  SyntheticRecording shuffled(temp_path("shuffled.mcap"));
  shuffled.scramble = true;
  shuffled.log_time = [](int64_t t) { return at(100.0) - (t - testing::kBase) % 997'000'000; };
  write_device(shuffled, s);
  ASSERT_TRUE(shuffled.close());
  auto a = evaluate_file(ordered.path(), {});
  auto b = evaluate_file(shuffled.path(), {});
  ASSERT_TRUE(a.ok() && b.ok());
  const EntityMetrics &da = a->devices.at("u0/left"), &db = b->devices.at("u0/left");
  EXPECT_EQ(da.errors.samples, 1280u);
  EXPECT_EQ(db.errors.samples, da.errors.samples);
  EXPECT_DOUBLE_EQ(*db.errors.rmse_deg, *da.errors.rmse_deg);
  EXPECT_DOUBLE_EQ(*db.errors.p95_deg, *da.errors.p95_deg);
}

TEST(RecordingMetrics, BadMessagesAreCountedNotFatal) {
  SyntheticRecording r(temp_path("bad.mcap"));
  write_device(r, DeviceSpec{});
  for (int i = 0; i < 3; ++i) r.bytes("heading", "earmag::msg::HeadingBatch", at(10.0), {0, 1, 0, 0, 7});
  r.heading("u0/left", at(10.00625), NAN, true);   // valid without a value: rejected
  r.heading("u0/left", at(10.00125), NAN, false);  // invalid without a value: an invalid sample
  msg::PhoneEvent e;
  e.user_id("u0");
  r.write("phone/event", e, at(5.0));               // a topic eval does not read
  msg::Heading wrong;
  wrong.device_id("u0/left");
  r.write("calibration/health", wrong, at(5.0));    // a known topic with the wrong type
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->undecodable.at("heading"), 3u);
  EXPECT_EQ(m->ignored_messages, 2u);  // phone/event and calibration/health are not read
  const EntityMetrics& d = m->devices.at("u0/left");
  EXPECT_EQ(d.rejected_headings, 1u);
  EXPECT_EQ(d.errors.samples, 1281u);
  EXPECT_EQ(d.errors.valid, 1280u);
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
}

// Before IDL 4 topic heading carried one Heading per message; eval reads those
// recordings as it reads today's batches.
TEST(RecordingMetrics, HeadingsOfARecordingBeforeIdl4AreScored) {
  SyntheticRecording batches(temp_path("batches.mcap")), singles(temp_path("singles.mcap"));
  singles.legacy_headings = true;
  write_device(batches, DeviceSpec{});
  write_device(singles, DeviceSpec{});
  ASSERT_TRUE(batches.close() && singles.close());
  auto a = evaluate_file(batches.path(), {});
  auto b = evaluate_file(singles.path(), {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(b->warnings.empty());
  const EntityMetrics &da = a->devices.at("u0/left"), &db = b->devices.at("u0/left");
  EXPECT_EQ(da.errors.samples, 1280u);
  EXPECT_EQ(db.errors.samples, da.errors.samples);
  EXPECT_DOUBLE_EQ(*db.errors.rmse_deg, *da.errors.rmse_deg);
}

TEST(RecordingMetrics, FusedHeadingsOfARecordingBeforeIdl4AreRead) {
  SyntheticRecording batches(temp_path("fused_batches.mcap")), singles(temp_path("fused_singles.mcap"));
  singles.legacy_headings = true;
  for (SyntheticRecording* r : {&batches, &singles})
    for (int i = 0; i < 3; ++i) r->fused("u0", at(1.0 + 0.0125 * i), 10.0 * i, i != 1);
  ASSERT_TRUE(batches.close() && singles.close());
  for (const std::string& path : {batches.path(), singles.path()}) {
    auto reader = mcap::Reader::open(path);
    ASSERT_TRUE(reader);
    auto d = load_recording(*reader);
    ASSERT_TRUE(d.ok()) << path;
    EXPECT_TRUE(d->warnings.empty()) << path;
    ASSERT_EQ(d->users["u0"].fused.size(), 3u) << path;
    EXPECT_FALSE(d->users["u0"].fused[1].valid);
    EXPECT_FLOAT_EQ(d->users["u0"].fused[2].heading_deg, 20.0f);
  }
}

TEST(RecordingMetrics, KnownTopicWithTheWrongTypeIsAWarning) {
  SyntheticRecording r(temp_path("wrongtype.mcap"));
  write_device(r, DeviceSpec{}, "u0/left");
  msg::Heading h;
  h.device_id("u0/left");
  r.write("calibration/reference", h, at(5.0));
  ASSERT_TRUE(r.close());
  auto m = evaluate_file(r.path(), {});
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->warnings.size(), 1u);
  EXPECT_NE(m->warnings[0].find("calibration/reference"), std::string::npos);
  EXPECT_EQ(m->undecodable.at("calibration/reference"), 1u);
  EXPECT_NEAR(*m->devices.at("u0/left").errors.rmse_deg, 2.0, kTol);
}

TEST(RecordingMetrics, SaysWhyNothingCanBeScored) {
  {
    SyntheticRecording r(temp_path("notruth.mcap"));
    r.heading("u0/left", at(1.0), 10.0, true);
    ASSERT_TRUE(r.close());
    auto m = evaluate_file(r.path(), {});
    ASSERT_TRUE(m.ok());
    EXPECT_NE(m->nothing_to_score().find("no ground truth"), std::string::npos);
  }
  {
    SyntheticRecording r(temp_path("noheadings.mcap"));
    testing::truth_track(r, "u0/left", 0.0, 2.0, ramp);
    ASSERT_TRUE(r.close());
    auto m = evaluate_file(r.path(), {});
    ASSERT_TRUE(m.ok());
    EXPECT_NE(m->nothing_to_score().find("no headings"), std::string::npos);
    EXPECT_EQ(m->devices.count("u0/left"), 1u);  // a bud with truth is listed anyway
  }
  {
    DeviceSpec s;
    SyntheticRecording r(temp_path("nocommit.mcap"));
    testing::truth_track(r, "u0/left", 0.0, 2.0, ramp);
    r.heading("u0/left", at(1.0), 10.0, false, msg::HEADING_NO_CALIBRATION);
    ASSERT_TRUE(r.close());
    auto m = evaluate_file(r.path(), {});
    ASSERT_TRUE(m.ok());
    EXPECT_NE(m->nothing_to_score().find("committed"), std::string::npos);
  }
}

// A long recording (several 1 MB chunks) cut short: the strict read names the
// byte offset; recovering evaluates the complete prefix, and says so.
TEST(RecordingMetrics, TruncatedRecordingFailsWithTheOffsetAndRecoversThePrefix) {
  DeviceSpec s;
  s.end_s = 400.0;
  SyntheticRecording r(temp_path("long.mcap"));
  write_device(r, s);
  ASSERT_TRUE(r.close());
  auto full = evaluate_file(r.path(), {});
  ASSERT_TRUE(full.ok());
  const uint64_t all = full->devices.at("u0/left").errors.samples;
  EXPECT_EQ(all, (400u - 4u) * 80u);

  std::ifstream in(r.path(), std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 3u * 1024u * 1024u);
  const std::string cut = temp_path("cut.mcap");
  std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 6 / 10));

  auto strict = evaluate_file(cut, {});
  ASSERT_FALSE(strict.ok());
  EXPECT_NE(strict.error().message.find(cut), std::string::npos);
  EXPECT_NE(strict.error().message.find("at byte "), std::string::npos) << strict.error().message;

  EvalOptions o;
  o.recover = true;
  auto prefix = evaluate_file(cut, o);
  ASSERT_TRUE(prefix.ok());
  ASSERT_TRUE(prefix->damage.has_value());
  EXPECT_NE(prefix->damage->find("at byte "), std::string::npos);
  const EntityMetrics& d = prefix->devices.at("u0/left");
  EXPECT_GT(d.errors.samples, 0u);
  EXPECT_LT(d.errors.samples, all);
  EXPECT_NEAR(*d.errors.rmse_deg, 2.0, kTol);
}

TEST(RecordingMetrics, MissingAndForeignFilesAreErrors) {
  auto missing = evaluate_file("/nonexistent/run.mcap", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/run.mcap"), std::string::npos);
  const std::string text = temp_path("notes.mcap");
  std::ofstream(text) << "these are not the bytes you are looking for\n";
  auto foreign = evaluate_file(text, {});
  ASSERT_FALSE(foreign.ok());
  EXPECT_NE(foreign.error().message.find("not an MCAP file"), std::string::npos);
  EvalOptions o;
  o.recover = true;
  EXPECT_FALSE(evaluate_file(text, o).ok());  // recovery is for damage, not for the wrong file
}

}  // namespace
}  // namespace earmag::eval
