// The sphere_fit stage: per-device raw magnetometer samples -> well-spread
// sample set -> sphere (or axis-aligned ellipsoid) fit -> calibration. No
// phone needed, so it works when the user never unlocks one, and gives the
// phone-based fitters a phone-free comparison on the same recording.
//
// What it does, per device:
//  - takes raw/mag samples that are finite, in range, at a plausible time and
//    newer than the device's last one (each failure counted); by default it
//    skips batches sent while the radio or audio was active, because they
//    carry the streaming offset (paper §III-B) and would put two spheres in
//    one sample set;
//  - keeps a spread-out subset: a sample is kept only if it is at least
//    min_separation_ut from every kept one, so an hour of the head facing
//    one way does not outweigh the few seconds it turned; at most
//    max_samples (the oldest goes first) and none older than max_sample_age_s;
//  - every refit_every newly kept samples (from min_samples on), fits
//    (sphere_solver.h). A refused fit (poor coverage, residual too large,
//    implausible radius) publishes nothing and is counted, with the reason
//    kept for diagnostics; a good one publishes COMMITTED when it is the
//    first or moved the offset by republish_change_ut (or R by 0.005);
//  - on CalibrationHealth INVALID for the calibration in force: DROPPED and
//    the samples up to the verdict are forgotten.
// Calibration fields: offsets = the centre, scale_ratio = g_y when gains were
// fitted (else 1), residual_deg = the RMS residual as an angle seen from the
// centre (atan(rms / r)), reference_count = samples used, heading_spread_deg =
// the span of the samples' directions about the body z axis, facing offset 0
// (unknown without a phone).
#pragma once

#include "calibration_book.h"
#include "sphere_solver.h"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::sphere_fit {

struct StageOptions {
  SphereOptions sphere;
  uint32_t max_samples = 300;
  uint32_t min_samples = 60;
  double min_separation_ut = 4.0;
  double max_sample_age_s = 900.0;
  uint32_t refit_every = 10;
  double republish_change_ut = 0.5;
  double max_residual_ut = 2.0;
  double min_radius_ut = 15.0;    // the Earth's field is 22..67 µT; allow for gains
  double max_radius_ut = 100.0;
  bool skip_radio_active = true;
  double max_field_ut = 1000.0;
  double max_clock_skew_s = 600.0;
  uint32_t max_devices = 1024;
  std::string state_dir;
};

class SphereFitStage {
 public:
  SphereFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn);

  size_t restore();
  std::vector<msg::Calibration> on_mag(const msg::MagBatch& batch, int64_t now_ns);
  std::vector<msg::Calibration> on_health(const msg::CalibrationHealth& h, int64_t now_ns);
  std::vector<msg::Calibration> in_force() const { return book_.usable_calibrations(); }

  size_t sample_count(const std::string& device_id) const;
  // Why the device's last fit was refused, or what it found.
  const std::string* last_reason(const std::string& device_id) const;

 private:
  struct Sample {
    Eigen::Vector3d p;
    int64_t t_ns;
  };
  struct Device {
    std::vector<Sample> samples;  // time order
    int64_t last_time_ns = INT64_MIN;
    uint32_t new_since_fit = 0;
    std::string reason;
  };
  Device* device_of(const msg::MagBatch& batch);
  void take(Device& d, const msg::MagSample& s, int64_t now_ns);
  void fit(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out);

  StageOptions o_;
  fit::RejectFn reject_;
  fit::LogFn warn_;
  fit::CalibrationBook book_;
  std::map<std::string, Device> devices_;
};

}  // namespace earmag::sphere_fit
