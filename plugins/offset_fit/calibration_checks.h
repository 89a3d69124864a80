// Small judgements on a published calibration that offset_fit's decisions share.
#pragma once

#include "calibration.h"
#include "fit_reference.h"
#include "heading_math.h"

#include <vector>

namespace earmag::offset_fit {

// PROVISIONAL with usable set: headings from it are valid (one reference, or a restored prior).
bool usable_provisional(const msg::Calibration* c);

// The heading residual (deg) of a calibration at a reference: its facing
// heading there minus the phone's, the paper's sanity check.
double residual_at(const msg::Calibration& c, const fit::Reference& r);

// How much the calibrated field of the references differs between them: the
// RMS deviation from their mean of |m| and of m·up, µT.
struct FieldSpread {
  double total_ut = 0;
  double vertical_ut = 0;
};
FieldSpread field_spread(const std::vector<fit::Reference>& refs, const heading::FieldCalibration& cal);

// The calibration's offsets and R, as heading_math applies them.
heading::FieldCalibration field_calibration_of(const msg::Calibration& c);

}  // namespace earmag::offset_fit
