// The `drift_monitor` stage plugin: raw IMU + heading + calibration +
// references (+ raw magnetometer) -> calibration/health per device. The rules
// live in drift_monitor.h; this file declares parameters and ports and wires
// the monitor to the host.
#include "drift_monitor.h"
#include "earmag/plugin.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

namespace earmag::drift {
namespace {

const earmag_param_decl kParams[] = {
    // Gyro vs magnetometer windows.
    {"window_s", EARMAG_PARAM_DOUBLE, "3.0", 1.0, 20.0, "s",
     "Length of the sliding windows comparing gyro yaw with the heading change."},
    {"hop_s", EARMAG_PARAM_DOUBLE, "0.25", 0.05, 5.0, "s", "Spacing of window end times."},
    {"block_s", EARMAG_PARAM_DOUBLE, "0.5", 0.05, 5.0, "s",
     "Windows are cut into blocks this long and compared block by block (averages out noise)."},
    {"abs_threshold_deg", EARMAG_PARAM_DOUBLE, "5.0", 0.5, 90.0, "deg",
     "Absolute part of the tolerated gyro/magnetometer discrepancy per window."},
    {"gyro_bias_allowance_dps", EARMAG_PARAM_DOUBLE, "0.75", 0.0, 10.0, "deg/s",
     "Residual gyro bias tolerated, times the window length, on top of the absolute part."},
    {"rel_threshold", EARMAG_PARAM_DOUBLE, "0.05", 0.0, 1.0, "",
     "Relative part of the tolerance, times the rotation in the window (gyro scale, residuals)."},
    {"min_rotation_deg", EARMAG_PARAM_DOUBLE, "15", 1.0, 180.0, "deg",
     "A window is evidence of a good calibration only if the head turned at least this much."},
    {"good_fraction", EARMAG_PARAM_DOUBLE, "0.4", 0.05, 1.0, "",
     "A turning window is good when its discrepancy stays within this fraction of the tolerance."},
    {"suspect_windows", EARMAG_PARAM_INT, "3", 1, 1000, "",
     "Bad windows in one episode that make the calibration SUSPECT."},
    {"invalid_windows", EARMAG_PARAM_INT, "6", 1, 1000, "",
     "Bad windows since the last good one that make a SUSPECT calibration INVALID."},
    {"provisional_invalid_windows", EARMAG_PARAM_INT, "1", 1, 1000, "",
     "Bad windows in one episode that make a PROVISIONAL calibration (one reference, a restored prior) "
     "INVALID at once: nothing confirmed it yet."},
    {"confirm_span_deg", EARMAG_PARAM_DOUBLE, "120", 10.0, 360.0, "deg",
     "One continuous turn of this much yaw in good windows confirms a PROVISIONAL calibration "
     "(CalibrationHealth.confirmed); the heading stage keeps trusting it."},
    {"suspect_timeout_s", EARMAG_PARAM_DOUBLE, "3.0", 0.0, 3600.0, "s",
     "SUSPECT (from the gyro check) for this long without a clearing turn becomes INVALID; 0: never."},
    {"recover_windows", EARMAG_PARAM_INT, "4", 1, 1000, "",
     "Good windows in a row needed to return to VALID."},
    {"recover_span_deg", EARMAG_PARAM_DOUBLE, "120", 0.0, 360.0, "deg",
     "Yaw the good windows of one run must span to return to VALID."},
    {"gyro_recovers_invalid", EARMAG_PARAM_BOOL, "false", 1, 0, "",
     "Let gyro agreement lift INVALID too (otherwise only SUSPECT; INVALID waits for a new version)."},
    {"bias_time_constant_s", EARMAG_PARAM_DOUBLE, "30", 0.0, 3600.0, "s",
     "Time constant of the gyro yaw-bias estimate learnt while the head is still; 0 disables it."},
    {"max_bias_dps", EARMAG_PARAM_DOUBLE, "2.0", 0.0, 20.0, "deg/s", "Bound on the estimated gyro yaw bias."},
    // Jumps.
    {"jump_window_s", EARMAG_PARAM_DOUBLE, "1.0", 0.2, 10.0, "s",
     "Length of the short windows that look for heading or field steps."},
    {"jump_threshold_deg", EARMAG_PARAM_DOUBLE, "6.0", 0.5, 180.0, "deg",
     "Heading step with no gyro rotation that is an offset jump."},
    {"jump_max_rotation_deg", EARMAG_PARAM_DOUBLE, "5.0", 0.1, 90.0, "deg",
     "A short window counts for jumps only if the gyro's total rotation in it stays below this."},
    {"magnitude_step_ut", EARMAG_PARAM_DOUBLE, "3.0", 0.0, 1000.0, "uT",
     "Step of the calibrated field magnitude with no rotation that is an offset jump; 0 disables it."},
    {"jump_windows", EARMAG_PARAM_INT, "3", 1, 100, "",
     "Consecutive short windows showing a step before it is taken as a jump."},
    // Phone vs earbud.
    {"phone_threshold_deg", EARMAG_PARAM_DOUBLE, "10", 1.0, 180.0, "deg",
     "Phone vs earbud heading difference at an accepted reference beyond which the calibration is INVALID."},
    {"phone_confirm_deg", EARMAG_PARAM_DOUBLE, "5", 0.0, 180.0, "deg",
     "Difference within which a reference confirms the calibration VALID."},
    {"residual_factor", EARMAG_PARAM_DOUBLE, "1.0", 0.0, 10.0, "",
     "Both phone limits grow by this times the calibration's RMS residual."},
    {"reference_window_s", EARMAG_PARAM_DOUBLE, "0.5", 0.02, 10.0, "s",
     "Headings within this window centred on the reference time are averaged for the check."},
    {"history_s", EARMAG_PARAM_DOUBLE, "15", 1.0, 600.0, "s",
     "How long headings are kept for references that arrive late."},
    // Gaps and radio.
    {"gap_suspect_s", EARMAG_PARAM_DOUBLE, "3", 0.0, 3600.0, "s",
     "A device silent this long comes back SUSPECT; 0 disables."},
    {"gap_invalid_s", EARMAG_PARAM_DOUBLE, "10", 0.0, 3600.0, "s",
     "A device silent this long (charging case) comes back INVALID until confirmed; 0 disables."},
    {"use_orientation", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Measure the gyro's yaw about the heading stage's up direction (topic orientation) while one is "
     "fresh, instead of the monitor's own gravity estimate."},
    {"invalidate_on_audio_change", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Audio starting or stopping (or the radio starting) makes the health INVALID with cause RADIO (paper III-B)."},
    {"radio_recover_s", EARMAG_PARAM_DOUBLE, "10", 0, 3600, "s",
     "Radio and audio quiet this long end a RADIO-cause INVALID: the interference offset has returned."},
    // Field level.
    {"field_drift_window_s", EARMAG_PARAM_DOUBLE, "4", 0.5, 5.0, "s", "Averaging window of the calibrated |B|."},
    {"field_drift_hold_s", EARMAG_PARAM_DOUBLE, "3", 0.0, 600.0, "s",
     "How long the field must stay out of field_drift_ut before the verdict (a passing magnet is the step detector's)."},
    {"field_drift_ut", EARMAG_PARAM_DOUBLE, "2.5", 0.0, 1000.0, "uT",
     "Calibrated |B| or vertical component further than this from their values over the calibration's first "
     "field_baseline_s for field_drift_hold_s makes it INVALID (cause MAGNITUDE): a creep; 0 disables."},
    {"field_baseline_s", EARMAG_PARAM_DOUBLE, "20", 1.0, 3600.0, "s",
     "Interference-free time over which a calibration version's own |B| and vertical component are learnt."},
    {"max_gap_s", EARMAG_PARAM_DOUBLE, "0.5", 0.02, 10.0, "s",
     "A longer gap in IMU or heading samples restarts the window series."},
    // Gravity estimate for the yaw axis.
    {"gravity_time_constant_s", EARMAG_PARAM_DOUBLE, "0.5", 0.01, 10.0, "s",
     "Time constant with which the accelerometer corrects the gyro-propagated up direction."},
    {"accel_tolerance_mps2", EARMAG_PARAM_DOUBLE, "1.5", 0.0, 20.0, "m/s^2",
     "The accelerometer corrects the up direction only when | |a| - g | is below this."},
    // Publication and bookkeeping.
    {"publish_period_s", EARMAG_PARAM_DOUBLE, "1.0", 0.05, 3600.0, "s",
     "Health of every device with a calibration is republished this often (besides on changes)."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10.0, 100000.0, "uT",
     "Magnetometer samples with a component beyond this are rejected as not a reading."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; samples of further devices are rejected (too_many_devices)."},
    {"device_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e7, "s",
     "A device silent this long is no longer published, and makes room when the table is full."},
    {"time_reset_after", EARMAG_PARAM_INT, "40", 2, 100000, "",
     "After this many samples in a row going backwards, the device's clock is taken as reset."},
};

const earmag_port_decl kInputs[] = {
    {"raw/imu", "earmag::msg::ImuBatch", "gyro (yaw rotation) and accelerometer (up axis) per device"},
    {"raw/mag", "earmag::msg::MagBatch",
     "raw field (calibrated magnitude for step detection) and the radio/audio flags"},
    {"heading", "earmag::msg::Heading", "per-device headings, valid or not"},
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
    MonitorOptions o;
    o.yaw.window_s = p.get_double("window_s");
    o.yaw.hop_s = p.get_double("hop_s");
    o.yaw.edge_s = p.get_double("block_s");
    o.yaw.jump_window_s = p.get_double("jump_window_s");
    o.yaw.jump_edge_s = std::min(o.yaw.edge_s, o.yaw.jump_window_s / 4);
    o.yaw.max_gap_s = p.get_double("max_gap_s");
    o.yaw.bias_time_constant_s = p.get_double("bias_time_constant_s");
    o.yaw.max_bias_dps = p.get_double("max_bias_dps");
    o.yaw.gravity.time_constant_s = p.get_double("gravity_time_constant_s");
    o.yaw.gravity.accel_tolerance_mps2 = p.get_double("accel_tolerance_mps2");
    if (o.yaw.edge_s * 2 > o.yaw.window_s)
      throw sdk::ConfigError("block_s must be at most half of window_s");
    o.abs_threshold_deg = p.get_double("abs_threshold_deg");
    o.gyro_bias_allowance_dps = p.get_double("gyro_bias_allowance_dps");
    o.rel_threshold = p.get_double("rel_threshold");
    o.min_rotation_deg = p.get_double("min_rotation_deg");
    o.good_fraction = p.get_double("good_fraction");
    o.suspect_windows = static_cast<uint32_t>(p.get_int("suspect_windows"));
    o.invalid_windows = static_cast<uint32_t>(p.get_int("invalid_windows"));
    o.provisional_invalid_windows = static_cast<uint32_t>(p.get_int("provisional_invalid_windows"));
    o.confirm_span_deg = p.get_double("confirm_span_deg");
    o.suspect_timeout_s = p.get_double("suspect_timeout_s");
    o.recover_windows = static_cast<uint32_t>(p.get_int("recover_windows"));
    o.recover_span_deg = p.get_double("recover_span_deg");
    o.gyro_recovers_invalid = p.get_bool("gyro_recovers_invalid");
    o.jump_threshold_deg = p.get_double("jump_threshold_deg");
    o.jump_max_rotation_deg = p.get_double("jump_max_rotation_deg");
    o.magnitude_step_ut = p.get_double("magnitude_step_ut");
    o.jump_windows = static_cast<uint32_t>(p.get_int("jump_windows"));
    o.phone_threshold_deg = p.get_double("phone_threshold_deg");
    o.phone_confirm_deg = p.get_double("phone_confirm_deg");
    if (o.phone_confirm_deg > o.phone_threshold_deg)
      throw sdk::ConfigError("phone_confirm_deg must not exceed phone_threshold_deg");
    o.residual_factor = p.get_double("residual_factor");
    o.reference_window_s = p.get_double("reference_window_s");
    o.history_s = p.get_double("history_s");
    o.gap_suspect_s = p.get_double("gap_suspect_s");
    o.gap_invalid_s = p.get_double("gap_invalid_s");
    o.invalidate_on_audio_change = p.get_bool("invalidate_on_audio_change");
    o.use_orientation = p.get_bool("use_orientation");
    o.radio_recover_s = p.get_double("radio_recover_s");
    o.field_drift_window_s = p.get_double("field_drift_window_s");
    o.field_drift_hold_s = p.get_double("field_drift_hold_s");
    o.field_drift_ut = p.get_double("field_drift_ut");
    o.field_baseline_s = p.get_double("field_baseline_s");
    o.max_field_ut = p.get_double("max_field_ut");
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.device_idle_timeout_s = p.get_double("device_idle_timeout_s");
    o.time_reset_after = static_cast<uint32_t>(p.get_int("time_reset_after"));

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
    ctx.subscribe<msg::Heading>("heading", [this](const msg::Heading& m, const sdk::SampleInfo&) {
      monitor_->on_heading(m, ctx_->now_ns());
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
    ctx.every(seconds_to_ns(p.get_double("publish_period_s")), [this](int64_t now) {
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

EARMAG_PLUGIN(earmag::drift::DriftMonitorPlugin, "drift_monitor", "1.0.0",
              "Judges each earbud's current calibration between phone unlocks (gyro vs magnetometer "
              "rotation, heading and field jumps, radio changes, gaps) and at them (phone vs earbud), "
              "and publishes VALID / SUSPECT / INVALID per calibration version.",
              earmag::drift::kParams, earmag::drift::kInputs, earmag::drift::kOutputs)
