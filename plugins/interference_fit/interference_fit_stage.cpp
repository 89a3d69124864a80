#include "interference_fit_stage.h"
#include "earmag/domain/interference_message.h"

#include "earmag/domain/ids.h"
#include "util/idle_table.h"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace earmag::interference {
namespace {

int64_t ns_of(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }
double s_of(int64_t ns) { return static_cast<double>(ns) * 1e-9; }

bool finite3(float a, float b, float c) { return std::isfinite(a) && std::isfinite(b) && std::isfinite(c); }

constexpr size_t kMinEdgesForSlope = 6;
// chosen: what one edge's offset is worth at best against the truth (the
// simulator's edges scatter by 0.3 uT beyond their own sigma): the residual a
// session's own estimate is published with.
constexpr double kSessionFloorUt = 0.3;
constexpr double kSlopeF = 10.0;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

__attribute__((format(printf, 1, 2))) std::string format(const char* fmt, ...) {
  char buf[160];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

}  // namespace

InterferenceFitStage::Device* InterferenceFitStage::device(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(devices_, id, domain::is_valid_device_id(id), now_ns,
                             {o_.max_devices, o_.device_idle_timeout_s, "bad_device_id", "too_many_devices",
                              "device_evicted_idle"},
                             reject_, [this] {
                               Device d;
                               d.generation = ++generations_;
                               return d;
                             });
}

bool InterferenceFitStage::plausible(int64_t sample_ns, int64_t now_ns) const {
  return std::abs(s_of(sample_ns - now_ns)) <= o_.max_clock_skew_s;
}

void InterferenceFitStage::on_orientation(const msg::Orientation& m, int64_t /*now_ns*/) {
  const Eigen::Vector3d b(m.gyro_bias_x_radps(), m.gyro_bias_y_radps(), m.gyro_bias_z_radps());
  if (!b.allFinite() || b.norm() > o_.max_gyro_radps) {
    reject_("orientation_bias_invalid");
    return;
  }
  const std::string id = m.device_id().to_string();
  if (!domain::is_valid_device_id(id)) {
    reject_("bad_device_id");
    return;
  }
  auto it = devices_.find(id);
  if (it == devices_.end()) return;  // a bud known from raw data only: its next orientation updates the bias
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
  // The windows follow the magnetometer's clock; bounded by the gyro's own
  // too: a bud whose magnetometer is silent must not grow it.
  const int64_t window_clock = d->last_mag_ns == INT64_MIN ? d->last_imu_ns : std::min(d->last_imu_ns, d->last_mag_ns);
  const int64_t keep = keep_from(*d, window_clock, d->last_imu_ns);
  while (!d->gyro.empty() && d->gyro.front().t < keep) d->gyro.pop_front();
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
  const int64_t previous_ns = d->last_mag_ns;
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
    if (d->level.started() && audio != d->level.audio_active() && !edge) {
      edge = true;
      if (d->pending) advance_edge(id, *d, d->last_mag_ns, /*cut=*/true);
      start_edge(id, *d, t, audio);
    }
    d->last_mag_ns = t;
    d->level.advance(t, audio, volume, d->model);
    d->mag.push_back({t, v});
  }
  if (previous_ns != INT64_MIN && d->last_mag_ns > previous_ns)
    fit_tokens_ = std::min(o_.fit_burst, fit_tokens_ + s_of(d->last_mag_ns - previous_ns) * o_.fits_per_device_s);
  if (d->pending) advance_edge(id, *d, d->last_mag_ns, /*cut=*/false);
  trim(*d, d->last_mag_ns);
  run_waiting();
}

void InterferenceFitStage::start_edge(const std::string& id, Device& d, int64_t t, bool audio_on) {
  // Which source plays is not known until the window says (another player,
  // a call): nothing is applied meanwhile, even with one profile known.
  if (audio_on && d.model.identified)
    withdraw(id, d, t,
             format("audio started: which of %zu profile(s) plays is checked %.0f s in", d.profiles.size(),
                    o_.early_check_s));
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
  // Which profile plays is checked even for an edge too close to the
  // previous one for evidence (songs a few seconds apart): its fit is rougher
  // and only a clear match counts, but a session is not lost to a short gap.
  // With a fit of this device still waiting (it may bring the first
  // profile), the check waits behind it and runs if there is one by then.
  if (!e.early_checked && (!d.profiles.empty() || !d.waiting_from.empty()) && after_s >= o_.early_check_s) {
    e.early_checked = true;
    submit(id, d, e, newest_ns, /*early=*/true);
  }
  if (e.skip) {
    if (cut || after_s >= o_.post_s) d.pending.reset();
    return;
  }
  if (!cut && after_s < o_.post_s) return;
  const Edge done = e;
  d.pending.reset();
  if (after_s < o_.min_post_s) {
    reject_("edge_too_short");
    return;
  }
  submit(id, d, done, newest_ns, /*early=*/false);
}

void InterferenceFitStage::submit(const std::string& id, Device& d, const Edge& e, int64_t end_ns, bool early) {
  const FitJob job{id, d.generation, e, end_ns, early, d.gyro_bias};
  if (fits_.empty() && fit_tokens_ >= 1.0) {
    fit_tokens_ -= 1.0;
    run(d, job);
    return;
  }
  fits_.push_back(job);
  d.waiting_from.push_back(e.t - ns_of(o_.pre_s));
}

void InterferenceFitStage::run_waiting() {
  while (!fits_.empty() && fit_tokens_ >= 1.0) {
    const FitJob job = fits_.front();
    fits_.pop_front();
    auto it = devices_.find(job.device);
    if (it == devices_.end() || it->second.generation != job.generation) {
      reject_("edge_fit_device_gone");  // evicted while it waited
      continue;
    }
    Device& d = it->second;
    d.waiting_from.pop_front();  // this job's: a device's waiting fits are queued in order
    if (s_of(std::max(d.last_mag_ns, d.last_imu_ns) - job.end_ns) > o_.max_fit_wait_s) {
      reject_("edge_fit_backlog");
      continue;
    }
    fit_tokens_ -= 1.0;
    run(d, job);
  }
}

void InterferenceFitStage::run(Device& d, const FitJob& job) {
  ++fits_run_;
  // A newer edge started audio (and withdrew the model) since this one: its
  // own early check decides what plays; this result only updates the
  // profiles. Never so for a fit run as it falls due (its edge is the newest).
  superseded_ = d.last_edge_ns > job.edge.t && d.level.audio_active();
  if (job.early) early_check(d, job);
  else full_fit(d, job);
  superseded_ = false;
}

void InterferenceFitStage::full_fit(Device& d, const FitJob& job) {
  const std::string& id = job.device;
  const Edge& done = job.edge;
  const domain::EdgeFit f = domain::fit_edge(window(d, done, job.end_ns, job.gyro_bias), o_.fit);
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

domain::EdgeWindow InterferenceFitStage::window(const Device& d, const Edge& e, int64_t end_ns,
                                                const Eigen::Vector3d& gyro_bias) const {
  domain::EdgeWindow w;
  const int64_t start = e.t - ns_of(o_.pre_s);
  w.edge_s = s_of(e.t - start);
  w.audio_on = e.audio_on;
  w.level_before = e.level_before;
  for (const auto& m : d.mag)
    if (m.t >= start && m.t <= end_ns) w.add_mag(s_of(m.t - start), m.raw);
  for (const auto& g : d.gyro)
    if (g.t >= start - ns_of(0.1) && g.t <= end_ns) w.add_gyro(s_of(g.t - start), g.w - gyro_bias);
  return w;
}

const char* InterferenceFitStage::check_fit(const domain::EdgeFit& f) const {
  if (f.rms_ut > o_.max_edge_rms_ut) return "edge_residual_high";
  if (f.systematic_ut > o_.max_edge_systematic_ut) return "edge_shape_mismatch";
  if (f.offset_sigma_ut > o_.max_edge_sigma_ut) return "edge_offset_uncertain";
  if (f.offset_ut.norm() > o_.max_offset_ut) return "edge_offset_too_large";
  if (f.offset_ut.norm() < o_.min_offset_ut) return "edge_offset_too_small";
  if (f.rotation_deg > o_.max_rotation_deg) return "edge_rotation_too_large";
  return nullptr;
}

double InterferenceFitStage::tolerance_ut(const domain::InterferenceModel& m, const Evidence& e) const {
  return std::max(o_.agree_ut, o_.agree_fraction * m.full_offset_ut(e.volume).norm()) + 2.0 * e.sigma_ut;
}

void InterferenceFitStage::early_check(Device& d, const FitJob& job) {
  const std::string& id = job.device;
  const Edge& e = job.edge;
  const int64_t newest_ns = job.end_ns;
  if (d.profiles.empty()) return;  // the fit it waited behind brought none
  domain::EdgeFitOptions fixed = o_.fit;
  const domain::InterferenceModel& ref = d.profiles[static_cast<size_t>(d.active >= 0 ? d.active : 0)].model;
  const double tau = e.audio_on ? ref.build_tau_s : ref.recover_tau_s;
  fixed.min_tau_s = fixed.max_tau_s = tau;
  fixed.tau_steps = 1;
  const domain::EdgeFit f = domain::fit_edge(window(d, e, newest_ns, job.gyro_bias), fixed);
  // A window so short may fail the fit's own checks: then the full window decides.
  if (!f.ok || f.rms_ut > o_.max_edge_rms_ut) return;
  const Evidence probe{e.t, e.audio_on, e.volume, f.offset_ut, f.offset_sigma_ut, tau};
  const int match = matching_profile(d, probe);
  if (match >= 0 && match == d.active && d.model.identified) return;
  if (match >= 0) {
    activate(id, d, match, newest_ns,
             format("profile %.0f of %.0f plays (checked %.0f s after the edge)", match + 1.0,
                    static_cast<double>(d.profiles.size()), s_of(newest_ns - e.t)),
             &probe);
    return;
  }
  if (!d.model.identified) return;
  reject_("model_disagrees_early");
  withdraw(id, d, newest_ns,
           format("an edge no profile explains, %.0f s after it: re-identifying", s_of(newest_ns - e.t)));
}

int InterferenceFitStage::matching_profile(const Device& d, const Evidence& e) const {
  int best = -1;
  double best_diff = 0;
  for (size_t i = 0; i < d.profiles.size(); ++i) {
    const domain::InterferenceModel& m = d.profiles[i].model;
    const double diff = (e.offset_ut - m.full_offset_ut(e.volume)).norm();
    if (diff <= tolerance_ut(m, e) && (best < 0 || diff < best_diff)) {
      best = static_cast<int>(i);
      best_diff = diff;
    }
  }
  return best;
}

void InterferenceFitStage::activate(const std::string& id, Device& d, int profile, int64_t sample_ns,
                                    const std::string& reason, const Evidence* session) {
  Profile& p = d.profiles[static_cast<size_t>(profile)];
  p.last_used_ns = sample_ns;
  if (superseded_) return;
  d.active = profile;
  d.model = p.model;
  d.model.identified = true;
  if (session != nullptr && session->audio_on) {
    // For the rest of the session that just started, the profile's offset at
    // its volume and the session's own edge, weighted by what each is worth
    // (the profile's spread over volumes and songs, the edge's sigma); the
    // profile's slope in volume is kept.
    const double sp = std::max(p.model.residual_ut, kSessionFloorUt);
    const double se = std::max(session->sigma_ut, kSessionFloorUt);
    const double wp = 1.0 / (sp * sp), we = 1.0 / (se * se);
    const Eigen::Vector3d full =
        (wp * p.model.full_offset_ut(session->volume) + we * session->offset_ut) / (wp + we);
    d.model.radio_offset_ut = full - session->volume * p.model.audio_offset_per_volume_ut;
    d.model.residual_ut = 1.0 / std::sqrt(wp + we);
  }
  publish(id, d, sample_ns, reason);
}

void InterferenceFitStage::add_evidence(const std::string& id, Device& d, const Edge& e, const domain::EdgeFit& f) {
  const Evidence ev{e.t, e.audio_on, e.volume, f.offset_ut, f.offset_sigma_ut, f.tau_s};
  const int match = matching_profile(d, ev);
  if (match >= 0) {
    Profile& p = d.profiles[static_cast<size_t>(match)];
    p.evidence.push_back(ev);
    if (p.evidence.size() > o_.max_edges) p.evidence.erase(p.evidence.begin());
    domain::InterferenceModel m;
    if (combine(p.evidence, &m) || p.evidence.size() == 1) p.model = m;  // a restored one refines from its first edge
    activate(id, d, match, e.t,
             format("profile %.0f of %.0f: %.0f edges, |offset| %.1f uT, residual %.2f uT", match + 1.0,
                    static_cast<double>(d.profiles.size()), static_cast<double>(p.evidence.size()),
                    p.model.radio_offset_ut.norm(), p.model.residual_ut),
             &ev);
    return;
  }
  // No profile explains it: with those unexplained edges it agrees with, a new one?
  std::vector<Evidence> group{ev};
  for (auto it = d.unmatched.rbegin(); it != d.unmatched.rend() && group.size() < o_.max_edges; ++it) {
    std::vector<Evidence> trial = group;
    trial.push_back(*it);
    domain::InterferenceModel m;
    if (combine(trial, &m)) group = trial;
  }
  domain::InterferenceModel m;
  if (group.size() >= o_.min_edges && combine(group, &m)) {
    d.unmatched.erase(std::remove_if(d.unmatched.begin(), d.unmatched.end(),
                                     [&](const Evidence& u) {
                                       return std::any_of(group.begin(), group.end(),
                                                          [&](const Evidence& g) { return g.t == u.t; });
                                     }),
                      d.unmatched.end());
    if (d.profiles.size() >= o_.max_profiles) {
      auto lru = std::min_element(d.profiles.begin(), d.profiles.end(),
                                  [](const Profile& a, const Profile& b) { return a.last_used_ns < b.last_used_ns; });
      d.profiles.erase(lru);
    }
    std::sort(group.begin(), group.end(), [](const Evidence& a, const Evidence& b) { return a.t < b.t; });
    d.profiles.push_back(Profile{group, m, e.t});
    activate(id, d, static_cast<int>(d.profiles.size() - 1), e.t,
             format("new profile %.0f from %.0f edges: |offset| %.1f uT, residual %.2f uT",
                    static_cast<double>(d.profiles.size()), static_cast<double>(group.size()),
                    m.radio_offset_ut.norm(), m.residual_ut));
    return;
  }
  d.unmatched.push_back(ev);
  if (d.unmatched.size() > o_.max_edges) d.unmatched.erase(d.unmatched.begin());
  if (d.model.identified) {
    reject_("model_disagrees_at_edge");
    withdraw(id, d, e.t, "an edge no profile explains: re-identifying");
  } else if (d.version == 0) {
    publish(id, d, e.t, format("%.0f edge(s) so far, %.0f agreeing needed", static_cast<double>(d.unmatched.size()),
                               static_cast<double>(o_.min_edges)));
  }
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
  d.active = -1;
  d.model.identified = false;
  publish(id, d, sample_ns, reason);
}

void InterferenceFitStage::publish(const std::string& id, Device& d, int64_t sample_ns, const std::string& reason) {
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
  m.edge_count(d.active >= 0 ? static_cast<uint32_t>(d.profiles[static_cast<size_t>(d.active)].evidence.size()) : 0u);
  m.fitter(o_.fitter);
  m.reason(reason.substr(0, 127));
  out_.push_back(m);
  d.last = m;
}

void InterferenceFitStage::restore(const msg::InterferenceModel& m, int64_t now_ns) {
  now_ns_ = now_ns;
  Device* d = device(m.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  d->version = m.version();
  const domain::InterferenceModel model = domain::interference_model_of(m);
  if (!model.identified) return;
  // The restored model is the device's one profile, in force until an edge
  // it does not explain; its first agreeing edge starts its evidence anew.
  d->profiles = {Profile{{}, model, m.sample_time_ns()}};
  activate(m.device_id().to_string(), *d, 0, m.sample_time_ns(), "restored from the state directory");
}

int64_t InterferenceFitStage::keep_from(const Device& d, int64_t window_clock_ns, int64_t newest_ns) const {
  // What the windows need (on the magnetometer's clock, where edges are):
  // pre_s before the edge followed and before each waiting fit's edge, with
  // the gyro sample held at a window's start (window(): 0.1 s); with neither,
  // pre_s before the next edge, which can come with any sample (1 s of slack
  // for the gyro's clock running ahead).
  const int64_t margin = ns_of(0.2);
  int64_t keep = window_clock_ns - ns_of(o_.pre_s + 1.0);
  if (d.pending) keep = std::min(keep, d.pending->t - ns_of(o_.pre_s) - margin);
  if (!d.waiting_from.empty()) keep = std::min(keep, d.waiting_from.front() - margin);
  // Bounded on the stream's own clock whatever stays pending or waits (a
  // magnetometer gone silent): the longest window plus max_fit_wait_s.
  return std::max(keep, newest_ns - ns_of(o_.pre_s + o_.post_s + 1.0 + o_.max_fit_wait_s));
}

void InterferenceFitStage::trim(Device& d, int64_t newest_ns) {
  const int64_t keep = keep_from(d, newest_ns, newest_ns);
  while (!d.mag.empty() && d.mag.front().t < keep) d.mag.pop_front();
  while (!d.gyro.empty() && d.gyro.front().t < keep) d.gyro.pop_front();
}

std::vector<msg::InterferenceModel> InterferenceFitStage::in_force() const {
  std::vector<msg::InterferenceModel> v;
  for (const auto& [id, d] : devices_)
    if (d.last) v.push_back(*d.last);
  return v;
}

std::vector<msg::InterferenceModel> InterferenceFitStage::take() {
  std::vector<msg::InterferenceModel> v;
  v.swap(out_);
  return v;
}

size_t InterferenceFitStage::buffered(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? 0 : it->second.mag.size() + it->second.gyro.size();
}

const domain::InterferenceModel* InterferenceFitStage::model(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? nullptr : &it->second.model;
}

}  // namespace earmag::interference
