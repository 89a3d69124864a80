#include "earmag/domain/calibration_message.h"

namespace earmag::domain {

domain::FieldCalibration field_calibration_of(const msg::Calibration& c) {
  domain::FieldCalibration cal;
  cal.offset_ut = {c.offset_x_ut(), c.offset_y_ut(), c.offset_z_ut()};
  cal.scale_ratio = c.scale_ratio();
  return cal;
}

bool usable_provisional(const msg::Calibration& c) {
  return c.state() == msg::CALIBRATION_PROVISIONAL && c.usable();
}

bool headings_may_use(const msg::Calibration& c) {
  return c.state() == msg::CALIBRATION_COMMITTED || usable_provisional(c);
}

CalibrationOrder order_of(const CalibrationStamp& incoming, const CalibrationStamp& held) {
  if (incoming.version > held.version) return CalibrationOrder::kNewer;
  if (incoming.version == held.version && incoming.published_ns == held.published_ns) return CalibrationOrder::kSame;
  return incoming.published_ns > held.published_ns ? CalibrationOrder::kNewer : CalibrationOrder::kStale;
}

bool renumbered(const CalibrationStamp& incoming, const CalibrationStamp& held) {
  return incoming.version <= held.version && order_of(incoming, held) == CalibrationOrder::kNewer;
}

}  // namespace earmag::domain
