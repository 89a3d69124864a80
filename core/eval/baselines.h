// The two baselines printed beside every pipeline figure: what a bud's heading
// would be without calibration, and with the true calibration.
//
// Why: an RMSE alone does not say whether a pipeline is good. The uncalibrated
// heading (offsets zero, scale 1) shows how much calibration matters on this
// recording; the oracle heading (the simulator's or importer's true offsets and
// per-axis scales) is the floor the same attitude estimator and magnetometer
// noise allow, so RMSE / oracle RMSE says how close to perfect calibration the
// pipeline came. The oracle is the `heading` plugin's orientation filter
// (earmag/domain/orientation_filter.h, its default options) fed the device's
// recorded raw/imu and truly calibrated raw/mag in sample-time order, read at
// each magnetometer sample's time once its heading has settled; the compass
// oracle is `compass_heading`'s per-sample compass with the same true
// calibration (the same GravityEstimator over raw/imu, then
// tilt_compensated_heading on each sample), so compass oracle RMSE / oracle
// RMSE is what the filter gains over the compass when calibration plays no
// part. The uncalibrated baseline is the compass on the raw field (a filter
// fed a field whose offsets turn with the head would reject it as disturbed).
// All follow the plugins' rules for a usable sample (finite, in range, gravity
// fresh, x axis not within max_tilt_deg of vertical); a sample those rules
// refuse has no baseline.
//
// How:
//   auto b = device_baselines(dev.mag, dev.imu, truth_of_device, BaselineOptions{});
//   // b[i].uncalibrated_deg / .oracle_deg: NaN when unavailable
//   auto f = fused_baselines({{&b_left, &left_truth}, {&b_right, &right_truth}}, head_truth, {});
//
// Oracle field = (raw − offset) / scale per axis, with the offset and scale of
// the device's latest GroundTruth (has_calibration) at or before the sample.
// Fused: each bud's baseline is moved to the facing direction with the true
// mounting yaw, facing = baseline − (truth bud heading − truth head heading),
// and the buds are averaged circularly the way lr_fusion pairs them: at each
// bud sample, the latest facing estimate of every bud no older than
// fused_max_skew_s. Inputs must be sorted by sample time (load_recording does).
//
// Units: ns, degrees in [0, 360), µT.
#pragma once

#include "eval/heading_errors.h"
#include "eval/recording_data.h"
#include "earmag/domain/heading_math.h"
#include "earmag/domain/orientation_filter.h"
#include "earmag/domain/sample_checks.h"

#include <cstdint>
#include <vector>

namespace earmag::eval {

struct BaselineOptions {
  // What the heading stage takes and heads, at the heading plugins' defaults
  // (the domain library's; their parameters default to these values).
  domain::SampleLimits limits;
  domain::HeadingRules rules;
  domain::GravityEstimator::Options gravity;  // compass_heading's tilt
  domain::OrientationFilterOptions filter;    // heading's filter
  // lr_fusion's default max_skew_s: the other bud's sample must be this recent.
  double fused_max_skew_s = 0.2;
};

struct BaselineSample {
  int64_t t_ns = 0;
  double uncalibrated_deg = 0;  // NaN when unavailable
  double oracle_deg = 0;        // NaN when unavailable (e.g. no true calibration yet)
  double compass_oracle_deg = 0;  // NaN when unavailable
};

std::vector<BaselineSample> device_baselines(const std::vector<MagSample>& mag, const std::vector<ImuSample>& imu,
                                             const std::vector<TruthSample>& truth, const BaselineOptions& options);

struct BudBaseline {
  const std::vector<BaselineSample>* samples;  // the bud's device_baselines
  const TruthSeries* truth;                    // the bud's true heading
};

std::vector<BaselineSample> fused_baselines(const std::vector<BudBaseline>& buds, const TruthSeries& head_truth,
                                            const BaselineOptions& options);

}  // namespace earmag::eval
