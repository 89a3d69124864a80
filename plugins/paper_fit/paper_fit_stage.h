// The paper_fit stage: the paper's calibration exactly (§IV-B eq. 2, §IV-C),
// as the baseline the other fitters are compared with on the same recording.
//
// What the paper does, and so what this does, per device:
//  - keeps the accepted references (k of them, oldest dropped beyond
//    max_references: "continuously updated at every interaction");
//  - with k ≥ 2 references, solves eq. (2) for the two offsets (x, y) by
//    linear least squares (fit_common/linear_heading_fit.h), assuming R = 1
//    and a level bud: the raw x and y are used as they are and gravity is
//    ignored (§VII, "we always make sure the x and y we are using are
//    leveled"), the z offset stays 0 and the facing offset unknown (0);
//  - the sanity check (§IV-C): the freshly calibrated heading
//    atan2(y − y_off, x − x_off) at the newest reference must match that
//    reference's phone heading within sanity_threshold_deg. Passing commits
//    (COMMITTED); failing publishes PROVISIONAL with the reason when nothing
//    is committed yet, and otherwise keeps the committed calibration;
//  - a CalibrationHealth INVALID for the calibration in force drops it
//    (DROPPED), forgets the references up to the verdict and refits.
// The one addition to the paper is a guard for references at (nearly) one
// heading, whose eq. (2) lines are parallel: below min_heading_spread_deg
// nothing is solved.
#pragma once

#include "calibration_book.h"
#include "fit_reference.h"
#include "linear_heading_fit.h"

#include <map>
#include <string>
#include <vector>

namespace earmag::paper_fit {

struct StageOptions {
  fit::ReferenceLimits limits;
  uint32_t min_references = 2;
  uint32_t max_references = 20;
  double max_reference_age_s = 6 * 3600.0;
  double max_clock_skew_s = 600.0;
  double min_heading_spread_deg = 10.0;
  double sanity_threshold_deg = 10.0;
  uint32_t max_devices = 1024;
  std::string state_dir;
};

// The level heading of eq. (1) with R = 1: atan2(y − y_off, x − x_off), [0, 360).
double paper_heading_deg(const Eigen::Vector3d& raw_ut, const Eigen::Vector2d& offset_ut);

class PaperFitStage {
 public:
  PaperFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn);

  size_t restore();
  std::vector<msg::Calibration> on_reference(const msg::CalibrationReference& r, int64_t now_ns);
  std::vector<msg::Calibration> on_health(const msg::CalibrationHealth& h, int64_t now_ns);
  std::vector<msg::Calibration> in_force() const { return book_.usable_calibrations(); }
  size_t reference_count(const std::string& device_id) const;

 private:
  struct Device {
    std::vector<fit::Reference> refs;
    int64_t last_time_ns = INT64_MIN;
  };
  void evaluate(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out);

  StageOptions o_;
  fit::RejectFn reject_;
  fit::LogFn warn_;
  fit::CalibrationBook book_;
  std::map<std::string, Device> devices_;
};

}  // namespace earmag::paper_fit
