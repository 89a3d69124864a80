// The `drift_monitor` stage plugin: raw IMU + heading + calibration +
// references (+ raw magnetometer) -> calibration/health per device. The rules
// live in drift_monitor.h; this file declares parameters and ports and wires
// the monitor to the host.
#include "drift_monitor.h"
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

namespace earmag::drift {
namespace {

// The monitor's options and the plugin's own: how often every verdict is republished.
struct PluginOptions : MonitorOptions {
  double publish_period_s = 1.0;
};

const sdk::ParamSchema<PluginOptions> kParams =
    sdk::ParamSchema<PluginOptions>()
        .number("window_s", EARMAG_FIELD(yaw.window_s), 1.0, 20.0, "s",
                "Length of the sliding windows comparing gyro yaw with the heading change.")
        .number("hop_s", EARMAG_FIELD(yaw.hop_s), 0.05, 5.0, "s",
                "Spacing of window end times.")
        .number("block_s", EARMAG_FIELD(yaw.edge_s), 0.05, 5.0, "s",
                "Windows are cut into blocks this long and compared block by block (averages out noise).")
        .number("abs_threshold_deg", EARMAG_FIELD(abs_threshold_deg), 0.5, 90.0, "deg",
                "Absolute part of the tolerated gyro/magnetometer discrepancy per window.")
        .number("gyro_bias_allowance_dps", EARMAG_FIELD(gyro_bias_allowance_dps), 0.0, 10.0, "deg/s",
                "Residual gyro bias tolerated, times the window length, on top of the absolute part.")
        .number("rel_threshold", EARMAG_FIELD(rel_threshold), 0.0, 1.0, "",
                "Relative part of the tolerance, times the rotation in the window (gyro scale, residuals).")
        .number("min_rotation_deg", EARMAG_FIELD(min_rotation_deg), 1.0, 180.0, "deg",
                "A window is evidence of a good calibration only if the head turned at least this much.")
        .number("good_fraction", EARMAG_FIELD(good_fraction), 0.05, 1.0, "",
                "A turning window is good when its discrepancy stays within this fraction of the tolerance.")
        .integer("suspect_windows", EARMAG_FIELD(suspect_windows), 1, 1000, "",
                "Bad windows in one episode that make the calibration SUSPECT.")
        .integer("invalid_windows", EARMAG_FIELD(invalid_windows), 1, 1000, "",
                "Bad windows since the last good one that make a SUSPECT calibration INVALID.")
        .integer("provisional_invalid_windows", EARMAG_FIELD(provisional_invalid_windows), 1, 1000, "",
                "Bad windows in one episode that make a PROVISIONAL calibration (one reference, a restored prior) INVALID at once: nothing confirmed it yet.")
        .number("confirm_span_deg", EARMAG_FIELD(confirm_span_deg), 10.0, 360.0, "deg",
                "One continuous turn of this much yaw in good windows confirms a PROVISIONAL calibration (CalibrationHealth.confirmed); the heading stage keeps trusting it.")
        .number("suspect_timeout_s", EARMAG_FIELD(suspect_timeout_s), 0.0, 3600.0, "s",
                "SUSPECT (from the gyro check) for this long without a clearing turn becomes INVALID; 0: never.")
        .integer("recover_windows", EARMAG_FIELD(recover_windows), 1, 1000, "",
                "Good windows in a row needed to return to VALID.")
        .number("recover_span_deg", EARMAG_FIELD(recover_span_deg), 0.0, 360.0, "deg",
                "Yaw the good windows of one run must span to return to VALID.")
        .flag("gyro_recovers_invalid", EARMAG_FIELD(gyro_recovers_invalid),
              "Let gyro agreement lift INVALID too (otherwise only SUSPECT; INVALID waits for a new version).")
        .number("bias_time_constant_s", EARMAG_FIELD(yaw.bias_time_constant_s), 0.0, 3600.0, "s",
                "Time constant of the gyro yaw-bias estimate learnt while the head is still; 0 disables it.")
        .number("max_bias_dps", EARMAG_FIELD(yaw.max_bias_dps), 0.0, 20.0, "deg/s",
                "Bound on the estimated gyro yaw bias.")
        .number("jump_window_s", EARMAG_FIELD(yaw.jump_window_s), 0.2, 10.0, "s",
                "Length of the short windows that look for heading or field steps.")
        .number("jump_threshold_deg", EARMAG_FIELD(jump_threshold_deg), 0.5, 180.0, "deg",
                "Heading step with no gyro rotation that is an offset jump.")
        .number("jump_max_rotation_deg", EARMAG_FIELD(jump_max_rotation_deg), 0.1, 90.0, "deg",
                "A short window counts for jumps only if the gyro's total rotation in it stays below this.")
        .number("magnitude_step_ut", EARMAG_FIELD(magnitude_step_ut), 0.0, 1000.0, "uT",
                "Step of the calibrated field magnitude with no rotation that is an offset jump; 0 disables it.")
        .integer("jump_windows", EARMAG_FIELD(jump_windows), 1, 100, "",
                "Consecutive short windows showing a step before it is taken as a jump.")
        .number("phone_threshold_deg", EARMAG_FIELD(phone_threshold_deg), 1.0, 180.0, "deg",
                "Phone vs earbud heading difference at an accepted reference beyond which the calibration is INVALID.")
        .number("phone_confirm_deg", EARMAG_FIELD(phone_confirm_deg), 0.0, 180.0, "deg",
                "Difference within which a reference confirms the calibration VALID.")
        .number("residual_factor", EARMAG_FIELD(residual_factor), 0.0, 10.0, "",
                "Both phone limits grow by this times the calibration's RMS residual.")
        .number("reference_window_s", EARMAG_FIELD(reference_window_s), 0.02, 10.0, "s",
                "Headings within this window centred on the reference time are averaged for the check.")
        .number("history_s", EARMAG_FIELD(history_s), 1.0, 600.0, "s",
                "How long headings are kept for references that arrive late.")
        .number("gap_suspect_s", EARMAG_FIELD(gap_suspect_s), 0.0, 3600.0, "s",
                "A device silent this long comes back SUSPECT; 0 disables.")
        .number("gap_invalid_s", EARMAG_FIELD(gap_invalid_s), 0.0, 3600.0, "s",
                "A device silent this long (charging case) comes back INVALID until confirmed; 0 disables.")
        .flag("use_orientation", EARMAG_FIELD(use_orientation),
              "Measure the gyro's yaw about the heading stage's up direction (topic orientation) while one is fresh, instead of the monitor's own gravity estimate.")
        .flag("invalidate_on_audio_change", EARMAG_FIELD(invalidate_on_audio_change),
              "Audio starting or stopping (or the radio starting) makes the health INVALID with cause RADIO (paper III-B).")
        .number("radio_recover_s", EARMAG_FIELD(radio_recover_s), 0, 3600, "s",
                "Radio and audio quiet this long end a RADIO-cause INVALID: the interference offset has returned.")
        .number("field_drift_window_s", EARMAG_FIELD(field_drift_window_s), 0.5, 5.0, "s",
                "Averaging window of the calibrated |B|.")
        .number("field_drift_hold_s", EARMAG_FIELD(field_drift_hold_s), 0.0, 600.0, "s",
                "How long the field must stay out of field_drift_ut before the verdict (a passing magnet is the step detector's).")
        .number("field_drift_ut", EARMAG_FIELD(field_drift_ut), 0.0, 1000.0, "uT",
                "Calibrated |B| or vertical component further than this from their values over the calibration's first field_baseline_s for field_drift_hold_s makes it INVALID (cause MAGNITUDE): a creep; 0 disables.")
        .number("field_baseline_s", EARMAG_FIELD(field_baseline_s), 1.0, 3600.0, "s",
                "Interference-free time over which a calibration version's own |B| and vertical component are learnt.")
        .number("max_gap_s", EARMAG_FIELD(yaw.max_gap_s), 0.02, 10.0, "s",
                "A longer gap in IMU or heading samples restarts the window series.")
        .number("gravity_time_constant_s", EARMAG_FIELD(yaw.gravity.time_constant_s), 0.01, 10.0, "s",
                "Time constant with which the accelerometer corrects the gyro-propagated up direction.")
        .number("accel_tolerance_mps2", EARMAG_FIELD(yaw.gravity.accel_tolerance_mps2), 0.0, 20.0, "m/s^2",
                "The accelerometer corrects the up direction only when | |a| - g | is below this.")
        .number("publish_period_s", EARMAG_FIELD(publish_period_s), 0.05, 3600.0, "s",
                "Health of every device with a calibration is republished this often (besides on changes).")
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::field_limit_params<PluginOptions>())
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; samples of further devices are rejected (too_many_devices).")
        .number("device_idle_timeout_s", EARMAG_FIELD(device_idle_timeout_s), 1, 1e7, "s",
                "A device silent this long is no longer published, and makes room when the table is full.")
        .integer("time_reset_after", EARMAG_FIELD(time_reset_after), 2, 100000, "",
                "After this many samples in a row going backwards, the device's clock is taken as reset.")
        .rule("block_s must be at most half of window_s",
              [](const PluginOptions& o) { return o.yaw.edge_s * 2 <= o.yaw.window_s; })
        .rule("phone_confirm_deg must not exceed phone_threshold_deg",
              [](const PluginOptions& o) { return o.phone_confirm_deg <= o.phone_threshold_deg; });

const earmag_port_decl kInputs[] = {
    {"raw/imu", "earmag::msg::ImuBatch", "gyro (yaw rotation) and accelerometer (up axis) per device"},
    {"raw/mag", "earmag::msg::MagBatch",
     "raw field (calibrated magnitude for step detection) and the radio/audio flags"},
    {"heading", "earmag::msg::HeadingBatch", "per-device headings, valid or not"},
    {"calibration", "earmag::msg::Calibration", "the calibration version under judgement"},
    {"calibration/reference", "earmag::msg::CalibrationReference", "phone references: the absolute check"},
    {"orientation", "earmag::msg::Orientation", "the heading stage's attitude: the up axis of the gyro's yaw"},
    {"calibration/interference", "earmag::msg::InterferenceModel",
     "the radio/audio model: audio edges do not invalidate while it is identified"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration/health", "earmag::msg::CalibrationHealth",
     "VALID / SUSPECT / INVALID per device and calibration version, with discrepancy and reason"},
};

int64_t seconds_to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

class DriftMonitorPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    PluginOptions o = kParams.read(p);
    o.yaw.jump_edge_s = std::min(o.yaw.edge_s, o.yaw.jump_window_s / 4);  // follows from the two

    ctx_ = &ctx;
    monitor_ = std::make_unique<DriftMonitor>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::CalibrationHealth>("calibration/health");
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      monitor_->on_imu(m, ctx_->now_ns());
      flush();
    });
    ctx.subscribe<msg::Orientation>("orientation", [this](const msg::Orientation& m, const sdk::SampleInfo&) {
      monitor_->on_orientation(m, ctx_->now_ns());
    });
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      monitor_->on_mag(m, ctx_->now_ns());
      flush();
    });
    ctx.subscribe<msg::HeadingBatch>("heading", [this](const msg::HeadingBatch& m, const sdk::SampleInfo&) {
      if (!sdk::headings_match_batch(m)) {
        ctx_->reject("heading_batch_mixed_devices");
        return;
      }
      for (const auto& h : m.headings()) monitor_->on_heading(h, ctx_->now_ns());
      flush();
    });
    ctx.subscribe<msg::Calibration>("calibration",
                                    [this](const msg::Calibration& m, const sdk::SampleInfo&) {
                                      monitor_->on_calibration(m, ctx_->now_ns());
                                      flush();
                                    });
    ctx.subscribe<msg::CalibrationReference>(
        "calibration/reference", [this](const msg::CalibrationReference& m, const sdk::SampleInfo&) {
          monitor_->on_reference(m, ctx_->now_ns());
          flush();
        });
    ctx.subscribe<msg::InterferenceModel>(
        "calibration/interference", [this](const msg::InterferenceModel& m, const sdk::SampleInfo&) {
          monitor_->on_interference(m, ctx_->now_ns());
          flush();
        });
    ctx.every(seconds_to_ns(o.publish_period_s), [this](int64_t now) {
      monitor_->tick(now);
      flush();
    });
  }

 private:
  void flush() {
    for (const auto& h : monitor_->take_health()) out_.publish(h);
  }

  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<DriftMonitor> monitor_;
  sdk::Publisher<msg::CalibrationHealth> out_;
};

}  // namespace
}  // namespace earmag::drift

EARMAG_PLUGIN(earmag::drift::DriftMonitorPlugin, "drift_monitor", "2.0.0",
              "Judges each earbud's current calibration between phone unlocks (gyro vs magnetometer "
              "rotation, heading and field jumps, radio changes, gaps) and at them (phone vs earbud), "
              "and publishes VALID / SUSPECT / INVALID per calibration version.",
              earmag::drift::kParams, earmag::drift::kInputs, earmag::drift::kOutputs)
