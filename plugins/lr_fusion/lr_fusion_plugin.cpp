// The `lr_fusion` stage plugin: left and right headings + calibration health
// (+ raw IMU for the gyro-agreement check) -> one fused heading per user. The
// rules live in lr_fusion.h; this file declares parameters and ports and
// wires the fusion to the host.
#include "earmag/params.hpp"
#include "earmag/plugin.hpp"
#include "lr_fusion.h"

#include <memory>

namespace earmag::fusion {
namespace {

// What the stage runs with when nothing is set; every parameter's default is read from here.
FusionOptions defaults() {
  FusionOptions o;
  o.yaw.jump_window_s = 0;  // fusion needs only the long windows
  return o;
}

const sdk::ParamSchema<FusionOptions> kParams =
    sdk::ParamSchema<FusionOptions>(defaults())
        .number("max_skew_s", EARMAG_FIELD(max_skew_s), 0.001, 10.0, "s",
                "The other side's latest heading is fused only if this close in time to the triggering one.")
        .number("min_period_s", EARMAG_FIELD(min_period_s), 0.0, 10.0, "s",
                "At most one fused heading per user per period (0: one per incoming heading).")
        .number("suspect_weight", EARMAG_FIELD(suspect_weight), 0.0, 1.0, "",
                "Weight factor of a side whose calibration health is SUSPECT.")
        .number("min_uncertainty_deg", EARMAG_FIELD(min_uncertainty_deg), 0.01, 90.0, "deg",
                "Floor on a side's uncertainty, so one side cannot take all the weight.")
        .number("flag_threshold_deg", EARMAG_FIELD(flag_threshold_deg), 1.0, 180.0, "deg",
                "Left/right disagreement (learnt bias removed) beyond which one bud may be flagged.")
        .number("flag_persist_s", EARMAG_FIELD(flag_persist_s), 0.0, 600.0, "s",
                "The disagreement must last this long before a bud is flagged.")
        .number("flag_max_skew_s", EARMAG_FIELD(flag_max_skew_s), 0.001, 10.0, "s",
                "The flag test compares only headings this close in time (a fast turn would fake a disagreement).")
        .number("unflag_threshold_deg", EARMAG_FIELD(unflag_threshold_deg), 0.5, 180.0, "deg",
                "A flag ends when the sides agree within this ...")
        .number("unflag_persist_s", EARMAG_FIELD(unflag_persist_s), 0.0, 600.0, "s",
                "... for this long.")
        .number("gyro_window_s", EARMAG_FIELD(yaw.window_s), 1.0, 20.0, "s",
                "Window over which a bud's heading change is compared with its gyro-integrated yaw.")
        .number("gyro_abs_threshold_deg", EARMAG_FIELD(gyro_abs_threshold_deg), 0.5, 90.0, "deg",
                "Absolute part of the tolerated heading/gyro discrepancy per window.")
        .number("gyro_bias_allowance_dps", EARMAG_FIELD(gyro_bias_allowance_dps), 0.0, 10.0, "deg/s",
                "Residual gyro bias tolerated, times the window length.")
        .number("gyro_rel_threshold", EARMAG_FIELD(gyro_rel_threshold), 0.0, 1.0, "",
                "Relative part of the tolerance, times the rotation in the window.")
        .number("gyro_memory_s", EARMAG_FIELD(gyro_memory_s), 0.5, 600.0, "s",
                "A bud whose heading disagreed with its gyro this recently does not agree with it.")
        .number("gyro_stale_s", EARMAG_FIELD(gyro_stale_s), 0.1, 600.0, "s",
                "Agreement with the gyro needs a window that ended this recently (IMU and heading flowing).")
        .flag("learn_bias", EARMAG_FIELD(learn_bias),
              "Learn the residual left-right mounting bias while both buds agree with their gyros, and remove it.")
        .number("bias_time_constant_s", EARMAG_FIELD(bias_time_constant_s), 1.0, 36000.0, "s",
                "Time constant of the left-right bias estimate.")
        .number("max_bias_deg", EARMAG_FIELD(max_bias_deg), 0.0, 45.0, "deg",
                "Bound on the learnt left-right bias.")
        .integer("max_users", EARMAG_FIELD(max_users), 1, 1000000, "",
                "Bound on tracked users; headings of further users are rejected (too_many_users).")
        .number("user_idle_timeout_s", EARMAG_FIELD(user_idle_timeout_s), 1, 1e7, "s",
                "When the user table is full, a user silent this long makes room for a new one.")
        .integer("time_reset_after", EARMAG_FIELD(time_reset_after), 2, 100000, "",
                "After this many samples in a row going backwards, a device's clock is taken as reset.")
        .rule("unflag_threshold_deg must not exceed flag_threshold_deg",
              [](const FusionOptions& o) { return o.unflag_threshold_deg <= o.flag_threshold_deg; });

const earmag_port_decl kInputs[] = {
    {"heading", "earmag::msg::HeadingBatch", "per-device headings (facing direction fused)"},
    {"calibration/health", "earmag::msg::CalibrationHealth", "drift monitor verdicts per device"},
    {"raw/imu", "earmag::msg::ImuBatch", "gyro for the per-bud heading/gyro agreement (optional)"},
};

const earmag_port_decl kOutputs[] = {
    {"heading/fused", "earmag::msg::FusedHeadingBatch",
     "one heading per user, with disagreement and flagged bud; a batch per heading batch"},
};

class LrFusionPlugin : public sdk::Plugin {
 public:
  void on_configure(sdk::Context& ctx, const sdk::Params& p) override {
    const FusionOptions o = kParams.read(p);
    ctx_ = &ctx;
    fusion_ = std::make_unique<LrFusion>(o, [&ctx](const char* r) { ctx.reject(r); });
    out_ = ctx.advertise<msg::FusedHeadingBatch>("heading/fused");
    ctx.subscribe<msg::HeadingBatch>("heading", [this](const msg::HeadingBatch& m, const sdk::SampleInfo&) {
      if (!sdk::headings_match_batch(m)) {
        ctx_->reject("heading_batch_mixed_devices");
        return;
      }
      // One message per heading batch, as the headings came (docs/topics.md).
      batch_.headings().clear();
      for (const auto& h : m.headings())
        if (auto f = fusion_->on_heading(h, ctx_->now_ns())) batch_.headings().push_back(std::move(*f));
      if (batch_.headings().empty()) return;
      batch_.user_id(batch_.headings().front().user_id());
      batch_.receive_time_ns(batch_.headings().front().receive_time_ns());
      out_.publish(batch_);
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
  sdk::Publisher<msg::FusedHeadingBatch> out_;
  msg::FusedHeadingBatch batch_;  // reused across batches
};

}  // namespace
}  // namespace earmag::fusion

EARMAG_PLUGIN(earmag::fusion::LrFusionPlugin, "lr_fusion", "2.0.0",
              "Fuses each user's left and right earbud headings (weighted circular mean, health-aware), "
              "carries on with one bud, and flags the bud that disagrees while the other agrees with its gyro.",
              earmag::fusion::kParams, earmag::fusion::kInputs, earmag::fusion::kOutputs)
