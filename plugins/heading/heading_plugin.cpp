// The `heading` stage plugin: raw magnetometer + IMU + calibration -> heading
// and orientation per earbud, from earmag's orientation filter
// (earmag/domain/orientation_filter.h; accuracy against VQF in
// core/domain/README.md). The rules live in heading_stage.h and attitude.h;
// this file declares parameters and ports. `compass_heading` is the baseline
// in the same slot.
#include "heading_params.h"

namespace earmag::heading {
namespace {

StageOptions defaults() {
  StageOptions o;
  o.estimator = StageOptions::Estimator::kFilter;
  return o;
}

const sdk::ParamSchema<StageOptions> kParams =
    stage_params(defaults())
        .number("filter_restart_offset_ut", EARMAG_FIELD(filter_restart_offset_ut), 0.0, 1000.0, "uT",
                "A new calibration whose offsets moved more than this makes the filter learn the corrected field anew (instead of coasting through it as a disturbance).")
        .number("tau_acc_s", EARMAG_FIELD(filter.tau_acc_s), 0.1, 60.0, "s",
                "Averaging time of the accelerometer in the inertial frame (accelerations cancel, gravity stays).")
        .number("mag_norm_threshold", EARMAG_FIELD(filter.mag_norm_threshold), 0.01, 1.0, "",
                "Relative departure of |B| from the learned field counted as a magnetic disturbance.")
        .number("mag_dip_threshold_deg", EARMAG_FIELD(filter.mag_dip_threshold_deg), 1.0, 90.0, "deg",
                "Departure of the dip angle from the learned field counted as a magnetic disturbance.")
        .number("mag_max_rejection_s", EARMAG_FIELD(filter.mag_max_rejection_s), 0.0, 3600.0, "s",
                "Longest coasting on the gyro through a disturbance; after it the heading is invalid (HEADING_FIELD_ANOMALY) until the field is undisturbed or a new one is accepted.")
        .number("mag_heading_noise_deg", EARMAG_FIELD(filter.mag_heading_noise_deg), 0.1, 45.0, "deg",
                "1 sigma of one magnetometer heading (noise, tilt, the field's non-uniformity), for the uncertainty.")
        .flag("estimate_mag_latency", EARMAG_FIELD(filter.estimate_mag_latency),
              "Estimate the magnetometer's lag behind the IMU online.")
        .number("max_mag_latency_s", EARMAG_FIELD(filter.max_mag_latency_s), 0.0, 0.5, "s",
                "The latency estimate is clamped to +-this.");

using HeadingPlugin = HeadingSlotPlugin<kParams>;

}  // namespace
}  // namespace earmag::heading

EARMAG_PLUGIN(earmag::heading::HeadingPlugin, "heading", "3.0.0",
              "Orientation filter per earbud (gyro, accelerometer, calibrated magnetometer with disturbance "
              "coasting and online latency): publishes each earbud's heading with uncertainty and validity, "
              "and its orientation.",
              earmag::heading::kParams, earmag::heading::kHeadingSlotInputs,
              earmag::heading::kHeadingSlotOutputs)
