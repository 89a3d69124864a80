// The truth topic of an imported trial (protocol item 4).
//
// Two entities per truth instant, in this order: the bud ("<user>/<side>")
// and the head ("<user>/head": the single sensor is the head too, mounting
// yaw 0, so fused metrics have a reference). Both carry the ground-truth
// heading of the sensor's x axis (frames.h) and the orientation converted to
// earmag's convention (sensor -> north-west-up, w >= 0). The bud has
// has_calibration with the injected offset and scale, so `earmag eval`'s
// oracle uses the true sensor model; the head has none (as the simulator's
// head: it has no magnetometer). unscored = not (moving = 1 and the x axis
// within 45° of horizontal). Rows without ground truth (tracking dropout)
// give no truth at all.
//
// Rate: every k-th row, k = round(row rate / 50 Hz) (6 at BROAD's 285.7 Hz:
// 47.6 Hz), counted from the first row, so truth instants are sample instants
// of the bud's own streams. Log time = sample time = start + t_s.
#pragma once

#include "broad/import_options.h"
#include "broad/out_message.h"
#include "broad/trial_csv.h"

#include <cstddef>
#include <vector>

namespace earmag::broad {

struct TruthStats {
  size_t row_step = 1;   // every row_step-th row is a truth instant
  size_t instants = 0;   // truth instants written (each gives two messages)
  size_t unscored = 0;   // of those, marked unscored
};

size_t truth_row_step(double period_s);

// The bud's GroundTruth for one row with truth (sample time start + t_s).
msg::GroundTruth bud_truth(const TrialRow& row, const ImportOptions& o);

TruthStats append_truth_stream(const Trial& trial, const ImportOptions& o, double period_s,
                               std::vector<OutMessage>* out);

}  // namespace earmag::broad
