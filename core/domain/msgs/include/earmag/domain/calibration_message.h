// What a published Calibration means to the headings computed with it, one
// definition for the heading stage, the drift monitor and the fitters.
#pragma once

#include <earmag/msg/calibration.h>
#include "earmag/domain/heading_math.h"

namespace earmag::domain {

// Its offsets and R as domain::apply_calibration takes them.
domain::FieldCalibration field_calibration_of(const msg::Calibration& c);

// Headings from it may be valid: COMMITTED, or PROVISIONAL with usable set
// (one reference, a restored prior); never DROPPED.
bool headings_may_use(const msg::Calibration& c);

// PROVISIONAL with usable set: headings from it are valid and provisional.
bool usable_provisional(const msg::Calibration& c);

}  // namespace earmag::domain
