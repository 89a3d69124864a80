// The accuracy metrics of the evaluation protocol for one recording of a
// pipeline's outputs with ground truth (../shared/design/evaluation-protocol.md).
//
// Why: every accuracy figure of the project must come from one definition, so
// `earmag eval`, tests and reports all call this instead of scoring headings
// their own way. The rules are the live demo's (core/cli/demo_pipeline.cpp),
// made exact on sample times:
//  - error = smallest signed angle estimate − truth, the truth of the same
//    entity interpolated circularly at the estimate's sample time, never
//    across a truth gap > max_truth_gap_ns. Devices (Heading.device_id,
//    heading_deg of the bud's x axis) are scored against the truth entity of
//    the same id, users (FusedHeading.user_id, the facing direction) against
//    "<user>/head".
//  - a sample counts when its sample time is at or after the first COMMITTED
//    calibration of the device (Calibration.sample_time_ns; for a user, the
//    first commit of any of its buds) or its first valid heading, whichever
//    is earlier (a heading marked valid is a claim, provisional or not), and
//    the truth it is matched to is scored (every truth sample it is
//    interpolated from has unscored = false).
//  - rmse/mean/p95/max over counted samples marked valid; valid_fraction and
//    silent_error_fraction (valid with |error| > 10°) over counted samples.
//  - refs_to_first: accepted references of the device with sample time at or
//    before its first commit (the commit's sample time is that of the newest
//    reference it used, so that one is included); a user: the least over its
//    committed buds. first_commit_s: seconds from the recording's first truth
//    sample.
//  - first_valid_s: the entity's first valid heading, seconds from the first
//    truth sample; refs_to_first_valid: accepted references (for a user,
//    distinct accepted candidates of its buds) at or before it.
//  - after_k: RMSE over valid samples with scored truth whose sample time is
//    after the k-th accepted reference (by sample time), committed or not by
//    then (a pipeline that marks headings valid before its commit is scored on
//    them here); for a user the k-th distinct accepted candidate_id over its
//    buds. Absent (null) when there were fewer than k.
//  - streaming / quiet: errors (the same keys) over the counted samples whose
//    time falls in a raw/mag batch with radio_active or audio_active (for a
//    user: of either bud), and over the others: the interference's share.
//  - baselines (baselines.h) are scored with the same counting rule, every
//    baseline sample treated as valid; after_k_oracle_rmse_deg: the oracle
//    over the samples after the k-th reference, as after_k.
//
// How:
//   Result<RecordingMetrics> m = evaluate_file("run.mcap", EvalOptions{});
//   if (!m) { report(m.error()); ... }
//   if (!m->nothing_to_score().empty()) ...;   // no truth, no headings, no commit
//   for (const auto& [id, d] : m->devices) use(d.errors.rmse_deg, d.oracle_ratio());
//
// Units: angles degrees, times ns unless named _s (seconds).
#pragma once

#include "eval/baselines.h"
#include "eval/heading_errors.h"
#include "eval/recording_data.h"
#include "mcap/mcap_reader.h"
#include "util/result.h"

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::eval {

struct EvalOptions {
  std::vector<int> k = {2, 3, 5};           // after-k references
  int64_t max_truth_gap_ns = 200'000'000;   // never interpolate truth across a longer gap
  BaselineOptions baselines;
  bool recover = false;                     // evaluate the complete prefix of a damaged file
  bool keep_traces = false;                 // keep per-sample series (for plots)
};

// Error statistics; the angles are nullopt when no counted sample was valid.
struct Stats {
  uint64_t samples = 0;  // counted samples
  uint64_t valid = 0;
  std::optional<double> rmse_deg, mean_abs_deg, p95_deg, max_deg;
  std::optional<double> valid_fraction;         // valid / samples, 0..1
  std::optional<double> silent_error_fraction;  // valid and |e| > 10°, / samples, 0..1
};
Stats stats_of(const ErrorSummary& s);

// Per-sample series of one entity, for plots.
struct EntityTrace {
  struct Point {
    int64_t t_ns;
    float estimate_deg;  // NaN for an invalid heading without value
    float truth_deg;
    bool valid;
    bool counted;        // after the first commit and scored truth
  };
  std::vector<Point> estimates;  // every estimate matched to truth, in time order
  // |error| of counted baseline samples, degrees.
  std::vector<std::pair<int64_t, float>> uncalibrated_abs_error, oracle_abs_error;
};

struct EntityMetrics {
  std::string id;      // "u0/left" or, fused, "u0"
  bool fused = false;
  uint64_t estimates = 0;          // headings in the recording (NaN valid ones excluded)
  uint64_t rejected_headings = 0;  // valid headings with a NaN value
  uint64_t unmatched = 0;          // after the first commit: no truth at the sample time
  uint64_t unscored = 0;           // after the first commit: truth marked unscored
  std::optional<int64_t> first_commit_ns;
  std::optional<double> first_commit_s;
  std::optional<uint64_t> refs_to_first;
  std::optional<int64_t> first_valid_ns;
  std::optional<double> first_valid_s;
  std::optional<uint64_t> refs_to_first_valid;
  Stats errors;                    // the pipeline's headings
  Stats streaming, quiet;          // the same, split by the buds' radio/audio state
  std::map<int, std::optional<double>> after_k_rmse_deg;  // every requested k
  // The oracle over the samples of after_k (every baseline sample valid): the
  // floor the after-k figure is compared with.
  std::map<int, std::optional<double>> after_k_oracle_rmse_deg;
  Stats uncalibrated, oracle;      // baselines (all samples valid)
  Stats compass_oracle;            // the per-sample compass with the true calibration
  // Reference outcomes: "accepted" and each reject reason's name (REJECT_...)
  // for a device; for a user "accepted" = distinct accepted candidates.
  std::map<std::string, uint64_t> references;
  std::map<std::string, uint64_t> invalid_reasons;  // counted invalid headings by reason (devices)
  EntityTrace trace;               // only with EvalOptions::keep_traces

  // Scored at all: a commit or a valid heading.
  bool calibrated() const { return first_commit_ns.has_value() || first_valid_ns.has_value(); }
  // RMSE / oracle RMSE; nullopt without both (or an oracle RMSE of ~0).
  std::optional<double> oracle_ratio() const;
  // Compass oracle RMSE / oracle RMSE: how much better the orientation filter's
  // heading is than the per-sample compass's with calibration out of play.
  std::optional<double> filter_gain() const;
};

struct RecordingMetrics {
  std::string recording;
  std::optional<std::string> damage;   // set when a damaged file's prefix was evaluated
  uint64_t messages = 0;
  uint64_t ignored_messages = 0;
  std::map<std::string, uint64_t> decoded;
  std::map<std::string, uint64_t> undecodable;
  std::vector<std::string> warnings;
  uint64_t rejected_truth = 0;
  std::vector<int> k;
  std::optional<int64_t> t0_ns;        // first truth sample
  bool has_truth = false;
  std::map<std::string, EntityMetrics> devices;  // by device id
  std::map<std::string, EntityMetrics> fused;    // by user id

  uint64_t counted_samples() const;
  // Empty when something was scored; else one line saying why nothing was.
  std::string nothing_to_score() const;
};

RecordingMetrics compute_metrics(const RecordingData& data, const EvalOptions& options);
Result<RecordingMetrics> evaluate(const mcap::Reader& reader, const EvalOptions& options);
// Opens (strictly, or recovering with options.recover) and evaluates a file.
// The error is the reader's: it names the file and, for damage, the byte offset.
Result<RecordingMetrics> evaluate_file(const std::string& path, const EvalOptions& options);

}  // namespace earmag::eval
