// The fixed_heading_fit stage: a full 3-axis calibration from ONE phone
// reference and the World Magnetic Model — ArduPilot's "fixed yaw"
// calibration, transplanted to earbuds.
//
// How: fit::fixed_heading_offset (one_reference.h): WMM's field at the
// gateway, the reference's tilt and the phone's heading give the field the
// bud should have measured; the offsets are what it measured beyond that.
//
// The price of one reference: any error in the phone heading, the bud's
// mounting yaw (facing_offset_deg), the tilt, or a gain away from 1 goes
// straight into the offsets. So, like the paper's sanity check, a candidate
// is COMMITTED only when it also predicts the previous reference's heading
// within sanity_threshold_deg (require_confirmation, default on); otherwise
// it is PROVISIONAL with the reason, unless a committed calibration is in
// force, which then stays. CalibrationHealth INVALID drops the calibration.
// One witness checks only part of a candidate: a heading error θ in the
// candidate's reference shifts its offsets by about 2H sin(θ/2) across that
// reference's field, which changes the witness's heading fully when the
// witness faces the same way or the opposite, and hardly at all when it faces
// 90° away (there the shift is along the witness's field). offset_fit, with
// many references, has no such blind spot.
#pragma once

#include "calibration_book.h"
#include "earmag/domain/expected_field.h"
#include "fit_reference.h"
#include "one_reference.h"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::fixed_heading_fit {

struct StageOptions {
  fit::ReferenceLimits limits;
  domain::FieldSource field_source;
  double facing_offset_deg = 0.0;    // bud heading minus phone heading, when known (e.g. from offset_fit)
  bool require_confirmation = true;
  double sanity_threshold_deg = 8.0;
  double max_confirmation_age_s = 1800.0;  // an older previous reference cannot confirm
  double max_reference_age_s = 6 * 3600.0;
  double max_clock_skew_s = 600.0;
  uint32_t max_devices = 1024;
  std::string state_dir;
};

class FixedHeadingStage {
 public:
  FixedHeadingStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn);

  size_t restore();
  std::vector<msg::Calibration> on_reference(const msg::CalibrationReference& r, int64_t now_ns);
  std::vector<msg::Calibration> on_health(const msg::CalibrationHealth& h, int64_t now_ns);
  std::vector<msg::Calibration> in_force() const { return book_.usable_calibrations(); }

 private:
  struct Device {
    std::optional<fit::Reference> previous;
    int64_t last_time_ns = INT64_MIN;
  };
  // The sanity check of a candidate against the previous reference.
  struct Confirmation {
    bool confirmed = false;  // commit it
    bool failed = false;     // the witness disagreed
    double residual_deg = 0; // its heading residual at the witness
    double spread_deg = 0;   // heading span of the two references
    std::string why;
  };
  Confirmation confirm(const fit::Reference& ref, const std::optional<fit::Reference>& previous,
                       const domain::FieldCalibration& cal) const;
  msg::Calibration calibration_of(const fit::Reference& ref, const Eigen::Vector3d& offset, const Confirmation& k,
                                  bool had_previous) const;

  StageOptions o_;
  fit::RejectFn reject_;
  fit::LogFn warn_;
  fit::CalibrationBook book_;
  std::map<std::string, Device> devices_;
  bool wmm_warned_ = false;
};

}  // namespace earmag::fixed_heading_fit
