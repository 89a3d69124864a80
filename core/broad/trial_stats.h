// Facts of one trial that the protocol's synthesis needs (the phone's field
// magnitude, the sample period) and the summary reports.
//
// The median |mag| is the protocol's phone field magnitude: taken over every
// row of the raw dataset magnetometer (before any offset or scale is
// injected), because the phone sits in the same lab field as the sensor. The
// inclination is not in the protocol; the phone's field vector needs a
// direction and the lab's own is the honest one: the median dip of the
// dataset field expressed in the global frame, over rows with ground truth.
#pragma once

#include "broad/trial_csv.h"

#include <cstddef>
#include <vector>

namespace earmag::broad {

struct TrialStats {
  size_t rows = 0;
  size_t truth_rows = 0;
  size_t dropouts = 0;          // runs of consecutive rows without ground truth
  double duration_s = 0.0;      // last t_s − first t_s
  double period_s = 0.0;        // median row spacing
  double moving_share = 0.0;    // rows with moving = 1
  double scored_share = 0.0;    // rows the protocol scores (moving, truth, x within 45° of horizontal)
  double median_field_ut = 0.0; // median |mag| over all rows
  double inclination_deg = 0.0; // median dip of the field below the horizontal (truth rows)
};

TrialStats trial_stats(const Trial& trial);

// Whether the protocol scores a row: ground truth present, moving = 1 and the
// sensor's x axis within 45° of horizontal (where a heading is well defined).
bool scored(const TrialRow& row);

// Median of the values (mean of the two middle ones for an even count); 0 if empty.
double median(std::vector<double> values);

}  // namespace earmag::broad
