#include "fixed_heading_stage.h"
#include "reference_intake.h"

#include <cmath>

namespace earmag::fixed_heading_fit {
namespace {
constexpr double kNsPerS = 1e9;
}

FixedHeadingStage::FixedHeadingStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn)
    : o_(std::move(options)),
      reject_(std::move(reject)),
      warn_(std::move(warn)),
      book_({"fixed_heading_fit", o_.state_dir}, reject_, warn_) {}

size_t FixedHeadingStage::restore() {
  const auto loaded = book_.load();
  for (const auto& [id, l] : loaded) devices_[id];
  return loaded.size();
}

std::vector<msg::Calibration> FixedHeadingStage::on_reference(const msg::CalibrationReference& m, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  const auto admitted =
      fit::admit_reference(m, o_.limits, {o_.max_reference_age_s, o_.max_clock_skew_s}, now_ns, reject_);
  if (!admitted) return out;
  const fit::Reference& ref = *admitted;
  Device* slot = fit::device_slot(devices_, ref.device_id, o_.max_devices, reject_);
  if (slot == nullptr || !fit::in_time_order(&slot->last_time_ns, ref, reject_)) return out;
  Device& d = *slot;
  auto field = fit::wmm_field(o_.field_source, ref.sample_time_ns);
  if (!field) {
    reject_("wmm_unavailable");
    if (!wmm_warned_) {
      wmm_warned_ = true;
      warn_("fixed_heading_fit: no Earth field: " + field.error().message);
    }
    return out;
  }
  const double bud_heading = ref.phone_heading_deg + o_.facing_offset_deg;
  const std::optional<Eigen::Vector3d> offset = fit::fixed_heading_offset(ref, bud_heading, *field);
  if (!offset) {
    reject_("reference_degenerate_tilt");
    return out;
  }
  const domain::FieldCalibration cal{*offset, 1.0};

  // The paper's sanity check, with the previous reference as the witness.
  std::optional<fit::Reference> previous = d.previous;
  d.previous = ref;
  bool confirmed = !o_.require_confirmation;
  bool failed = false;
  double residual = 0, spread = 0;
  std::string why = o_.require_confirmation ? "awaiting a second reference" : "unconfirmed (one reference)";
  if (previous && static_cast<double>(ref.sample_time_ns - previous->sample_time_ns) / kNsPerS <=
                      o_.max_confirmation_age_s) {
    auto h = domain::tilt_compensated_heading(domain::apply_calibration(previous->field_ut, cal), previous->up,
                                               1e-3);
    residual = h ? domain::angle_diff_deg(h->heading_deg - o_.facing_offset_deg, previous->phone_heading_deg)
                 : 180.0;
    spread = fit::heading_span_deg({ref.phone_heading_deg, previous->phone_heading_deg});
    confirmed = std::abs(residual) <= o_.sanity_threshold_deg;
    failed = !confirmed;
    why = fit::format(confirmed ? "confirmed by the previous reference: %.1f deg"
                                : "sanity check failed: %.1f deg at the previous reference",
                      residual);
  }

  msg::Calibration c;
  c.device_id(ref.device_id);
  c.sample_time_ns(ref.sample_time_ns);
  c.offset_x_ut(static_cast<float>(offset->x()));
  c.offset_y_ut(static_cast<float>(offset->y()));
  c.offset_z_ut(static_cast<float>(offset->z()));
  c.scale_ratio(1.0f);
  c.scale_ratio_estimated(false);
  c.residual_deg(static_cast<float>(std::abs(residual)));
  c.reference_count(previous && (confirmed || failed) ? 2u : 1u);
  c.heading_spread_deg(static_cast<float>(spread));
  c.facing_offset_deg(static_cast<float>(o_.facing_offset_deg));
  if (confirmed) {
    c.state(msg::CALIBRATION_COMMITTED);
    fit::set_text(c.reason(), "committed: " + why);
  } else if (book_.committed(ref.device_id)) {
    if (failed) reject_("sanity_check_failed");  // the committed calibration stays in force
    return out;
  } else {
    c.state(msg::CALIBRATION_PROVISIONAL);
    fit::set_text(c.reason(), why);
  }
  out.push_back(book_.publish(c, now_ns));
  return out;
}

std::vector<msg::Calibration> FixedHeadingStage::on_health(const msg::CalibrationHealth& h, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  if (!book_.invalidates(h)) return out;
  const std::string id = h.device_id().to_string();
  Device& d = devices_[id];
  // A reference from before the verdict must not confirm the next candidate.
  if (d.previous && d.previous->sample_time_ns <= h.sample_time_ns()) d.previous.reset();
  out.push_back(book_.publish(
      fit::dropped_from(*book_.current(id), h.sample_time_ns(), "dropped: health invalid: " + h.reason().to_string()),
      now_ns));
  return out;
}

}  // namespace earmag::fixed_heading_fit
