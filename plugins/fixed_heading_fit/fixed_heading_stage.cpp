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

size_t FixedHeadingStage::restore() { return book_.load_into(devices_); }

// The candidate cal against the previous reference, when it is recent enough
// to witness it (else confirmed only when no confirmation is required).
FixedHeadingStage::Confirmation FixedHeadingStage::confirm(const fit::Reference& ref,
                                                          const std::optional<fit::Reference>& previous,
                                                          const domain::FieldCalibration& cal) const {
  Confirmation k;
  k.confirmed = !o_.require_confirmation;
  k.why = o_.require_confirmation ? "awaiting a second reference" : "unconfirmed (one reference)";
  if (!previous ||
      static_cast<double>(ref.sample_time_ns - previous->sample_time_ns) / kNsPerS > o_.max_confirmation_age_s)
    return k;
  auto h = domain::tilt_compensated_heading(domain::apply_calibration(previous->field_ut, cal), previous->up, 1e-3);
  k.residual_deg =
      h ? domain::angle_diff_deg(h->heading_deg - o_.facing_offset_deg, previous->phone_heading_deg) : 180.0;
  k.spread_deg = fit::heading_span_deg({ref.phone_heading_deg, previous->phone_heading_deg});
  k.confirmed = std::abs(k.residual_deg) <= o_.sanity_threshold_deg;
  k.failed = !k.confirmed;
  k.why = fit::format(k.confirmed ? "confirmed by the previous reference: %.1f deg"
                                  : "sanity check failed: %.1f deg at the previous reference",
                      k.residual_deg);
  return k;
}

// The calibration message of offset from ref, as the confirmation left it (state set by the caller).
msg::Calibration FixedHeadingStage::calibration_of(const fit::Reference& ref, const Eigen::Vector3d& offset,
                                                   const Confirmation& k, bool had_previous) const {
  msg::Calibration c;
  c.device_id(ref.device_id);
  c.sample_time_ns(ref.sample_time_ns);
  c.offset_x_ut(static_cast<float>(offset.x()));
  c.offset_y_ut(static_cast<float>(offset.y()));
  c.offset_z_ut(static_cast<float>(offset.z()));
  c.scale_ratio(1.0f);
  c.scale_ratio_estimated(false);
  c.residual_deg(static_cast<float>(std::abs(k.residual_deg)));
  c.reference_count(had_previous && (k.confirmed || k.failed) ? 2u : 1u);
  c.heading_spread_deg(static_cast<float>(k.spread_deg));
  c.facing_offset_deg(static_cast<float>(o_.facing_offset_deg));
  return c;
}

std::vector<msg::Calibration> FixedHeadingStage::on_reference(const msg::CalibrationReference& m, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  std::optional<fit::Reference> admitted;
  Device* slot = fit::admit_to_device(devices_, m, o_.limits, {o_.max_reference_age_s, o_.max_clock_skew_s},
                                      o_.max_devices, now_ns, reject_, &admitted);
  if (slot == nullptr) return out;
  const fit::Reference& ref = *admitted;
  Device& d = *slot;
  auto field = domain::wmm_field(o_.field_source, ref.sample_time_ns);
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
  const std::optional<fit::Reference> previous = d.previous;
  d.previous = ref;
  const Confirmation k = confirm(ref, previous, cal);
  const bool confirmed = k.confirmed, failed = k.failed;
  const std::string& why = k.why;
  msg::Calibration c = calibration_of(ref, *offset, k, previous.has_value());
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
