// How `earmag eval` shows RecordingMetrics: a terminal table, JSON, and two
// runs side by side.
//
// Why here and not in the CLI: the JSON key names are an interface (scripts,
// CI gates and reports read them), so they are defined and tested in one place.
//
// JSON of one recording (to_json):
//   {"recording": path, "complete": bool, "damage": str|null, "messages": n,
//    "ignored_messages": n, "undecodable": {topic: n}, "rejected_truth": n,
//    "warnings": [...], "k": [2, 3, 5], "nothing_to_score": str|null,
//    "devices": {"u0/left": ENTITY}, "fused": {"u0": ENTITY}}
//   ENTITY = {"calibrated", "estimates", "samples", "valid_fraction", "rmse_deg",
//    "mean_abs_deg", "p95_deg", "max_deg", "silent_error_fraction",
//    "refs_to_first", "first_commit_s", "after_k": {"2": rmse|null, ...},
//    "uncalibrated_rmse_deg", "uncalibrated_mean_abs_deg", "uncalibrated_p95_deg",
//    "oracle_rmse_deg", "oracle_mean_abs_deg", "oracle_p95_deg", "oracle_ratio",
//    "references": {"accepted": n, "REJECT_...": n}, "rejected_headings",
//    "unmatched", "unscored", "invalid_reasons": {"HEADING_...": n}}
// Fractions are 0..1, angles degrees, times seconds; a metric that cannot be
// computed (never calibrated, no valid sample, fewer than k references) is null.
// Comparison (compare_json): {"a": to_json(A), "b": to_json(B)}.
//
// The table and the comparison are plain text for a terminal (ASCII, fixed
// columns; "-" where a value is null).
#pragma once

#include "eval/recording_metrics.h"

#include <nlohmann/json.hpp>

#include <string>

namespace earmag::eval {

nlohmann::json to_json(const EntityMetrics& m, const std::vector<int>& k);
nlohmann::json to_json(const RecordingMetrics& m);
nlohmann::json compare_json(const RecordingMetrics& a, const RecordingMetrics& b);

std::string format_table(const RecordingMetrics& m);
std::string format_comparison(const RecordingMetrics& a, const RecordingMetrics& b);

}  // namespace earmag::eval
