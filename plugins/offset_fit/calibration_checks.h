// Small judgements on a published calibration that offset_fit's decisions share.
#pragma once

#include <earmag/msg/calibration.h>
#include "fit_reference.h"
#include "earmag/domain/calibration_message.h"
#include "earmag/domain/heading_math.h"

#include <vector>

namespace earmag::offset_fit {

// domain::usable_provisional, for a calibration that may be absent.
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
FieldSpread field_spread(const std::vector<fit::Reference>& refs, const domain::FieldCalibration& cal);

}  // namespace earmag::offset_fit
