// The `reference_checks` stage plugin: alignment candidates + raw earbud data ->
// calibration references (accepted or rejected with the reason). The checks
// live in reference_checks_stage.h; this file declares parameters and ports
// and wires the stage to the host.
#include "earmag/domain/host_settings.h"
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "reference_checks_stage.h"

#include <memory>

namespace earmag::reference_checks {
namespace {

// How often candidates are checked against their timeout: a tenth of the
// smallest allowed timeout, so a verdict is at most 10 % late.
constexpr int64_t kTickNs = 20'000'000;

// The stage's options and the site its expected field is computed for.
struct PluginOptions : StageOptions {
  wmm::Site site;
};

const sdk::ParamSchema<PluginOptions> kParams =
    sdk::ParamSchema<PluginOptions>()
        .host_group(domain::kSiteBlock, EARMAG_FIELD(site), wmm::site_params())
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::field_limit_params<PluginOptions>())
        .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<PluginOptions>())
        .number("field_tolerance", EARMAG_FIELD(field_tolerance), 0.01, 10.0, "",
                "Relative tolerance of the phone's |B| around the WMM total intensity (REJECT_FIELD_MAGNITUDE).")
        .number("max_screen_roll_deg", EARMAG_FIELD(max_screen_roll_deg), 1.0, 179.0, "deg",
                "Portrait: the phone's gravity within this angle of the screen's up axis, in the screen plane; beyond it |g_x| dominates (REJECT_LANDSCAPE).")
        .number("max_flat_tilt_deg", EARMAG_FIELD(max_flat_tilt_deg), 10.0, 90.0, "deg",
                "A phone tilted further from vertical lies flat: portrait cannot be told (REJECT_LANDSCAPE).")
        .number("max_phone_accuracy_deg", EARMAG_FIELD(max_phone_accuracy_deg), 0.0, 360.0, "deg",
                "A reported phone heading accuracy above this is rejected (REJECT_PHONE_ACCURACY); unknown passes.")
        .number("max_phone_spread_deg", EARMAG_FIELD(max_phone_spread_deg), 0.0, 180.0, "deg",
                "Phone heading spread (circular std) over the window above this: the phone moved (REJECT_PHONE_ACCURACY).")
        .integer("min_mag_samples", EARMAG_FIELD(min_mag_samples), 1, 100000, "",
                "Earbud magnetometer samples needed in the window (REJECT_TOO_FEW_SAMPLES).")
        .integer("min_imu_samples", EARMAG_FIELD(min_imu_samples), 1, 100000, "",
                "Earbud IMU samples needed in the window (REJECT_TOO_FEW_SAMPLES).")
        .number("max_gyro_radps", EARMAG_FIELD(max_gyro_radps), 0.01, 35.0, "rad/s",
                "Largest earbud |gyro| allowed in the window; a walking head bob peaks near 0.2 rad/s, a head turn near 2 rad/s (REJECT_HEAD_MOVEMENT).")
        .number("max_mag_heading_change_deg", EARMAG_FIELD(max_mag_heading_change_deg), 0.1, 180.0, "deg",
                "Largest change of the raw earbud field over the window, as the yaw that would cause it (REJECT_HEAD_MOVEMENT).")
        .number("mag_smoothing_s", EARMAG_FIELD(mag_smoothing_s), 0.0, 1.0, "s",
                "Boxcar smoothing of the field before measuring its change (noise, radio noise, speaker tone).")
        .number("interference_settle_s", EARMAG_FIELD(interference_settle_s), 0.0, 600.0, "s",
                "With an identified interference model and before the bud's first committed calibration, samples taken while streaming are compensated and count as quiet this long after audio started or stopped (the transient settled).")
        .choice("radio_policy", EARMAG_FIELD(radio_policy),
                {{"reject", RadioPolicy::kReject}, {"accept", RadioPolicy::kAccept}, {"flag", RadioPolicy::kFlag}},
                "Radio/audio active during the window: reject (REJECT_RADIO_ACTIVE), accept, or flag (accepted with radio_active = true).")
        .number("gravity_half_window_s", EARMAG_FIELD(gravity_half_window_s), 0.0, 4.5, "s",
                "A reference's up direction averages the accelerometer up to this long either side of it (what has arrived), rotated into one body frame by the gyro: a walk's steps cancel out (0 = the window's own mean).")
        .number("gravity_max_gap_s", EARMAG_FIELD(gravity_max_gap_s), 0.001, 10.0, "s",
                "An IMU gap longer than this ends the span of the up direction (the rotation across it is unknown).")
        .flag("use_orientation", EARMAG_FIELD(use_orientation),
              "Take a reference's up direction from the heading stage's attitude (topic orientation) when it covers the reference's time; otherwise from the accelerometer span above.")
        .number("orientation_max_gap_s", EARMAG_FIELD(orientation_max_gap_s), 0.01, 10.0, "s",
                "The two orientations around a reference's time may be at most this far apart.")
        .number("timeout_s", EARMAG_FIELD(timeout_s), 0.2, 60.0, "s",
                "After a candidate arrived (host clock), buds whose samples do not reach the window end are judged with what is there.")
        .number("max_window_s", EARMAG_FIELD(max_window_s), 0.01, 60.0, "s",
                "A candidate window longer than this is ill-formed (REJECT_INVALID_INPUT).")
        .number("buffer_s", EARMAG_FIELD(mag_buffer.keep_s), 1.0, 600.0, "s",
                "Raw samples kept per device and stream; older windows are REJECT_STALE.")
        .integer("max_buffer_samples", EARMAG_FIELD(mag_buffer.max_samples), 16, 10000000, "",
                "Hard bound on the samples kept per device and stream, whatever the rate.")
        .integer("max_devices", EARMAG_FIELD(max_devices), 1, 1000000, "",
                "Bound on tracked devices; data of further devices are rejected (too_many_devices).")
        .integer("max_users", EARMAG_FIELD(max_users), 1, 1000000, "",
                "Bound on tracked users; candidates of further users are rejected (too_many_users).")
        .number("device_idle_timeout_s", EARMAG_FIELD(device_idle_timeout_s), 1.0, 1e7, "s",
                "A bud silent this long gets no more references; in a full table it makes room.")
        .integer("max_pending_per_user", EARMAG_FIELD(max_pending_per_user), 1, 10000, "",
                "Candidates awaiting earbud data per user; more are rejected (too_many_pending_candidates).")
        .number("max_accel_mps2", EARMAG_FIELD(max_accel_mps2), 10.0, 10000.0, "m/s^2",
                "Earbud IMU samples with |accel| beyond this are rejected.")
        .number("max_gyro_range_radps", EARMAG_FIELD(max_gyro_range_radps), 1.0, 1000.0, "rad/s",
                "Earbud IMU samples with |gyro| beyond this are rejected.")
        .integer("time_reset_after", EARMAG_FIELD(mag_buffer.time_reset_after), 2, 100000, "",
                "After this many samples in a row going backwards, the device's clock is taken as reset.");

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
    PluginOptions o = kParams.read(p);
    // One set of buffer parameters for both sensors' windows.
    o.imu_buffer.keep_s = o.mag_buffer.keep_s;
    o.imu_buffer.max_samples = o.mag_buffer.max_samples;
    o.imu_buffer.time_reset_after = o.mag_buffer.time_reset_after;
    auto field = FieldReference::create(o.site.location.latitude_deg, o.site.location.longitude_deg,
                                        o.site.location.altitude_km, o.site.decimal_year);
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
