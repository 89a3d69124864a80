// The Earth's field a fitter expects at the gateway: fixed, or WMM2025.
//
// Why: offset_fit can add a field-magnitude residual (the calibrated field's
// length should be the Earth's), and fixed_heading_fit needs the whole field
// vector (its horizontal and vertical parts) to turn one reference into
// offsets. Both take the field either as a configured number or from the World
// Magnetic Model at a configured place, evaluated at the time of the data
// (the reference's sample time, so a replayed recording gives the same answer
// as the live run). The world frame is magnetic (x magnetic north), as the
// phone's heading is, so declination never enters (paper §IV-C).
#pragma once

#include "util/result.h"
#include "wmm/site.h"
#include "wmm/wmm.h"

#include <cstdint>

namespace earmag::domain {

struct ExpectedField {
  double horizontal_ut = 0;  // H
  double down_ut = 0;        // Z, positive down (northern hemisphere)
  double total_ut = 0;       // F
};

// The site: its place, and its date (0: the year of the data's sample time).
using FieldSource = wmm::Site;

// Decimal year (WMM convention) of a UNIX time in ns.
double decimal_year_from_unix_ns(int64_t t_ns);

// WMM2025 at the source's place, at its year or (when 0) the year of t_ns.
Result<ExpectedField> wmm_field(const FieldSource& source, int64_t t_ns);

}  // namespace earmag::domain
