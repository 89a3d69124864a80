// The `heading` stage plugin: raw magnetometer + IMU + calibration -> heading.
// The rules live in heading_stage.h; this file declares parameters and ports
// and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "heading_stage.h"

#include <memory>

namespace earmag::heading {
namespace {

const earmag_param_decl kParams[] = {
    {"gravity_time_constant_s", EARMAG_PARAM_DOUBLE, "0.5", 0.01, 10.0, "s",
     "Time constant with which the accelerometer corrects the gyro-propagated gravity."},
    {"use_gyro", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Propagate gravity with the gyroscope between accelerometer corrections."},
    {"accel_tolerance_mps2", EARMAG_PARAM_DOUBLE, "1.5", 0.0, 20.0, "m/s^2",
     "The accelerometer corrects gravity only when | |a| - g | is below this (not during steps)."},
    {"max_gravity_age_s", EARMAG_PARAM_DOUBLE, "0.5", 0.01, 10.0, "s",
     "A heading needs an IMU sample at most this far from the magnetometer sample."},
    {"mag_noise_ut", EARMAG_PARAM_DOUBLE, "0.4", 0.0, 100.0, "uT",
     "Magnetometer white noise (1 sigma), for the heading uncertainty."},
    {"default_calibration_uncertainty_deg", EARMAG_PARAM_DOUBLE, "2.0", 0.0, 90.0, "deg",
     "Calibration uncertainty used when the calibration reports no residual."},
    {"tilt_uncertainty_deg", EARMAG_PARAM_DOUBLE, "1.0", 0.0, 45.0, "deg",
     "1 sigma error of the gravity direction when the head is still."},
    {"max_tilt_deg", EARMAG_PARAM_DOUBLE, "75", 10.0, 89.0, "deg",
     "Beyond this angle between the x axis and the horizontal, heading is undefined (invalid)."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10.0, 100000.0, "uT",
     "Magnetometer samples with a component beyond this are rejected as not a reading."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; samples of further devices are rejected (too_many_devices)."},
    {"device_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e7, "s",
     "When the device table is full, a device silent this long makes room for a new one."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e9, "s",
     "Samples whose time is further than this from the host clock are rejected (implausible)."},
    {"time_reset_after", EARMAG_PARAM_INT, "40", 2, 100000, "",
     "After this many samples in a row going backwards, the device's clock is taken as reset."},
    {"field_anomaly_ut", EARMAG_PARAM_DOUBLE, "8", 0.0, 1000.0, "uT",
     "A heading whose calibrated |B| leaves its recent value by more than this (or the fraction "
     "below) is invalid, HEADING_FIELD_ANOMALY: a magnet or steel near the head. 0: no gate."},
    {"field_anomaly_fraction", EARMAG_PARAM_DOUBLE, "0.15", 0.0, 10.0, "",
     "The same gate relative to the recent |B|; the larger of the two applies."},
    {"field_reference_tau_s", EARMAG_PARAM_DOUBLE, "10", 0.01, 3600.0, "s",
     "Time constant of the recent |B| the gate compares with (valid headings only)."},
    {"field_anomaly_relearn_s", EARMAG_PARAM_DOUBLE, "30", 0.1, 86400.0, "s",
     "An anomaly lasting this long is taken as the new normal and the recent |B| is learnt anew."},
};

const earmag_port_decl kInputs[] = {
    {"raw/mag", "earmag::msg::MagBatch", "raw magnetometer batches per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "accelerometer + gyroscope batches per device"},
    {"calibration", "earmag::msg::Calibration", "latest calibration per device"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts"},
};

const earmag_port_decl kOutputs[] = {
    {"heading", "earmag::msg::Heading", "calibrated, tilt-compensated heading per sample"},
};

class HeadingPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.gravity.time_constant_s = p.get_double("gravity_time_constant_s");
    o.gravity.use_gyro = p.get_bool("use_gyro");
    o.gravity.accel_tolerance_mps2 = p.get_double("accel_tolerance_mps2");
    o.max_gravity_age_s = p.get_double("max_gravity_age_s");
    o.mag_noise_ut = p.get_double("mag_noise_ut");
    o.default_calibration_uncertainty_deg = p.get_double("default_calibration_uncertainty_deg");
    o.tilt_uncertainty_deg = p.get_double("tilt_uncertainty_deg");
    o.max_tilt_deg = p.get_double("max_tilt_deg");
    o.max_field_ut = p.get_double("max_field_ut");
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.device_idle_timeout_s = p.get_double("device_idle_timeout_s");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    o.time_reset_after = static_cast<uint32_t>(p.get_int("time_reset_after"));
    o.field_anomaly_ut = p.get_double("field_anomaly_ut");
    o.field_anomaly_fraction = p.get_double("field_anomaly_fraction");
    o.field_reference_tau_s = p.get_double("field_reference_tau_s");
    o.field_anomaly_relearn_s = p.get_double("field_anomaly_relearn_s");
    ctx_ = &ctx;
    stage_ = std::make_unique<HeadingStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::Heading>("heading");
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      stage_->on_imu(m, ctx_->now_ns());
    });
    ctx.subscribe<msg::Calibration>("calibration",
                                    [this](const msg::Calibration& m, const sdk::SampleInfo&) {
                                      stage_->on_calibration(m, ctx_->now_ns());
                                    });
    ctx.subscribe<msg::CalibrationHealth>(
        "calibration/health",
        [this](const msg::CalibrationHealth& m, const sdk::SampleInfo&) {
          stage_->on_health(m, ctx_->now_ns());
        });
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      for (const auto& h : stage_->on_mag(m, ctx_->now_ns())) out_.publish(h);
    });
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<HeadingStage> stage_;
  sdk::Publisher<msg::Heading> out_;
};

}  // namespace
}  // namespace earmag::heading

EARMAG_PLUGIN(earmag::heading::HeadingPlugin, "heading", "1.0.0",
              "Applies the latest calibration, tilt-compensates with IMU gravity and publishes "
              "each earbud's heading with uncertainty and validity.",
              earmag::heading::kParams, earmag::heading::kInputs, earmag::heading::kOutputs)
