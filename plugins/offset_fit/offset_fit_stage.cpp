#include "offset_fit_stage.h"
#include "calibration_checks.h"
#include "fit_judgement.h"
#include "reference_intake.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earmag::offset_fit {
namespace {

constexpr double kNsPerS = 1e9;
// Leave-one-out refits among at most this many references (each a solve).
constexpr size_t kMaxLeaveOneOut = 8;

// Why the device's references did not make a calibration, as a reject counter.
const char* failure_counter(Failure f) {
  switch (f) {
    case Failure::kNone: return "";
    case Failure::kNotObservable: return "fit_not_observable";
    case Failure::kSanity: return "sanity_check_failed";
    case Failure::kResidual: return "fit_residual_too_large";
    case Failure::kFitFailed: return "fit_failed";
  }
  return "";
}

}  // namespace

OffsetFitStage::OffsetFitStage(StageOptions options, fit::RejectFn reject, fit::LogFn warn)
    : o_(std::move(options)),
      reject_(std::move(reject)),
      warn_(std::move(warn)),
      book_({"offset_fit", o_.state_dir}, reject_, warn_) {}

size_t OffsetFitStage::restore() {
  size_t restored = 0;
  for (auto& [id, loaded] : book_.load()) {
    Device& d = devices_[id];
    ++restored;
    const nlohmann::json& x = loaded.extra;
    if (!x.is_object() || !x.contains("references") || !x.at("references").is_array()) continue;
    for (const auto& j : x.at("references")) {
      std::string error;
      std::optional<fit::Reference> r = fit::reference_from_json(j, &error);
      if (!r) {
        // One bad entry costs that reference, not the device's calibration.
        reject_("state_reference_corrupt");
        warn_("offset_fit: ignoring a stored reference of " + id + ": " + error);
        continue;
      }
      r->device_id = id;
      d.refs.push_back(*r);
    }
    std::sort(d.refs.begin(), d.refs.end(),
              [](const fit::Reference& a, const fit::Reference& b) { return a.sample_time_ns < b.sample_time_ns; });
    if (!d.refs.empty()) d.last_time_ns = d.refs.back().sample_time_ns;
  }
  if (o_.restore_as_prior)
    for (auto& [id, d] : devices_) {
      const msg::Calibration* cur = book_.current(id);
      if (cur == nullptr || cur->state() != msg::CALIBRATION_COMMITTED) continue;
      // What was right before the restart may not be now (the bud went into
      // its case meanwhile): a prior, until a reference or the drift monitor
      // says. Stamped with the stored receive time: a stage reads no clock.
      msg::Calibration prior = *cur;
      prior.state(msg::CALIBRATION_PROVISIONAL);
      prior.usable(true);
      const double own = std::max<double>(cur->heading_sigma_deg(), std::max(0.0f, cur->residual_deg()));
      prior.heading_sigma_deg(static_cast<float>(std::hypot(own, o_.restored_sigma_deg)));
      d.reason = fit::format("restored prior (version %u): awaiting a reference", cur->version());
      fit::set_text(prior.reason(), d.reason);
      book_.publish_unpersisted(prior, cur->receive_time_ns());
    }
  return restored;
}

OffsetFitStage::Device* OffsetFitStage::device(const std::string& id) {
  return fit::device_slot(devices_, id, o_.max_devices, reject_);
}

void OffsetFitStage::prune(Device& d, int64_t now_ns) {
  const double max_age_ns = o_.max_reference_age_s * kNsPerS;
  d.refs.erase(std::remove_if(d.refs.begin(), d.refs.end(),
                              [&](const fit::Reference& r) {
                                return static_cast<double>(now_ns - r.sample_time_ns) > max_age_ns;
                              }),
               d.refs.end());
  while (d.refs.size() > std::max<uint32_t>(o_.max_references, 2)) {
    // Evict the older of the closest pair in heading: it adds the least
    // diversity. References are in time order, so that is the pair's first,
    // and the newest (which the sanity check needs) is never evicted.
    size_t victim = 0;
    double closest = 1e9;
    for (size_t i = 0; i < d.refs.size(); ++i)
      for (size_t j = i + 1; j < d.refs.size(); ++j) {
        const double gap =
            std::abs(domain::angle_diff_deg(d.refs[i].phone_heading_deg, d.refs[j].phone_heading_deg));
        if (gap < closest) {
          closest = gap;
          victim = i;
        }
      }
    d.refs.erase(d.refs.begin() + static_cast<std::ptrdiff_t>(victim));
  }
}

domain::ExpectedField OffsetFitStage::expected_field(int64_t t_ns) {
  domain::ExpectedField none;
  switch (o_.magnitude) {
    case MagnitudeSource::kNone: return none;
    case MagnitudeSource::kFixed: {
      domain::ExpectedField f;
      f.total_ut = o_.expected_field_ut;  // horizontal unknown (0)
      return f;
    }
    case MagnitudeSource::kWmm: {
      auto f = domain::wmm_field(o_.field_source, t_ns);
      if (f) return *f;
      reject_("wmm_unavailable");
      if (!wmm_warned_) {
        wmm_warned_ = true;
        warn_("offset_fit: no field magnitude constraint: " + f.error().message);
      }
      return none;
    }
  }
  return none;
}

nlohmann::json OffsetFitStage::extra(const Device& d) const {
  nlohmann::json refs = nlohmann::json::array();
  for (const auto& r : d.refs) refs.push_back(fit::reference_to_json(r));
  return nlohmann::json{{"references", refs}};
}

std::vector<msg::Calibration> OffsetFitStage::on_reference(const msg::CalibrationReference& m, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  const auto admitted =
      fit::admit_reference(m, o_.limits, {o_.max_reference_age_s, o_.max_clock_skew_s}, now_ns, reject_);
  if (!admitted) return out;
  const fit::Reference& ref = *admitted;
  Device* d = device(ref.device_id);
  if (d == nullptr) return out;
  // The same candidate delivered twice (a reliable topic may redeliver);
  // ids alone could repeat after an upstream restart, times do not.
  for (const auto& r : d->refs)
    if (r.candidate_id == ref.candidate_id && r.sample_time_ns == ref.sample_time_ns) {
      reject_("reference_duplicate");
      return out;
    }
  if (ref.sample_time_ns <= d->last_time_ns) {
    reject_("reference_time_backwards");
    return out;
  }
  d->refs.push_back(ref);
  d->last_time_ns = ref.sample_time_ns;
  prune(*d, now_ns);
  evaluate(ref.device_id, *d, now_ns, out);
  // A publication persisted the references with it; without one they are
  // persisted alone: an accepted reference survives a crash (issue 15).
  if (out.empty()) book_.persist_state(ref.device_id, extra(*d));
  return out;
}

std::vector<msg::Calibration> OffsetFitStage::on_health(const msg::CalibrationHealth& h, int64_t now_ns) {
  std::vector<msg::Calibration> out;
  const std::string id = h.device_id().to_string();
  // The verdict says the offsets changed by its sample time: what was
  // measured before then describes the old offsets.
  auto forget_older = [&](Device& dev) {
    dev.refs.erase(std::remove_if(dev.refs.begin(), dev.refs.end(),
                                  [&](const fit::Reference& r) { return r.sample_time_ns <= h.sample_time_ns(); }),
                   dev.refs.end());
  };
  if (!book_.invalidates(h)) {
    // Nothing in force to drop, but a dropped calibration is still watched:
    // when its offsets are seen to move again (the magnet went as it came),
    // the references collected in between describe offsets that are gone.
    // Likewise before any calibration (version 0) or for a provisional one,
    // for what shows in the data whatever the calibration's quality (the bud
    // came back from its case, a step of the field): a provisional one
    // failed its checks, so the phone or gyro disagreeing with it is no news.
    const msg::Calibration* cur = book_.current(id);
    auto it = devices_.find(id);
    const bool data_event = h.cause() == msg::HEALTH_CAUSE_GAP || h.cause() == msg::HEALTH_CAUSE_JUMP ||
                            h.cause() == msg::HEALTH_CAUSE_MAGNITUDE;
    const bool judged =
        cur == nullptr ? h.calibration_version() == 0 && data_event
        : cur->state() == msg::CALIBRATION_DROPPED ? h.calibration_version() == cur->version()
        : cur->state() == msg::CALIBRATION_PROVISIONAL && h.calibration_version() == cur->version() && data_event;
    if (h.state() == msg::HEALTH_INVALID && h.cause() != msg::HEALTH_CAUSE_RADIO &&
        h.cause() != msg::HEALTH_CAUSE_NONE && judged && it != devices_.end()) {
      const size_t before = it->second.refs.size();
      forget_older(it->second);
      if (it->second.refs.size() < before) {
        reject_("references_outdated_by_health");
        book_.persist_state(id, extra(it->second));
      }
    }
    return out;
  }
  Device* d = device(id);
  if (d == nullptr) return out;
  const msg::Calibration* condemned = book_.current(id);
  if (condemned->state() == msg::CALIBRATION_PROVISIONAL && !condemned->usable()) {
    // Two references disagreed and nothing said which was bad: the monitor
    // now says this calibration is wrong, so the references it agrees with
    // are the bad ones; the others stay.
    d->refs.erase(std::remove_if(d->refs.begin(), d->refs.end(),
                                 [&](const fit::Reference& r) {
                                   return std::abs(residual_at(*condemned, r)) <= o_.sanity_threshold_deg;
                                 }),
                  d->refs.end());
  } else {
    forget_older(*d);
  }
  d->failed_checks = 0;
  d->fit.reset();
  d->one_reference_average = false;
  d->reason = "dropped: health invalid: " + h.reason().to_string();
  out.push_back(book_.publish(fit::dropped_from(*book_.current(id), h.sample_time_ns(), d->reason), now_ns,
                              extra(*d)));
  prune(*d, now_ns);
  evaluate(id, *d, now_ns, out);
  return out;
}

bool OffsetFitStage::adopt_agreeing_subset(Device& d, const msg::Calibration* cur, size_t min_refs, Judgement& j) {
  const size_t n = d.refs.size();
  // Offsets move in time (a bud back from its case, a magnet taken away), so
  // the newest references that agree are the calibration and the older ones
  // describe offsets that are gone: the longest newest run that passes.
  for (size_t m = n - 1; m >= min_refs; --m) {
    const std::vector<fit::Reference> newest(d.refs.end() - static_cast<std::ptrdiff_t>(m), d.refs.end());
    Judgement t = judge(newest, cur, false);
    if (t.failure != Failure::kNone) continue;
    d.refs = newest;
    reject_("references_outdated_by_disagreement");
    // First, so that the 128 characters of Calibration.reason keep it.
    t.summary = fit::format("%zu older references disagreed and were forgotten; ", n - m) + t.summary;
    j = std::move(t);
    return true;
  }
  // Or one bad reference among few (a landscape or head-turn unlock the
  // checks let through): all but that one agree. Among many the robust
  // loss already discounts it.
  if (n - 1 < min_refs || n > kMaxLeaveOneOut) return false;
  for (size_t skip = 1; skip + 1 < n; ++skip) {  // without the oldest or the newest: the run above, or none
    std::vector<fit::Reference> rest = d.refs;
    rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(skip));
    Judgement t = judge(rest, cur, false);
    if (t.failure != Failure::kNone) continue;
    d.refs = rest;
    reject_("reference_outlier_forgotten");
    t.summary = fit::format("reference %zu of %zu disagreed and was forgotten; ", skip + 1, n) + t.summary;
    j = std::move(t);
    return true;
  }
  return false;
}

// The calibration in force, at the newest reference: the paper's sanity
// check, for a committed calibration and a usable provisional one (one
// reference, or a restored prior) alike.
OffsetFitStage::InForce OffsetFitStage::in_force_at_newest(const msg::Calibration* cur, const Device& d) const {
  InForce f;
  f.committed = cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED;
  f.vouched = usable_provisional(cur);
  f.in_force = f.committed || f.vouched;
  f.off_deg = f.in_force ? residual_at(*cur, d.refs.back()) : 0.0;
  f.limit_deg = o_.sanity_threshold_deg + (f.in_force ? std::max(0.0f, cur->residual_deg()) : 0.0f);
  f.agrees = std::abs(f.off_deg) <= f.limit_deg;
  return f;
}

void OffsetFitStage::evaluate(const std::string& id, Device& d, int64_t now_ns,
                              std::vector<msg::Calibration>& out) {
  const size_t n = d.refs.size();
  const uint32_t min_refs = std::max<uint32_t>(o_.min_references, 2);
  const msg::Calibration* cur = book_.current(id);
  if (n < min_refs) {
    if (n == 1 && o_.first_reference_provisional && !(cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED)) {
      publish_first_reference(id, d, now_ns, out);
      return;
    }
    d.reason = fit::format("collecting: %zu of %u references", n, min_refs);
    return;
  }
  Judgement j = judge(d.refs, cur, true);
  const InForce f = in_force_at_newest(cur, d);
  if (f.committed && d.one_reference_average && f.agrees && j.failure == Failure::kNotObservable &&
      commit_confirmed(id, d, *cur,
                       fit::format("again by the newest reference (%.1f deg; no fit yet: ", f.off_deg) + j.why + ")",
                       now_ns, out))
    return;
  hold_to_the_calibration_in_force(f, d, j);
  // The references disagree and no calibration says which are right.
  if (!f.committed && (j.failure == Failure::kSanity || j.failure == Failure::kResidual) && n > min_refs)
    adopt_agreeing_subset(d, cur, min_refs, j);
  if (!f.committed && j.failure != Failure::kNone && j.failure != Failure::kFitFailed &&
      settle_without_a_fit(id, d, cur, f, j, now_ns, out))
    return;
  publish_judgement(id, d, cur, f.committed, j, now_ns, out);
}

// Far beyond what its own references scatter, the offsets of the calibration
// in force have moved (or the reference is bad). Either way a refit would
// blend it with references from before, passing its checks with a
// calibration that is right for neither (a creep fits that way); it counts as
// a failed check instead, and the next reference, or the drift monitor's
// phone check, decides. And a committed fit the field magnitude agreed with is
// not replaced by one that had to drop it: the place has not changed since,
// so the newer references disagreeing with the Earth's field more likely hold
// a bad one (a head turn the checks let through) than a truth the magnitude
// hides. It counts as a failed check: if the disagreement persists, the
// calibration is dropped and refitted from the newer references.
void OffsetFitStage::hold_to_the_calibration_in_force(const InForce& f, const Device& d, Judgement& j) const {
  if (f.in_force && !f.agrees && j.failure == Failure::kNone) {
    j.failure = Failure::kSanity;
    j.why = fit::format("the calibration in force is %.1f deg off at the newest reference (limit %.1f)", f.off_deg,
                        f.limit_deg);
  }
  if (f.committed && d.magnitude_trusted && !j.magnitude_trusted && j.failure == Failure::kNone) {
    j.failure = Failure::kResidual;
    j.why = "the refit disagrees with the field magnitude the calibration in force agreed with";
  }
}

// No fit passes yet: a one-reference calibration confirmed by another
// reference is committed instead (first_calibration.cpp) — the usable one in
// force when the newest reference agrees with it, else the newest one's own
// when the previous reference agrees with that; a usable one the newest
// disagrees with is withdrawn. true when that published (evaluate is done).
bool OffsetFitStage::settle_without_a_fit(const std::string& id, Device& d, const msg::Calibration* cur,
                                          const InForce& f, const Judgement& j, int64_t now_ns,
                                          std::vector<msg::Calibration>& out) {
  if (f.vouched && f.agrees &&
      commit_confirmed(id, d, *cur, fit::format("by the newest reference (%.1f deg; no fit yet: ", f.off_deg) + j.why + ")",
                       now_ns, out))
    return true;
  if (confirm_newest(id, d, now_ns, out)) return true;
  if (!(f.vouched && !f.agrees)) return false;
  // The pair disagrees and nothing says which reference is bad: headings
  // must not use the provisional calibration any more. Withdrawn as it is,
  // so that the drift monitor's verdict on it (or the next reference) tells
  // which reference it came from.
  reject_("sanity_check_failed");
  msg::Calibration c = *cur;
  c.usable(false);
  d.reason = fit::format("sanity check failed: provisional version %u is %.1f deg off at the newest reference",
                         cur->version(), f.off_deg);
  fit::set_text(c.reason(), d.reason);
  out.push_back(book_.publish(c, now_ns, extra(d)));
  return true;
}

// The fit as a calibration: committed when it passed, PROVISIONAL before a
// first commit, nothing when the references cannot determine it; against a
// committed calibration a failed check is counted (and enough in a row drop it).
void OffsetFitStage::publish_judgement(const std::string& id, Device& d, const msg::Calibration* cur, bool committed,
                                       const Judgement& j, int64_t now_ns, std::vector<msg::Calibration>& out) {
  d.fit = j.res;
  if (j.failure == Failure::kFitFailed) {
    reject_("fit_failed");
    d.reason = j.why;
    warn_("offset_fit: " + id + ": " + d.reason);
    return;
  }
  const SolveResult& res = j.res;
  msg::Calibration c;
  c.device_id(id);
  c.sample_time_ns(d.refs.back().sample_time_ns);
  c.offset_x_ut(static_cast<float>(res.calibration.offset_ut.x()));
  c.offset_y_ut(static_cast<float>(res.calibration.offset_ut.y()));
  c.offset_z_ut(static_cast<float>(res.calibration.offset_ut.z()));
  c.scale_ratio(static_cast<float>(res.calibration.scale_ratio));
  c.scale_ratio_estimated(j.so.estimate_scale_ratio);
  c.residual_deg(static_cast<float>(res.rms_deg));
  c.reference_count(static_cast<uint32_t>(d.refs.size()));
  c.heading_spread_deg(static_cast<float>(j.spread));
  // φ as the references saw it (the prior when it was not estimated).
  c.facing_offset_deg(static_cast<float>(res.facing_offset_deg));

  if (j.failure == Failure::kNone) {
    d.failed_checks = 0;
    d.one_reference_average = false;
    d.magnitude_trusted = j.magnitude_trusted;
    d.reason = "committed: " + j.summary;
    c.state(msg::CALIBRATION_COMMITTED);
    fit::set_text(c.reason(), d.reason);
    out.push_back(book_.publish(c, now_ns, extra(d)));
    return;
  }
  if (!committed && j.failure == Failure::kNotObservable) {
    // What the references cannot determine is not worth publishing, even as
    // PROVISIONAL (over a narrow arc the offsets can be anything); the count
    // and the reason say why there is nothing yet.
    reject_(failure_counter(j.failure));
    d.reason = j.why + "; " + j.summary;
    return;
  }
  if (!committed) {
    d.reason = j.why + "; " + j.summary;
    c.state(msg::CALIBRATION_PROVISIONAL);
    fit::set_text(c.reason(), d.reason);
    out.push_back(book_.publish(c, now_ns, extra(d)));
    return;
  }
  // A good calibration is in force: keep it, count why this fit is not better.
  reject_(failure_counter(j.failure));
  d.reason = j.why + " (keeping version " + std::to_string(cur->version()) + ")";
  if (j.failure == Failure::kNotObservable) return;  // says nothing about the offsets
  count_failed_check(id, d, *cur, j.why, now_ns, out);
}

// The newest references keep disagreeing with what the older ones say: after
// failed_checks_to_drop in a row the offsets have moved. The calibration is
// withdrawn and the references from the first failure on start again.
void OffsetFitStage::count_failed_check(const std::string& id, Device& d, const msg::Calibration& cur,
                                        const std::string& why, int64_t now_ns, std::vector<msg::Calibration>& out) {
  if (d.failed_checks++ == 0) d.first_failure_time_ns = d.refs.back().sample_time_ns;
  if (o_.failed_checks_to_drop == 0 || d.failed_checks < o_.failed_checks_to_drop) return;
  const std::string reason = fit::format("dropped: %u failed checks in a row, last: ", d.failed_checks) + why;
  const int64_t first = d.first_failure_time_ns;
  d.refs.erase(std::remove_if(d.refs.begin(), d.refs.end(),
                              [&](const fit::Reference& r) { return r.sample_time_ns < first; }),
               d.refs.end());
  d.failed_checks = 0;
  d.one_reference_average = false;
  d.reason = reason;
  out.push_back(book_.publish(fit::dropped_from(cur, d.refs.back().sample_time_ns, reason), now_ns, extra(d)));
  evaluate(id, d, now_ns, out);  // no longer committed: at most one more level
}

size_t OffsetFitStage::reference_count(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() ? 0 : it->second.refs.size();
}

const SolveResult* OffsetFitStage::last_fit(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() || !it->second.fit ? nullptr : &*it->second.fit;
}

const std::string* OffsetFitStage::last_reason(const std::string& id) const {
  auto it = devices_.find(id);
  return it == devices_.end() ? nullptr : &it->second.reason;
}

}  // namespace earmag::offset_fit
