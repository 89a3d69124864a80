#include "interference_fit_stage.h"

#include "calibration_message.h"
#include "heading_stage.h"  // is_valid_device_id
#include "util/idle_table.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace earmag::interference {
namespace {

int64_t ns_of(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }
double s_of(int64_t ns) { return static_cast<double>(ns) * 1e-9; }

bool finite3(float a, float b, float c) { return std::isfinite(a) && std::isfinite(b) && std::isfinite(c); }

constexpr size_t kMinEdgesForSlope = 6;
constexpr double kSlopeF = 10.0;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

}  // namespace

InterferenceFitStage::Device* InterferenceFitStage::device(const std::string& id, int64_t now_ns) {
  auto it = devices_.find(id);
  if (it != devices_.end()) {
    it->second.last_seen_ns = now_ns;
    return &it->second;
  }
  if (!heading::is_valid_device_id(id)) {
    reject_("bad_device_id");
    return nullptr;
  }
  if (!util::make_room(devices_, o_.max_devices, now_ns, o_.device_idle_timeout_s, reject_, "too_many_devices",
                       "device_evicted_idle"))
    return nullptr;
  Device& d = devices_[id];
  d.last_seen_ns = now_ns;
  return &d;
}

bool InterferenceFitStage::plausible(int64_t sample_ns, int64_t now_ns) const {
  return std::abs(s_of(sample_ns - now_ns)) <= o_.max_clock_skew_s;
}

void InterferenceFitStage::on_orientation(const msg::Orientation& m, int64_t now_ns) {
  const Eigen::Vector3d b(m.gyro_bias_x_radps(), m.gyro_bias_y_radps(), m.gyro_bias_z_radps());
  if (!b.allFinite() || b.norm() > o_.max_gyro_radps) {
    reject_("orientation_bias_invalid");
    return;
  }
  auto it = devices_.find(m.device_id().to_string());
  if (it == devices_.end()) return;  // known from raw data only
  it->second.gyro_bias = b;
}

void InterferenceFitStage::on_imu(const msg::ImuBatch& batch, int64_t now_ns) {
  now_ns_ = now_ns;
  Device* d = device(batch.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  for (const auto& s : batch.samples()) {
    if (!finite3(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps())) {
      reject_("imu_not_finite");
      continue;
    }
    const Eigen::Vector3d w(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps());
    if (w.norm() > o_.max_gyro_radps) {
      reject_("imu_out_of_range");
      continue;
    }
    if (!plausible(s.sample_time_ns(), now_ns)) {
      reject_("imu_time_implausible");
      continue;
    }
    if (s.sample_time_ns() <= d->last_imu_ns) {
      reject_("imu_time_backwards");
      continue;
    }
    d->last_imu_ns = s.sample_time_ns();
    d->gyro.push_back({s.sample_time_ns(), w});
  }
}

void InterferenceFitStage::on_mag(const msg::MagBatch& batch, int64_t now_ns) {
  now_ns_ = now_ns;
  const std::string id = batch.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr) return;
  const bool audio = batch.audio_active();
  double volume = batch.audio_volume();
  if (audio && !(std::isfinite(volume) && volume >= 0.0 && volume <= 1.0)) {
    reject_("mag_volume_out_of_range");  // the samples still count; the last good volume stands
    volume = d->volume;
  }
  if (audio) d->volume = volume;
  bool edge = false;
  for (const auto& s : batch.samples()) {
    if (!finite3(s.x_ut(), s.y_ut(), s.z_ut())) {
      reject_("mag_not_finite");
      continue;
    }
    const Eigen::Vector3d v(s.x_ut(), s.y_ut(), s.z_ut());
    if (v.cwiseAbs().maxCoeff() > o_.max_field_ut) {
      reject_("mag_out_of_range");
      continue;
    }
    if (!plausible(s.sample_time_ns(), now_ns)) {
      reject_("mag_time_implausible");
      continue;
    }
    if (s.sample_time_ns() <= d->last_mag_ns) {
      reject_("mag_time_backwards");
      continue;
    }
    const int64_t t = s.sample_time_ns();
    if (d->audio_known && audio != d->audio && !edge) {
      edge = true;
      if (d->pending) advance_edge(id, *d, d->last_mag_ns, /*cut=*/true);
      start_edge(*d, t, audio);
    }
    d->audio_known = true;
    d->audio = audio;
    d->last_mag_ns = t;
    d->level.advance(t, audio, volume, d->model);
    d->mag.push_back({t, v});
  }
  if (d->pending) advance_edge(id, *d, d->last_mag_ns, /*cut=*/false);
  trim(*d, d->last_mag_ns);
}

void InterferenceFitStage::start_edge(Device& d, int64_t t, bool audio_on) {
  ++d.edges_seen;
  Edge e{t, audio_on, d.level.level(), d.volume};
  // The field before the edge must be steady in the interference: the
  // previous transient has to be over, or at least pre_s + min_post_s old.
  if (d.last_edge_ns != INT64_MIN && s_of(t - d.last_edge_ns) < o_.pre_s + o_.min_post_s) {
    reject_("edge_too_close");
    e.skip = true;
  }
  d.last_edge_ns = t;
  d.pending = e;
}

void InterferenceFitStage::advance_edge(const std::string& id, Device& d, int64_t newest_ns, bool cut) {
  Edge& e = *d.pending;
  const double after_s = s_of(newest_ns - e.t);
  if (e.skip) {
    if (cut || after_s >= o_.post_s) d.pending.reset();
    return;
  }
  if (!e.early_checked && d.model.identified && after_s >= o_.early_check_s) early_check(id, d, e, newest_ns);
  if (!cut && after_s < o_.post_s) return;
  const Edge done = e;
  d.pending.reset();
  if (after_s < o_.min_post_s) {
    reject_("edge_too_short");
    return;
  }
  const domain::EdgeFit f = domain::fit_edge(window(d, done, newest_ns), o_.fit);
  if (!f.ok) {
    reject_("edge_fit_failed");
    return;
  }
  if (const char* why = check_fit(f)) {
    reject_(why);
    return;
  }
  add_evidence(id, d, done, f);
}

domain::EdgeWindow InterferenceFitStage::window(const Device& d, const Edge& e, int64_t end_ns) const {
  domain::EdgeWindow w;
  const int64_t start = e.t - ns_of(o_.pre_s);
  w.edge_s = s_of(e.t - start);
  w.audio_on = e.audio_on;
  w.level_before = e.level_before;
  for (const auto& m : d.mag)
    if (m.t >= start && m.t <= end_ns) w.add_mag(s_of(m.t - start), m.raw);
  for (const auto& g : d.gyro)
    if (g.t >= start - ns_of(0.1) && g.t <= end_ns) w.add_gyro(s_of(g.t - start), g.w - d.gyro_bias);
  return w;
}

const char* InterferenceFitStage::check_fit(const domain::EdgeFit& f) const {
  if (f.rms_ut > o_.max_edge_rms_ut) return "edge_residual_high";
  if (f.offset_sigma_ut > o_.max_edge_sigma_ut) return "edge_offset_uncertain";
  if (f.offset_ut.norm() > o_.max_offset_ut) return "edge_offset_too_large";
  if (f.offset_ut.norm() < o_.min_offset_ut) return "edge_offset_too_small";
  if (f.rotation_deg > o_.max_rotation_deg) return "edge_rotation_too_large";
  return nullptr;
}

double InterferenceFitStage::tolerance_ut(const domain::InterferenceModel& m, const Evidence& e) const {
  return std::max(o_.agree_ut, o_.agree_fraction * m.full_offset_ut(e.volume).norm()) + 2.0 * e.sigma_ut;
}

void InterferenceFitStage::early_check(const std::string& id, Device& d, Edge& e, int64_t newest_ns) {
  e.early_checked = true;
  domain::EdgeFitOptions fixed = o_.fit;
  const double tau = e.audio_on ? d.model.build_tau_s : d.model.recover_tau_s;
  fixed.min_tau_s = tau / 1.05;
  fixed.max_tau_s = tau * 1.05;
  fixed.tau_steps = 3;
  const domain::EdgeFit f = domain::fit_edge(window(d, e, newest_ns), fixed);
  // A window so short may fail the fit's own checks: only a clear
  // disagreement withdraws the model, the full window decides the rest.
  if (!f.ok || f.rms_ut > o_.max_edge_rms_ut) return;
  const Evidence probe{e.t, e.audio_on, e.volume, f.offset_ut, f.offset_sigma_ut, tau};
  const double diff = (f.offset_ut - d.model.full_offset_ut(e.volume)).norm();
  if (diff <= tolerance_ut(d.model, probe)) return;
  reject_("model_disagrees_early");
  withdraw(id, d, newest_ns,
           format("an edge disagrees with the model by %.1f uT %.0f s after it: re-identifying", diff,
                  s_of(newest_ns - e.t)));
}

void InterferenceFitStage::add_evidence(const std::string& id, Device& d, const Edge& e, const domain::EdgeFit& f) {
  const Evidence ev{e.t, e.audio_on, e.volume, f.offset_ut, f.offset_sigma_ut, f.tau_s};
  const bool was = d.model.identified;
  if (was && (f.offset_ut - d.model.full_offset_ut(e.volume)).norm() > tolerance_ut(d.model, ev)) {
    // Another player, or a call: a new epoch from this edge.
    reject_("model_disagrees_at_edge");
    withdraw(id, d, e.t, "an edge disagrees with the model: re-identifying from it");
    d.evidence = {ev};
    return;
  }
  if (!was && !d.withdrawn.empty()) {
    // The first edge after a withdrawal: does it side with the old model?
    std::vector<Evidence> old = d.withdrawn;
    old.push_back(ev);
    domain::InterferenceModel m;
    if (combine(old, &m)) {
      reject_("edge_outlier_discarded");  // the edge that withdrew it
      d.evidence = old;
    }
    d.withdrawn.clear();
    if (d.evidence.size() == old.size()) {
      if (d.evidence.size() > o_.max_edges) d.evidence.erase(d.evidence.begin());
      combine(d.evidence, &d.model);
      d.model.identified = true;
      publish(id, d, e.t, "the edge after a withdrawal agrees with the withdrawn model: restored");
      return;
    }
  }
  d.evidence.push_back(ev);
  if (d.evidence.size() > o_.max_edges) d.evidence.erase(d.evidence.begin());
  // The newest edge stays; older ones that no longer fit it go.
  domain::InterferenceModel m;
  while (!combine(d.evidence, &m) && d.evidence.size() > 1) d.evidence.erase(d.evidence.begin());
  const bool enough = d.evidence.size() >= o_.min_edges && combine(d.evidence, &m);
  m.identified = enough;
  d.model = m;
  if (enough)
    publish(id, d, e.t,
            format("identified from %.0f edges: |offset| %.1f uT, residual %.2f uT", double(d.evidence.size()),
                   m.radio_offset_ut.norm(), m.residual_ut));
  else if (was || d.version == 0)
    publish(id, d, e.t, format("%.0f edge(s) so far, %.0f needed", double(d.evidence.size()), double(o_.min_edges)));
}

bool InterferenceFitStage::combine(const std::vector<Evidence>& ev, domain::InterferenceModel* m) const {
  if (ev.empty()) return false;
  double vmin = 1.0, vmax = 0.0;
  for (const auto& e : ev) vmin = std::min(vmin, e.volume), vmax = std::max(vmax, e.volume);
  // Weighted least squares of offset = radio + volume · audio. The slope is
  // kept only when the volumes are spread enough to tell it from the
  // constant and it explains clearly more than the constant does (an F test
  // on 3 and 3n - 6 degrees of freedom): a slope fitted to noise
  // would extrapolate it to volumes the evidence never saw. chosen: 6 edges
  // and F > 10 (p ~ 1e-4 at 3 and 12 degrees of freedom): edges' own sigmas
  // understate their scatter, so the usual 5 % level would keep noise.
  const auto fit = [&](bool slope, Eigen::Matrix<double, 2, 3>* x) {
    Eigen::Matrix2d n = Eigen::Matrix2d::Zero();
    Eigen::Matrix<double, 2, 3> g = Eigen::Matrix<double, 2, 3>::Zero();
    for (const auto& e : ev) {
      const double w = 1.0 / std::max(e.sigma_ut * e.sigma_ut, 0.01);
      const Eigen::Vector2d a(1.0, slope ? e.volume : 0.0);
      n += w * a * a.transpose();
      g += w * a * e.offset_ut.transpose();
    }
    if (!slope) n(1, 1) = 1.0;
    *x = n.ldlt().solve(g);
    double rss = 0.0;
    for (const auto& e : ev)
      rss += (e.offset_ut - x->row(0).transpose() - e.volume * x->row(1).transpose()).squaredNorm() /
             std::max(e.sigma_ut * e.sigma_ut, 0.01);
    return rss;
  };
  Eigen::Matrix<double, 2, 3> x;
  const double rss_constant = fit(false, &x);
  if (ev.size() >= kMinEdgesForSlope && vmax - vmin >= o_.min_volume_spread) {
    Eigen::Matrix<double, 2, 3> xs;
    const double rss_slope = fit(true, &xs);
    const double dof = 3.0 * static_cast<double>(ev.size()) - 6.0;
    if (rss_slope > 0.0 && (rss_constant - rss_slope) / 3.0 > kSlopeF * rss_slope / dof) x = xs;
  }
  m->radio_offset_ut = x.row(0).transpose();
  m->audio_offset_per_volume_ut = x.row(1).transpose();
  std::vector<double> on, off;
  for (const auto& e : ev) (e.audio_on ? on : off).push_back(e.tau_s);
  m->build_tau_s = !on.empty() ? median(on) : median(off);
  m->recover_tau_s = !off.empty() ? median(off) : median(on);
  double ss = 0.0;
  bool agree = true;
  for (const auto& e : ev) {
    const double r = (e.offset_ut - m->full_offset_ut(e.volume)).norm();
    ss += r * r + e.sigma_ut * e.sigma_ut;
    agree = agree && r <= tolerance_ut(*m, e);
  }
  m->residual_ut = std::sqrt(ss / static_cast<double>(ev.size()));
  return agree;
}

void InterferenceFitStage::withdraw(const std::string& id, Device& d, int64_t sample_ns, const std::string& reason) {
  d.withdrawn = d.evidence;
  d.evidence.clear();
  d.model.identified = false;
  publish(id, d, sample_ns, reason);
}

void InterferenceFitStage::publish(const std::string& id, Device& d, int64_t sample_ns, const std::string& reason) {
  d.reason = reason;
  msg::InterferenceModel m;
  m.device_id(id);
  m.sample_time_ns(sample_ns);
  m.receive_time_ns(now_ns_);
  m.version(++d.version);
  m.state(d.model.identified ? msg::INTERFERENCE_IDENTIFIED : msg::INTERFERENCE_UNKNOWN);
  m.radio_offset_x_ut(static_cast<float>(d.model.radio_offset_ut.x()));
  m.radio_offset_y_ut(static_cast<float>(d.model.radio_offset_ut.y()));
  m.radio_offset_z_ut(static_cast<float>(d.model.radio_offset_ut.z()));
  m.audio_offset_x_ut(static_cast<float>(d.model.audio_offset_per_volume_ut.x()));
  m.audio_offset_y_ut(static_cast<float>(d.model.audio_offset_per_volume_ut.y()));
  m.audio_offset_z_ut(static_cast<float>(d.model.audio_offset_per_volume_ut.z()));
  m.build_tau_s(static_cast<float>(d.model.build_tau_s));
  m.recover_tau_s(static_cast<float>(d.model.recover_tau_s));
  m.residual_ut(static_cast<float>(d.model.residual_ut));
  m.edge_count(static_cast<uint32_t>(d.evidence.size()));
  m.fitter(o_.fitter);
  m.reason(reason.substr(0, 127));
  out_.push_back(m);
}

void InterferenceFitStage::restore(const msg::InterferenceModel& m, int64_t now_ns) {
  now_ns_ = now_ns;
  Device* d = device(m.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  d->model = heading::interference_model_of(m);
  d->version = m.version();
  // The restored model is applied; the first edge that disagrees withdraws it.
  publish(m.device_id().to_string(), *d, m.sample_time_ns(), "restored from the state directory");
}

void InterferenceFitStage::trim(Device& d, int64_t newest_ns) {
  const int64_t keep = newest_ns - ns_of(o_.pre_s + o_.post_s + 1.0);
  while (!d.mag.empty() && d.mag.front().t < keep) d.mag.pop_front();
  while (!d.gyro.empty() && d.gyro.front().t < keep) d.gyro.pop_front();
}

std::vector<msg::InterferenceModel> InterferenceFitStage::take() {
  std::vector<msg::InterferenceModel> v;
  v.swap(out_);
  return v;
}

const domain::InterferenceModel* InterferenceFitStage::model(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? nullptr : &it->second.model;
}

}  // namespace earmag::interference
