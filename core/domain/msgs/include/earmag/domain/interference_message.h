// What a published InterferenceModel (topic calibration/interference) means
// to the stages that apply it: one definition of when it may be applied, for
// the heading stage, the drift monitor, reference_checks and interference_fit
// itself (its restored state).
#pragma once

#include <earmag/msg/calibration.h>
#include "earmag/domain/interference.h"

namespace earmag::domain {

// The model it carries: identified only when INTERFERENCE_IDENTIFIED and
// every number finite, the offsets within max_offset_ut and the time
// constants positive and below an hour; otherwise an empty, unidentified
// model (nothing is subtracted).
InterferenceModel interference_model_of(const msg::InterferenceModel& m, double max_offset_ut = 200.0);

// A received message as a stage takes it: the model in *out, or the counter
// name of why it is refused (an unknown state; IDENTIFIED with numbers no
// model has), nullptr when taken.
const char* read_interference_model(const msg::InterferenceModel& m, InterferenceModel* out);

}  // namespace earmag::domain
