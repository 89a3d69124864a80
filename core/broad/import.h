// `earmag import broad`: a validated BROAD trial -> an earmag recording that
// the pipeline's plugins and `earmag eval` consume like any simulated one
// (shared/design/evaluation-protocol.md, "Real data: the BROAD protocol";
// docs/broad-import.md).
//
// How: the trial's facts (trial_stats.h), the unlock plan (unlock_plan.h),
// then the streams — earbud (earbud_streams.h), phone (phone_streams.h),
// truth (truth_stream.h) — all as CDR messages, stably sorted by log time
// (each message's last sample time) and written with the RecordingWriter
// every earmag tool uses. The same trial, options and seed give the same
// bytes.
//
// All times are UNIX ns: --start + t_s.
#pragma once

#include "broad/earbud_streams.h"
#include "broad/import_options.h"
#include "broad/out_message.h"
#include "broad/trial_csv.h"
#include "broad/trial_stats.h"
#include "broad/truth_stream.h"
#include "broad/unlock_plan.h"
#include "util/result.h"

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace earmag::broad {

struct ImportSummary {
  std::string trial;     // the trial's name (path)
  std::string out_path;  // empty when only built, not written
  ImportOptions options;
  TrialStats stats;
  EarbudStats earbud;
  TruthStats truth;
  UnlockPlan plan;
  uint64_t messages = 0;
  std::map<std::string, uint64_t> per_topic;
};

// Every message of the recording, sorted by log time; fills `summary`
// (except out_path). The options must have passed validate().
std::vector<OutMessage> build_recording(const Trial& trial, const ImportOptions& o, ImportSummary* summary);

// build_recording, written to out_path (replacing a file there; refusing when
// out_path + ".part" exists). Errors name the file.
Result<ImportSummary> import_trial(const Trial& trial, const ImportOptions& o, const std::string& out_path);

// What was made, for a person: samples, motion, the injected model, every slot
// and its unlock (kind, times, phone vs truth heading), truth and topic counts.
std::string format_summary(const ImportSummary& s);

}  // namespace earmag::broad
