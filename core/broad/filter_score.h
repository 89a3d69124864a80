// The orientation filter over one BROAD trial, scored as the VQF anchor is.
//
// Why: ../shared/reference/anchor-broad-vqf.md is the bar for earmag's heading
// on real data; this is the one place that runs earmag's own filter
// (earmag/domain/orientation_filter.h) over a trial the same way, so the test
// that holds the bar (filter_score_test) and the tool that explores it
// (broad_filter_eval) cannot score differently.
//
// Scoring (the anchor's): the dataset's calibrated magnetometer, the filter
// causal from the first row, IMU and magnetometer fed as two streams with
// their stamps; scored rows are moving = 1 with ground truth and the sensor's
// x axis within 45° of horizontal; error = wrapped difference of the x axis'
// heading (frames.h heading_deg), no offset removed.
#pragma once

#include "broad/trial_csv.h"
#include "earmag/domain/orientation_filter.h"

#include <cstddef>

namespace earmag::broad {

struct FilterScore {
  size_t scored = 0;
  double rmse_deg = 0;          // heading
  double mean_deg = 0;          // signed mean heading error
  double within_3sigma = 0;     // share of scored errors within 3x the reported heading 1-sigma
  double tilt_rmse_deg = 0;     // angle between the estimated and true up directions
  double latency_ms = 0;        // the filter's magnetometer latency estimate at the end
};

// How the trial is fed, for checks beyond the published rates and timing: the
// defaults feed every row as it is.
struct FeedOptions {
  int mag_shift = 0;  // feed magnetometer row i+N at row i's stamp (N < 0: N rows of extra latency)
  int imu_every = 1;  // feed every Nth IMU row, the gyro averaged over the N rows (a slower IMU)
  int mag_every = 1;  // feed every Nth magnetometer row
};

FilterScore score_orientation_filter(const Trial& trial,
                                     const domain::OrientationFilterOptions& options = {},
                                     const FeedOptions& feed = {});

}  // namespace earmag::broad
