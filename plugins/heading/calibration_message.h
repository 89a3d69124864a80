// What a published Calibration means to the headings computed with it, one
// definition for the heading stage, the drift monitor and the fitters.
#pragma once

#include "calibration.h"
#include "heading_math.h"
#include "earmag/domain/interference.h"

namespace earmag::heading {

// Its offsets and R as apply_calibration takes them.
FieldCalibration field_calibration_of(const msg::Calibration& c);

// Headings from it may be valid: COMMITTED, or PROVISIONAL with usable set
// (one reference, a restored prior); never DROPPED.
bool headings_may_use(const msg::Calibration& c);

// PROVISIONAL with usable set: headings from it are valid and provisional.
bool usable_provisional(const msg::Calibration& c);

// The interference model it carries (identified only when INTERFERENCE_IDENTIFIED and
// every number is finite, the offsets within max_offset_ut and the time constants positive).
domain::InterferenceModel interference_model_of(const msg::InterferenceModel& m, double max_offset_ut = 200.0);

}  // namespace earmag::heading
