// The parameters both heading-slot plugins (`heading`, `compass_heading`)
// declare, declared once here: the input checks and validity rules of the
// heading stage are the same whichever attitude estimator runs.
#pragma once

#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "heading_stage.h"

namespace earmag::heading {

// The parameters both heading-slot plugins declare first; each plugin adds its
// estimator's own. defaults: the options the plugin runs with when nothing is
// set (its estimator chosen).
inline sdk::ParamSchema<StageOptions> stage_params(StageOptions defaults) {
  return sdk::ParamSchema<StageOptions>(std::move(defaults))
      .number("max_gravity_age_s", EARMAG_FIELD(rules.max_gravity_age_s), 0.01, 10.0, "s",
              "A heading needs an IMU sample at most this far from the magnetometer sample.")
      .number("default_calibration_uncertainty_deg", EARMAG_FIELD(default_calibration_uncertainty_deg), 0.0, 90.0,
              "deg", "Calibration uncertainty used when the calibration reports no residual.")
      .number("provisional_valid_s", EARMAG_FIELD(provisional_valid_s), 0.0, 1e6, "s",
              "Headings from a usable PROVISIONAL calibration are valid this long, then wait for its commit (0: until then).")
      .number("max_tilt_deg", EARMAG_FIELD(rules.max_tilt_deg), 10.0, 89.0, "deg",
              "Beyond this angle between the x axis and the horizontal, heading is undefined (invalid).")
      .host_group(domain::kLimitsBlock, EARMAG_FIELD(limits), domain::field_limit_params<domain::SampleLimits>())
      .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
               "Bound on tracked devices; samples of further devices are rejected (too_many_devices).")
      .number("device_idle_timeout_s", EARMAG_FIELD(device_idle_timeout_s), 1, 1e7, "s",
              "When the device table is full, a device silent this long makes room for a new one.")
      .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<StageOptions>())
      .integer("time_reset_after", EARMAG_FIELD(time_reset_after), 2, 100000, "",
               "After this many samples in a row going backwards, the device's clock is taken as reset.")
      .number("orientation_period_s", EARMAG_FIELD(orientation_period_s), 0.0, 60.0, "s",
              "At most one orientation message per device per this period (0: one per IMU batch).");
}

// The ports both plugins declare.
inline constexpr earmag_port_decl kHeadingSlotInputs[] = {
    {"raw/mag", "earmag::msg::MagBatch", "raw magnetometer batches per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "accelerometer + gyroscope batches per device"},
    {"calibration", "earmag::msg::Calibration", "latest calibration per device"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts"},
    {"calibration/interference", "earmag::msg::InterferenceModel",
     "the radio/audio interference model per device, subtracted while the buds play"},
};
inline constexpr earmag_port_decl kHeadingSlotOutputs[] = {
    {"heading", "earmag::msg::HeadingBatch",
     "calibrated heading per magnetometer sample, one batch per magnetometer batch"},
    {"orientation", "earmag::msg::Orientation", "attitude per device (at most one per orientation_period_s)"},
};

// Reads the options from Schema, subscribes the stage to its inputs and
// publishes headings and orientations: the same plugin for both estimators,
// which differ only in their schema (its defaults choose the estimator).
template <const sdk::ParamSchema<StageOptions>& Schema>
class HeadingSlotPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const StageOptions o = Schema.read(p);
    ctx_ = &ctx;
    stage_ = std::make_unique<HeadingStage>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::HeadingBatch>("heading");
    orientation_ = ctx.advertise<msg::Orientation>("orientation");
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      if (auto att = stage_->on_imu(m, ctx_->now_ns())) orientation_.publish(*att);
    });
    ctx.subscribe<msg::Calibration>("calibration", [this](const msg::Calibration& m, const sdk::SampleInfo&) {
      stage_->on_calibration(m, ctx_->now_ns());
    });
    ctx.subscribe<msg::CalibrationHealth>("calibration/health",
                                          [this](const msg::CalibrationHealth& m, const sdk::SampleInfo&) {
                                            stage_->on_health(m, ctx_->now_ns());
                                          });
    ctx.subscribe<msg::InterferenceModel>("calibration/interference",
                                          [this](const msg::InterferenceModel& m, const sdk::SampleInfo&) {
                                            stage_->on_interference(m, ctx_->now_ns());
                                          });
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      // One message per packet, not per sample: a DDS write and its delivery
      // to every reader cost more than the heading (docs/performance.md).
      batch_.headings().clear();
      stage_->on_mag(m, ctx_->now_ns(), batch_.headings());
      if (batch_.headings().empty()) return;
      batch_.device_id(m.device_id());
      batch_.user_id(m.user_id());
      batch_.receive_time_ns(batch_.headings().front().receive_time_ns());
      out_.publish(batch_);
    });
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<HeadingStage> stage_;
  sdk::Publisher<msg::HeadingBatch> out_;
  msg::HeadingBatch batch_;  // reused: its sequence keeps its storage
  sdk::Publisher<msg::Orientation> orientation_;
};

}  // namespace earmag::heading
