#include "sphere_fit_stage.h"

#include "earmag/domain/ids.h"
#include "earmag/domain/sample_checks.h"
#include "earmag/domain/units.h"

#include <algorithm>
#include <cmath>

namespace earmag::sphere_fit {
namespace {
constexpr double kNsPerS = 1e9;
}

SphereFitStage::SphereFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn)
    : o_(std::move(options)),
      reject_(std::move(reject)),
      warn_(std::move(warn)),
      book_({"sphere_fit", o_.state_dir}, reject_, warn_) {}

size_t SphereFitStage::restore() {
  // Samples are not persisted: a restart starts a fresh sample set while the
  // stored calibration stays in force.
  const auto loaded = book_.load();
  for (const auto& [id, l] : loaded) devices_[id];
  return loaded.size();
}

// The batch's device, when the batch may be used at all; nullptr once counted.
SphereFitStage::Device* SphereFitStage::device_of(const msg::MagBatch& batch) {
  const std::string id = batch.device_id().to_string();
  if (!domain::is_valid_device_id(id)) {
    reject_("bad_device_id");
    return nullptr;
  }
  if (!domain::user_matches_device(id, batch.user_id().to_string())) {
    reject_("user_mismatch");
    return nullptr;
  }
  if (o_.skip_radio_active && (batch.radio_active() || batch.audio_active())) {
    reject_("mag_radio_active");
    return nullptr;
  }
  auto it = devices_.find(id);
  if (it == devices_.end()) {
    if (devices_.size() >= o_.max_devices) {
      reject_("too_many_devices");
      return nullptr;
    }
    it = devices_.emplace(id, Device{}).first;
  }
  return &it->second;
}

// One sample: checked, in time order, and kept when it adds coverage (not
// within min_separation_ut of a kept one).
void SphereFitStage::take(Device& d, const msg::MagSample& s, int64_t now_ns) {
  const Eigen::Vector3d p(s.x_ut(), s.y_ut(), s.z_ut());
  domain::SampleLimits limits;
  limits.max_field_ut = o_.max_field_ut;
  if (const char* why = domain::check_mag_sample(p, limits)) {
    reject_(why);
    return;
  }
  if (!domain::plausible_time(s.sample_time_ns(), now_ns, o_.max_clock_skew_s)) {
    reject_("mag_time_implausible");
    return;
  }
  if (s.sample_time_ns() <= d.last_time_ns) {
    reject_("mag_time_backwards");
    return;
  }
  d.last_time_ns = s.sample_time_ns();
  const double min_sep2 = o_.min_separation_ut * o_.min_separation_ut;
  for (const auto& k : d.samples)
    if ((k.p - p).squaredNorm() < min_sep2) return;  // close to a kept sample: adds weight, not coverage
  d.samples.push_back({p, s.sample_time_ns()});
  if (d.samples.size() > o_.max_samples) d.samples.erase(d.samples.begin());
  ++d.new_since_fit;
}

std::vector<msg::Calibration> SphereFitStage::on_mag(const msg::MagBatch& batch, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  Device* dp = device_of(batch);
  if (dp == nullptr) return out;
  Device& d = *dp;
  for (const auto& s : batch.samples()) take(d, s, now_ns);
  const double max_age_ns = o_.max_sample_age_s * kNsPerS;
  d.samples.erase(std::remove_if(d.samples.begin(), d.samples.end(),
                                 [&](const Sample& k) { return static_cast<double>(now_ns - k.t_ns) > max_age_ns; }),
                  d.samples.end());
  const uint32_t min_samples = std::max<uint32_t>(o_.min_samples, 10);
  if (d.samples.size() < min_samples) {
    // A head that only turns about the vertical fills a circle and stops
    // adding spread-out samples: this is where such a user stays.
    d.reason = fit::format("collecting: %zu of %u spread-out samples", d.samples.size(), min_samples);
  } else if (d.new_since_fit >= o_.refit_every) {
    fit(batch.device_id().to_string(), d, now_ns, out);
  }
  return out;
}

void SphereFitStage::fit(const std::string& id, Device& d, int64_t now_ns, std::vector<msg::Calibration>& out) {
  d.new_since_fit = 0;
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(d.samples.size());
  for (const auto& k : d.samples) pts.push_back(k.p);
  const SphereFit f = fit_sphere(pts, o_.sphere);
  if (!f.ok) {
    reject_(f.reason.rfind("poor coverage", 0) == 0 ? "sphere_poor_coverage" : "sphere_fit_failed");
    d.reason = f.reason;
    return;
  }
  if (!(f.rms_ut <= o_.max_residual_ut)) {
    reject_("sphere_residual_too_large");
    d.reason = fit::format("residual too large: %.2f uT rms", f.rms_ut);
    return;
  }
  if (!(f.radius_ut >= o_.min_radius_ut && f.radius_ut <= o_.max_radius_ut)) {
    reject_("sphere_radius_implausible");
    d.reason = fit::format("radius %.1f uT outside %.0f..%.0f", f.radius_ut, o_.min_radius_ut, o_.max_radius_ut);
    return;
  }
  const double ratio = f.gains_fitted ? f.gains.y() : 1.0;
  const std::string summary = fit::format("%zu samples, r %.1f uT, rms %.2f uT, coverage %.3f%s", pts.size(),
                                          f.radius_ut, f.rms_ut, f.coverage(0), f.gains_fitted ? ", R fitted" : "");
  d.reason = "fit: " + summary;
  // Publish only what changes the headings: the first fit, or a real move.
  const msg::Calibration* cur = book_.current(id);
  if (cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED) {
    const Eigen::Vector3d prev(cur->offset_x_ut(), cur->offset_y_ut(), cur->offset_z_ut());
    if ((prev - f.center_ut).norm() < o_.republish_change_ut && std::abs(cur->scale_ratio() - ratio) < 0.005)
      return;
  }
  std::vector<double> azimuths;
  for (const auto& p : pts) {
    const Eigen::Vector3d v = p - f.center_ut;
    azimuths.push_back(std::atan2(v.y(), v.x()) * fit::kRadToDeg);
  }
  msg::Calibration c;
  c.device_id(id);
  c.sample_time_ns(d.samples.back().t_ns);
  c.state(msg::CALIBRATION_COMMITTED);
  c.offset_x_ut(static_cast<float>(f.center_ut.x()));
  c.offset_y_ut(static_cast<float>(f.center_ut.y()));
  c.offset_z_ut(static_cast<float>(f.center_ut.z()));
  c.scale_ratio(static_cast<float>(ratio));
  c.scale_ratio_estimated(f.gains_fitted);
  c.residual_deg(static_cast<float>(std::atan2(f.rms_ut, f.radius_ut) * fit::kRadToDeg));
  c.reference_count(static_cast<uint32_t>(pts.size()));
  c.heading_spread_deg(static_cast<float>(fit::heading_span_deg(azimuths)));
  c.facing_offset_deg(0.0f);
  fit::set_text(c.reason(), "committed: " + summary);
  out.push_back(book_.publish(c, now_ns));
}

std::vector<msg::Calibration> SphereFitStage::on_health(const msg::CalibrationHealth& h, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  if (!book_.invalidates(h)) return out;
  const std::string id = h.device_id().to_string();
  Device& d = devices_[id];
  d.samples.erase(std::remove_if(d.samples.begin(), d.samples.end(),
                                 [&](const Sample& k) { return k.t_ns <= h.sample_time_ns(); }),
                  d.samples.end());
  d.new_since_fit = 0;
  d.reason = "dropped: health invalid: " + h.reason().to_string();
  out.push_back(book_.publish(fit::dropped_from(*book_.current(id), h.sample_time_ns(), d.reason), now_ns));
  return out;
}

size_t SphereFitStage::sample_count(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() ? 0 : it->second.samples.size();
}

const std::string* SphereFitStage::last_reason(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() ? nullptr : &it->second.reason;
}

}  // namespace earmag::sphere_fit
