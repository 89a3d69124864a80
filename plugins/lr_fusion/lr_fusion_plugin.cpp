// The `lr_fusion` stage plugin: left and right headings + calibration health
// (+ raw IMU for the gyro-agreement check) -> one fused heading per user. The
// rules live in lr_fusion.h; this file declares parameters and ports and
// wires the fusion to the host.
#include "earmag/plugin.hpp"
#include "lr_fusion.h"

#include <memory>

namespace earmag::fusion {
namespace {

const earmag_param_decl kParams[] = {
    {"max_skew_s", EARMAG_PARAM_DOUBLE, "0.2", 0.001, 10.0, "s",
     "The other side's latest heading is fused only if this close in time to the triggering one."},
    {"min_period_s", EARMAG_PARAM_DOUBLE, "0.0125", 0.0, 10.0, "s",
     "At most one fused heading per user per period (0: one per incoming heading)."},
    {"suspect_weight", EARMAG_PARAM_DOUBLE, "0.25", 0.0, 1.0, "",
     "Weight factor of a side whose calibration health is SUSPECT."},
    {"min_uncertainty_deg", EARMAG_PARAM_DOUBLE, "0.5", 0.01, 90.0, "deg",
     "Floor on a side's uncertainty, so one side cannot take all the weight."},
    {"flag_threshold_deg", EARMAG_PARAM_DOUBLE, "15", 1.0, 180.0, "deg",
     "Left/right disagreement (learnt bias removed) beyond which one bud may be flagged."},
    {"flag_persist_s", EARMAG_PARAM_DOUBLE, "1.0", 0.0, 600.0, "s",
     "The disagreement must last this long before a bud is flagged."},
    {"flag_max_skew_s", EARMAG_PARAM_DOUBLE, "0.05", 0.001, 10.0, "s",
     "The flag test compares only headings this close in time (a fast turn would fake a disagreement)."},
    {"unflag_threshold_deg", EARMAG_PARAM_DOUBLE, "7.5", 0.5, 180.0, "deg",
     "A flag ends when the sides agree within this ..."},
    {"unflag_persist_s", EARMAG_PARAM_DOUBLE, "3.0", 0.0, 600.0, "s", "... for this long."},
    {"gyro_window_s", EARMAG_PARAM_DOUBLE, "3.0", 1.0, 20.0, "s",
     "Window over which a bud's heading change is compared with its gyro-integrated yaw."},
    {"gyro_abs_threshold_deg", EARMAG_PARAM_DOUBLE, "5.0", 0.5, 90.0, "deg",
     "Absolute part of the tolerated heading/gyro discrepancy per window."},
    {"gyro_bias_allowance_dps", EARMAG_PARAM_DOUBLE, "0.75", 0.0, 10.0, "deg/s",
     "Residual gyro bias tolerated, times the window length."},
    {"gyro_rel_threshold", EARMAG_PARAM_DOUBLE, "0.05", 0.0, 1.0, "",
     "Relative part of the tolerance, times the rotation in the window."},
    {"gyro_memory_s", EARMAG_PARAM_DOUBLE, "10", 0.5, 600.0, "s",
     "A bud whose heading disagreed with its gyro this recently does not agree with it."},
    {"gyro_stale_s", EARMAG_PARAM_DOUBLE, "2.0", 0.1, 600.0, "s",
     "Agreement with the gyro needs a window that ended this recently (IMU and heading flowing)."},
    {"learn_bias", EARMAG_PARAM_BOOL, "true", 1, 0, "",
     "Learn the residual left-right mounting bias while both buds agree with their gyros, and remove it."},
    {"bias_time_constant_s", EARMAG_PARAM_DOUBLE, "60", 1.0, 36000.0, "s",
     "Time constant of the left-right bias estimate."},
    {"max_bias_deg", EARMAG_PARAM_DOUBLE, "10", 0.0, 45.0, "deg", "Bound on the learnt left-right bias."},
    {"max_users", EARMAG_PARAM_INT, "1024", 1, 1000000, "",
     "Bound on tracked users; headings of further users are rejected (too_many_users)."},
    {"user_idle_timeout_s", EARMAG_PARAM_DOUBLE, "600", 1, 1e7, "s",
     "When the user table is full, a user silent this long makes room for a new one."},
    {"time_reset_after", EARMAG_PARAM_INT, "40", 2, 100000, "",
     "After this many samples in a row going backwards, a device's clock is taken as reset."},
};

const earmag_port_decl kInputs[] = {
    {"heading", "earmag::msg::Heading", "per-device headings (facing direction fused)"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "gyro for the per-bud heading/gyro agreement (optional)"},
};

const earmag_port_decl kOutputs[] = {
    {"heading/fused", "earmag::msg::FusedHeading", "one heading per user, with disagreement and flagged bud"},
};

class LrFusionPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    FusionOptions o;
    o.max_skew_s = p.get_double("max_skew_s");
    o.min_period_s = p.get_double("min_period_s");
    o.suspect_weight = p.get_double("suspect_weight");
    o.min_uncertainty_deg = p.get_double("min_uncertainty_deg");
    o.flag_threshold_deg = p.get_double("flag_threshold_deg");
    o.flag_persist_s = p.get_double("flag_persist_s");
    o.flag_max_skew_s = p.get_double("flag_max_skew_s");
    o.unflag_threshold_deg = p.get_double("unflag_threshold_deg");
    o.unflag_persist_s = p.get_double("unflag_persist_s");
    if (o.unflag_threshold_deg > o.flag_threshold_deg)
      throw sdk::ConfigError("unflag_threshold_deg must not exceed flag_threshold_deg");
    o.yaw.window_s = p.get_double("gyro_window_s");
    o.yaw.jump_window_s = 0;  // fusion needs only the long windows
    o.gyro_abs_threshold_deg = p.get_double("gyro_abs_threshold_deg");
    o.gyro_bias_allowance_dps = p.get_double("gyro_bias_allowance_dps");
    o.gyro_rel_threshold = p.get_double("gyro_rel_threshold");
    o.gyro_memory_s = p.get_double("gyro_memory_s");
    o.gyro_stale_s = p.get_double("gyro_stale_s");
    o.learn_bias = p.get_bool("learn_bias");
    o.bias_time_constant_s = p.get_double("bias_time_constant_s");
    o.max_bias_deg = p.get_double("max_bias_deg");
    o.max_users = static_cast<uint32_t>(p.get_int("max_users"));
    o.user_idle_timeout_s = p.get_double("user_idle_timeout_s");
    o.time_reset_after = static_cast<uint32_t>(p.get_int("time_reset_after"));
    ctx_ = &ctx;
    fusion_ = std::make_unique<LrFusion>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::FusedHeading>("heading/fused");
    ctx.subscribe<msg::Heading>("heading", [this](const msg::Heading& m, const sdk::SampleInfo&) {
      if (auto f = fusion_->on_heading(m, ctx_->now_ns())) out_.publish(*f);
    });
    ctx.subscribe<msg::CalibrationHealth>(
        "calibration/health", [this](const msg::CalibrationHealth& m, const sdk::SampleInfo&) {
          fusion_->on_health(m, ctx_->now_ns());
        });
    ctx.subscribe<msg::ImuBatch>("raw/imu", [this](const msg::ImuBatch& m, const sdk::SampleInfo&) {
      fusion_->on_imu(m, ctx_->now_ns());
    });
  }

 private:
  sdk::Context* ctx_ = nullptr;
  std::unique_ptr<LrFusion> fusion_;
  sdk::Publisher<msg::FusedHeading> out_;
};

}  // namespace
}  // namespace earmag::fusion

EARMAG_PLUGIN(earmag::fusion::LrFusionPlugin, "lr_fusion", "1.0.0",
              "Fuses each user's left and right earbud headings (weighted circular mean, health-aware), "
              "carries on with one bud, and flags the bud that disagrees while the other agrees with its gyro.",
              earmag::fusion::kParams, earmag::fusion::kInputs, earmag::fusion::kOutputs)
