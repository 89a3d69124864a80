// The `compass_heading` stage plugin: the per-sample tilt-compensated compass,
// kept as the baseline the `heading` plugin's orientation filter is measured
// against (docs/accuracy.md). Same slot, same topics: chosen by config alone.
// The rules live in heading_stage.h and attitude.h; this file declares
// parameters and ports.
#include "heading_params.h"

namespace earmag::heading {
namespace {

StageOptions defaults() {
  StageOptions o;
  o.estimator = StageOptions::Estimator::kCompass;
  return o;
}

const sdk::ParamSchema<StageOptions> kParams =
    stage_params(defaults())
        .number("gravity_time_constant_s", EARMAG_FIELD(compass.gravity.time_constant_s), 0.01, 10.0, "s",
                "Time constant with which the accelerometer corrects the gyro-propagated gravity.")
        .flag("use_gyro", EARMAG_FIELD(compass.gravity.use_gyro),
              "Propagate gravity with the gyroscope between accelerometer corrections.")
        .number("accel_tolerance_mps2", EARMAG_FIELD(compass.gravity.accel_tolerance_mps2), 0.0, 20.0, "m/s^2",
                "The accelerometer corrects gravity only when | |a| - g | is below this (not during steps).")
        .number("mag_noise_ut", EARMAG_FIELD(compass.mag_noise_ut), 0.0, 100.0, "uT",
                "Magnetometer white noise (1 sigma), for the heading uncertainty.")
        .number("tilt_uncertainty_deg", EARMAG_FIELD(compass.tilt_uncertainty_deg), 0.0, 45.0, "deg",
                "1 sigma error of the gravity direction when the head is still.")
        .number("field_anomaly_ut", EARMAG_FIELD(field_anomaly_ut), 0.0, 1000.0, "uT",
                "A heading whose calibrated |B| leaves its recent value by more than this (or the fraction below) is invalid, HEADING_FIELD_ANOMALY: a magnet or steel near the head. 0: no gate.")
        .number("field_anomaly_fraction", EARMAG_FIELD(field_anomaly_fraction), 0.0, 10.0, "",
                "The same gate relative to the recent |B|; the larger of the two applies.")
        .number("field_reference_tau_s", EARMAG_FIELD(field_reference_tau_s), 0.01, 3600.0, "s",
                "Time constant of the recent |B| the gate compares with (valid headings only).")
        .number("field_anomaly_relearn_s", EARMAG_FIELD(field_anomaly_relearn_s), 0.1, 86400.0, "s",
                "An anomaly lasting this long is taken as the new normal and the recent |B| is learnt anew.");

using CompassHeadingPlugin = HeadingSlotPlugin<kParams>;

}  // namespace
}  // namespace earmag::heading

EARMAG_PLUGIN(earmag::heading::CompassHeadingPlugin, "compass_heading", "2.0.0",
              "Baseline heading: applies the latest calibration and tilt-compensates each magnetometer "
              "sample with IMU gravity (a per-sample compass).",
              earmag::heading::kParams, earmag::heading::kHeadingSlotInputs,
              earmag::heading::kHeadingSlotOutputs)
