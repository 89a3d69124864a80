// The `reference_checks` stage plugin: alignment candidates + raw earbud data ->
// calibration references (accepted or rejected with the reason). The checks
// live in reference_checks_stage.h; this file declares parameters and ports
// and wires the stage to the host.
#include "earmag/plugin.hpp"
#include "reference_checks_stage.h"

#include <memory>

namespace earmag::reference_checks {
namespace {

// How often candidates are checked against their timeout: a tenth of the
// smallest allowed timeout, so a verdict is at most 10 % late.
constexpr int64_t kTickNs = 20'000'000;

const earmag_param_decl kParams[] = {
    {"latitude_deg", EARMAG_PARAM_DOUBLE, "52.2", -90.0, 90.0, "deg",
     "Gateway latitude (WGS-84, north positive) for the World Magnetic Model field."},
    {"longitude_deg", EARMAG_PARAM_DOUBLE, "0.12", -180.0, 180.0, "deg",
     "Gateway longitude (east positive)."},
    {"altitude_km", EARMAG_PARAM_DOUBLE, "0", -1.0, 850.0, "km",
     "Gateway height above the WGS-84 ellipsoid."},
    {"decimal_year", EARMAG_PARAM_DOUBLE, "0", 0.0, 2030.0, "year",
     "Date of the WMM field (e.g. 2026.5); 0 = each candidate's own time. A fixed date must lie "
     "in WMM2025's validity (2025.0-2030.0)."},
    {"field_tolerance", EARMAG_PARAM_DOUBLE, "0.25", 0.01, 10.0, "",
     "Relative tolerance of the phone's |B| around the WMM total intensity (REJECT_FIELD_MAGNITUDE)."},
    {"max_screen_roll_deg", EARMAG_PARAM_DOUBLE, "45", 1.0, 179.0, "deg",
     "Portrait: the phone's gravity within this angle of the screen's up axis, in the screen "
     "plane; beyond it |g_x| dominates (REJECT_LANDSCAPE)."},
    {"max_flat_tilt_deg", EARMAG_PARAM_DOUBLE, "80", 10.0, 90.0, "deg",
     "A phone tilted further from vertical lies flat: portrait cannot be told (REJECT_LANDSCAPE)."},
    {"max_phone_accuracy_deg", EARMAG_PARAM_DOUBLE, "15", 0.0, 360.0, "deg",
     "A reported phone heading accuracy above this is rejected (REJECT_PHONE_ACCURACY); unknown passes."},
    {"max_phone_spread_deg", EARMAG_PARAM_DOUBLE, "5", 0.0, 180.0, "deg",
     "Phone heading spread (circular std) over the window above this: the phone moved "
     "(REJECT_PHONE_ACCURACY)."},
    {"min_mag_samples", EARMAG_PARAM_INT, "8", 1, 100000, "",
     "Earbud magnetometer samples needed in the window (REJECT_TOO_FEW_SAMPLES)."},
    {"min_imu_samples", EARMAG_PARAM_INT, "5", 1, 100000, "",
     "Earbud IMU samples needed in the window (REJECT_TOO_FEW_SAMPLES)."},
    {"max_gyro_radps", EARMAG_PARAM_DOUBLE, "0.5", 0.01, 35.0, "rad/s",
     "Largest earbud |gyro| allowed in the window; a walking head bob peaks near 0.2 rad/s, a "
     "head turn near 2 rad/s (REJECT_HEAD_MOVEMENT)."},
    {"max_mag_heading_change_deg", EARMAG_PARAM_DOUBLE, "20", 0.1, 180.0, "deg",
     "Largest change of the raw earbud field over the window, as the yaw that would cause it "
     "(REJECT_HEAD_MOVEMENT)."},
    {"mag_smoothing_s", EARMAG_PARAM_DOUBLE, "0.05", 0.0, 1.0, "s",
     "Boxcar smoothing of the field before measuring its change (noise, radio noise, speaker tone)."},
    {"interference_settle_s", EARMAG_PARAM_DOUBLE, "10", 0.0, 600.0, "s",
     "With an identified interference model and before the bud's first committed calibration, samples taken while streaming are "
     "compensated and count as quiet this long after audio started or stopped (the transient settled)."},
    {"radio_policy", EARMAG_PARAM_STRING, "reject", 1, 0, "",
     "Radio/audio active during the window: reject (REJECT_RADIO_ACTIVE) | accept | flag "
     "(accepted with radio_active = true)."},
    {"gravity_half_window_s", EARMAG_PARAM_DOUBLE, "2.0", 0.0, 4.5, "s",
     "A reference's up direction averages the accelerometer up to this long either side of it (what "
     "has arrived), rotated into one body frame by the gyro: a walk's steps cancel out (0 = the "
     "window's own mean)."},
    {"gravity_max_gap_s", EARMAG_PARAM_DOUBLE, "0.25", 0.001, 10.0, "s",
     "An IMU gap longer than this ends the span of the up direction (the rotation across it is unknown)."},
    {"use_orientation", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Take a reference's up direction from the heading stage's attitude (topic orientation) when it "
     "covers the reference's time; otherwise from the accelerometer span above."},
    {"orientation_max_gap_s", EARMAG_PARAM_DOUBLE, "0.25", 0.01, 10.0, "s",
     "The two orientations around a reference's time may be at most this far apart."},
    {"timeout_s", EARMAG_PARAM_DOUBLE, "2.0", 0.2, 60.0, "s",
     "After a candidate arrived (host clock), buds whose samples do not reach the window end "
     "are judged with what is there."},
    {"max_window_s", EARMAG_PARAM_DOUBLE, "5", 0.01, 60.0, "s",
     "A candidate window longer than this is ill-formed (REJECT_INVALID_INPUT)."},
    {"buffer_s", EARMAG_PARAM_DOUBLE, "10", 1.0, 600.0, "s",
     "Raw samples kept per device and stream; older windows are REJECT_STALE."},
    {"max_buffer_samples", EARMAG_PARAM_INT, "2048", 16, 10000000, "",
     "Hard bound on the samples kept per device and stream, whatever the rate."},
    {"max_devices", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked devices; data of further devices are rejected (too_many_devices)."},
    {"max_users", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked users; candidates of further users are rejected (too_many_users)."},
    {"device_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e7, "s",
     "A bud silent this long gets no more references; in a full table it makes room."},
    {"max_pending_per_user", EARMAG_PARAM_INT, "16", 1, 10000, "",
     "Candidates awaiting earbud data per user; more are rejected (too_many_pending_candidates)."},
    {"max_field_ut", EARMAG_PARAM_DOUBLE, "1000", 10.0, 100000.0, "uT",
     "Earbud magnetometer samples with a component beyond this are rejected as not a reading."},
    {"max_accel_mps2", EARMAG_PARAM_DOUBLE, "160", 10.0, 10000.0, "m/s^2",
     "Earbud IMU samples with |accel| beyond this are rejected."},
    {"max_gyro_range_radps", EARMAG_PARAM_DOUBLE, "35", 1.0, 1000.0, "rad/s",
     "Earbud IMU samples with |gyro| beyond this are rejected."},
    {"max_clock_skew_s", EARMAG_PARAM_DOUBLE, "600", 1.0, 1e9, "s",
     "Samples and candidates whose time is further than this from the host clock are rejected."},
    {"time_reset_after", EARMAG_PARAM_INT, "40", 2, 100000, "",
     "After this many samples in a row going backwards, the device's clock is taken as reset."},
};

const earmag_port_decl kInputs[] = {
    {"alignment/candidate", "earmag::msg::AlignmentCandidate", "moments the user faces the phone"},
    {"raw/mag", "earmag::msg::MagBatch", "raw earbud magnetometer batches per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "earbud accelerometer + gyroscope batches per device"},
    {"orientation", "earmag::msg::Orientation", "the heading stage's attitude per device (up direction)"},
    {"calibration/interference", "earmag::msg::InterferenceModel",
     "the radio/audio model per device: streaming samples are compensated and count as quiet"},
    {"calibration", "earmag::msg::Calibration", "whether a bud has had a committed calibration (compensated "
     "streaming samples count only before the first)"},
};

const earmag_port_decl kOutputs[] = {
    {"calibration/reference", "earmag::msg::CalibrationReference",
     "one per candidate and earbud: accepted, or rejected with the reason"},
};

class ReferenceChecksPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    StageOptions o;
    o.field_tolerance = p.get_double("field_tolerance");
    o.max_screen_roll_deg = p.get_double("max_screen_roll_deg");
    o.max_flat_tilt_deg = p.get_double("max_flat_tilt_deg");
    o.max_phone_accuracy_deg = p.get_double("max_phone_accuracy_deg");
    o.max_phone_spread_deg = p.get_double("max_phone_spread_deg");
    o.min_mag_samples = static_cast<uint32_t>(p.get_int("min_mag_samples"));
    o.min_imu_samples = static_cast<uint32_t>(p.get_int("min_imu_samples"));
    o.max_gyro_radps = p.get_double("max_gyro_radps");
    o.max_mag_heading_change_deg = p.get_double("max_mag_heading_change_deg");
    o.mag_smoothing_s = p.get_double("mag_smoothing_s");
    o.interference_settle_s = p.get_double("interference_settle_s");
    auto policy = parse_radio_policy(p.get_string("radio_policy"));
    if (!policy) throw sdk::ConfigError("reference_checks: " + policy.error().message);
    o.radio_policy = *policy;
    o.gravity_half_window_s = p.get_double("gravity_half_window_s");
    o.gravity_max_gap_s = p.get_double("gravity_max_gap_s");
    o.use_orientation = p.get_bool("use_orientation");
    o.orientation_max_gap_s = p.get_double("orientation_max_gap_s");
    o.timeout_s = p.get_double("timeout_s");
    o.max_window_s = p.get_double("max_window_s");
    o.mag_buffer.keep_s = o.imu_buffer.keep_s = p.get_double("buffer_s");
    o.mag_buffer.max_samples = o.imu_buffer.max_samples = static_cast<uint32_t>(p.get_int("max_buffer_samples"));
    o.mag_buffer.time_reset_after = o.imu_buffer.time_reset_after =
        static_cast<uint32_t>(p.get_int("time_reset_after"));
    o.max_devices = static_cast<uint32_t>(p.get_int("max_devices"));
    o.max_users = static_cast<uint32_t>(p.get_int("max_users"));
    o.device_idle_timeout_s = p.get_double("device_idle_timeout_s");
    o.max_pending_per_user = static_cast<uint32_t>(p.get_int("max_pending_per_user"));
    o.max_field_ut = p.get_double("max_field_ut");
    o.max_accel_mps2 = p.get_double("max_accel_mps2");
    o.max_gyro_range_radps = p.get_double("max_gyro_range_radps");
    o.max_clock_skew_s = p.get_double("max_clock_skew_s");
    auto field = FieldReference::create(p.get_double("latitude_deg"), p.get_double("longitude_deg"),
                                        p.get_double("altitude_km"), p.get_double("decimal_year"));
    if (!field) throw sdk::ConfigError("reference_checks: " + field.error().message);
    ctx_ = &ctx;
    stage_ = std::make_unique<ReferenceChecksStage>(o, std::move(*field), [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::CalibrationReference>("calibration/reference");
    ctx.subscribe<msg::AlignmentCandidate>(
        "alignment/candidate", [this](const msg::AlignmentCandidate& m, const sdk::SampleInfo&) {
          publish(stage_->on_candidate(m, ctx_->now_ns()));
        });
    ctx.subscribe<msg::MagBatch>("raw/mag", [this](const msg::MagBatch& m, const sdk::SampleInfo&) {
      publish(stage_->on_mag(m, ctx_->now_ns()));
    });
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      publish(stage_->on_imu(m, ctx_->now_ns()));
    });
    ctx.subscribe<msg::Orientation>("orientation", [this](const msg::Orientation& m, const sdk::SampleInfo&) {
      publish(stage_->on_orientation(m, ctx_->now_ns()));
    });
    ctx.subscribe<msg::InterferenceModel>(
        "calibration/interference", [this](const msg::InterferenceModel& m, const sdk::SampleInfo&) {
          stage_->on_interference(m, ctx_->now_ns());
        });
    ctx.subscribe<msg::Calibration>("calibration", [this](const msg::Calibration& m, const sdk::SampleInfo&) {
      stage_->on_calibration(m, ctx_->now_ns());
    });
    ctx.every(kTickNs, [this](int64_t now) { publish(stage_->tick(now)); });
  }

 private:
  void publish(const std::vector<msg::CalibrationReference>& rs) {
    for (const auto& r : rs) out_.publish(r);
  }

  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<ReferenceChecksStage> stage_;
  sdk::Publisher<msg::CalibrationReference> out_;
};

}  // namespace
}  // namespace earmag::reference_checks

EARMAG_PLUGIN(earmag::reference_checks::ReferenceChecksPlugin, "reference_checks", "1.0.0",
              "Checks each alignment candidate against each earbud's data (paper IV-C: field magnitude vs "
              "WMM, portrait, head still, enough samples, radio, phone accuracy) and publishes one "
              "calibration reference per bud, accepted or rejected with the reason.",
              earmag::reference_checks::kParams, earmag::reference_checks::kInputs,
              earmag::reference_checks::kOutputs)
