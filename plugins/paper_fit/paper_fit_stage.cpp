#include "paper_fit_stage.h"
#include "reference_intake.h"

#include <algorithm>
#include <cmath>

namespace earmag::paper_fit {
namespace {
constexpr double kNsPerS = 1e9;
}

double paper_heading_deg(const Eigen::Vector3d& raw, const Eigen::Vector2d& offset) {
  return domain::wrap_360(std::atan2(raw.y() - offset.y(), raw.x() - offset.x()) * fit::kRadToDeg);
}

PaperFitStage::PaperFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn)
    : o_(std::move(options)),
      reject_(std::move(reject)),
      warn_(std::move(warn)),
      book_({"paper_fit", o_.state_dir}, reject_, warn_) {}

size_t PaperFitStage::restore() {
  // The paper keeps no references across restarts; the committed
  // calibration and its version do survive (calibration_book.h).
  return book_.load_into(devices_);
}

std::vector<msg::Calibration> PaperFitStage::on_reference(const msg::CalibrationReference& m, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  std::optional<fit::Reference> admitted;
  Device* slot = fit::admit_to_device(devices_, m, o_.limits, {o_.max_reference_age_s, o_.max_clock_skew_s},
                                      o_.max_devices, now_ns, reject_, &admitted);
  if (slot == nullptr) return out;
  const fit::Reference& ref = *admitted;
  Device& d = *slot;
  d.refs.push_back(ref);
  const double max_age_ns = o_.max_reference_age_s * kNsPerS;
  d.refs.erase(std::remove_if(d.refs.begin(), d.refs.end(),
                              [&](const fit::Reference& r) {
                                return static_cast<double>(now_ns - r.sample_time_ns) > max_age_ns;
                              }),
               d.refs.end());
  while (d.refs.size() > std::max<uint32_t>(o_.max_references, 2)) d.refs.erase(d.refs.begin());
  evaluate(ref.device_id, d, now_ns, out);
  return out;
}

std::vector<msg::Calibration> PaperFitStage::on_health(const msg::CalibrationHealth& h, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  if (!book_.invalidates(h)) return out;
  const std::string id = h.device_id().to_string();
  Device& d = devices_[id];
  d.refs.erase(std::remove_if(d.refs.begin(), d.refs.end(),
                              [&](const fit::Reference& r) { return r.sample_time_ns <= h.sample_time_ns(); }),
               d.refs.end());
  out.push_back(book_.publish(
      fit::dropped_from(*book_.current(id), h.sample_time_ns(), "dropped: health invalid: " + h.reason().to_string()),
      now_ns));
  evaluate(id, d, now_ns, out);
  return out;
}

void PaperFitStage::evaluate(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out) {
  const uint32_t min_refs = std::max<uint32_t>(o_.min_references, 2);
  if (d.refs.size() < min_refs) return;
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> h;
  for (const auto& r : d.refs) {
    xy.emplace_back(r.field_ut.x(), r.field_ut.y());
    h.push_back(r.phone_heading_deg);
  }
  const double spread = fit::heading_span_deg(h);
  if (spread < o_.min_heading_spread_deg) {
    reject_("fit_not_observable");
    return;
  }
  const fit::LinearFit lin = fit::paper_linear_fit(xy, h);
  if (!lin.ok) {
    reject_("fit_not_observable");
    return;
  }
  const Eigen::Vector2d offset = lin.offset_ut.head<2>();
  double sum2 = 0;
  for (const auto& r : d.refs) {
    const double e = domain::angle_diff_deg(paper_heading_deg(r.field_ut, offset), r.phone_heading_deg);
    sum2 += e * e;
  }
  const fit::Reference& newest = d.refs.back();
  const double sanity = domain::angle_diff_deg(paper_heading_deg(newest.field_ut, offset), newest.phone_heading_deg);
  const bool sane = std::abs(sanity) <= o_.sanity_threshold_deg;

  msg::Calibration c;
  c.device_id(id);
  c.sample_time_ns(newest.sample_time_ns);
  c.offset_x_ut(static_cast<float>(offset.x()));
  c.offset_y_ut(static_cast<float>(offset.y()));
  c.offset_z_ut(0.0f);
  c.scale_ratio(1.0f);
  c.scale_ratio_estimated(false);
  c.residual_deg(static_cast<float>(std::sqrt(sum2 / static_cast<double>(d.refs.size()))));
  c.reference_count(static_cast<uint32_t>(d.refs.size()));
  c.heading_spread_deg(static_cast<float>(spread));
  c.facing_offset_deg(0.0f);
  const std::string summary = fit::format("%zu refs, span %.0f deg, rms %.2f deg, sanity %.1f deg", d.refs.size(),
                                          spread, c.residual_deg(), sanity);
  if (sane) {
    c.state(msg::CALIBRATION_COMMITTED);
    fit::set_text(c.reason(), "committed: " + summary);
  } else if (!book_.committed(id)) {
    c.state(msg::CALIBRATION_PROVISIONAL);
    fit::set_text(c.reason(), fit::format("sanity check failed: %.1f deg; ", sanity) + summary);
  } else {
    reject_("sanity_check_failed");  // the committed calibration stays in force
    return;
  }
  out.push_back(book_.publish(c, now_ns));
}

size_t PaperFitStage::reference_count(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() ? 0 : it->second.refs.size();
}

}  // namespace earmag::paper_fit
