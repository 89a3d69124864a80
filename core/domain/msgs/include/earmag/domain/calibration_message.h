// What a published Calibration means to the headings computed with it, one
// definition for the heading stage, the drift monitor and the fitters.
#pragma once

#include <earmag/msg/calibration.h>

#include <cstdint>
#include "earmag/domain/heading_math.h"

namespace earmag::domain {

// Its offsets and R as domain::apply_calibration takes them.
domain::FieldCalibration field_calibration_of(const msg::Calibration& c);

// Headings from it may be valid: COMMITTED, or PROVISIONAL with usable set
// (one reference, a restored prior); never DROPPED.
bool headings_may_use(const msg::Calibration& c);

// PROVISIONAL with usable set: headings from it are valid and provisional.
bool usable_provisional(const msg::Calibration& c);

// How an arriving calibration for a device stands to the one a consumer holds.
//
// Versions grow with every publication of one fitter incarnation, but a fitter
// restarted without its state_dir, or a standby that takes over, numbers
// afresh: ordering by version alone would hold the old, higher number for ever
// (the lockout of issue 15). The publication time (receive_time_ns, the
// fitter's clock when it published) tells the incarnations apart:
//   - a higher version is newer (one incarnation: whatever its clock did);
//   - the same version and time is the same calibration (a redelivery);
//   - otherwise a later publication is newer: a new incarnation, or a fitter
//     recovering from a rogue high version its authorised writer once sent;
//     an earlier one is stale (a late duplicate).
// Which writer may be believed at all is host.authority's and DDS Security's
// job; this orders what they let through.
enum class CalibrationOrder { kStale, kSame, kNewer };
// What the order looks at, for consumers that keep no more of the message.
struct CalibrationStamp {
  uint32_t version = 0;
  int64_t published_ns = 0;  // receive_time_ns
};
inline CalibrationStamp stamp_of(const msg::Calibration& c) { return {c.version(), c.receive_time_ns()}; }
CalibrationOrder order_of(const CalibrationStamp& incoming, const CalibrationStamp& held);
// kNewer with a version not above the held one: the fitter restarted its numbering,
// so verdicts on the held version say nothing about this one.
bool renumbered(const CalibrationStamp& incoming, const CalibrationStamp& held);
inline CalibrationOrder order_of(const msg::Calibration& incoming, const msg::Calibration& held) {
  return order_of(stamp_of(incoming), stamp_of(held));
}
inline bool renumbered(const msg::Calibration& incoming, const msg::Calibration& held) {
  return renumbered(stamp_of(incoming), stamp_of(held));
}

}  // namespace earmag::domain
