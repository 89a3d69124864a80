// What a published InterferenceModel (topic calibration/interference) means
// to the stages that apply it: one definition of when it may be applied, for
// the heading stage, the drift monitor, reference_checks and interference_fit
// itself (its restored state).
#pragma once

#include "calibration.h"
#include "earmag/domain/interference.h"

namespace earmag::domain {

// The model it carries: identified only when INTERFERENCE_IDENTIFIED and
// every number finite, the offsets within max_offset_ut and the time
// constants positive and below an hour; otherwise an empty, unidentified
// model (nothing is subtracted).
InterferenceModel interference_model_of(const msg::InterferenceModel& m, double max_offset_ut = 200.0);

}  // namespace earmag::domain
