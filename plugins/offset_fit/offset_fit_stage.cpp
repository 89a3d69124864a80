#include "offset_fit_stage.h"
#include "calibration_checks.h"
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
enum class Failure { kNone, kNotObservable, kSanity, kResidual, kFitFailed };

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

fit::ExpectedField OffsetFitStage::expected_field(int64_t t_ns) {
  fit::ExpectedField none;
  switch (o_.magnitude) {
    case MagnitudeSource::kNone: return none;
    case MagnitudeSource::kFixed: {
      fit::ExpectedField f;
      f.total_ut = o_.expected_field_ut;  // horizontal unknown (0)
      return f;
    }
    case MagnitudeSource::kWmm: {
      auto f = fit::wmm_field(o_.field_source, t_ns);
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
      if (it->second.refs.size() < before) reject_("references_outdated_by_health");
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

// Largest change of a reference's heading (deg) when the z offset of the
// fit moves by z_sigma_ut: what holding an unknown z at 0 can cost at the
// references' tilts.
double unknown_z_turn_deg(const std::vector<fit::Reference>& refs, const SolveResult& res, double z_sigma_ut) {
  double worst = 0;
  for (const double sign : {1.0, -1.0}) {  // not symmetric: the field's vertical part adds on one side
    domain::FieldCalibration moved = res.calibration;
    moved.offset_ut.z() += sign * z_sigma_ut;
    for (const auto& r : refs) {
      const double turn = std::abs(domain::angle_diff_deg(heading_residual_deg(r, moved, res.facing_offset_deg),
                                                           heading_residual_deg(r, res.calibration, res.facing_offset_deg)));
      if (!std::isfinite(turn)) return std::numeric_limits<double>::infinity();  // no heading there: unknown
      worst = std::max(worst, turn);
    }
  }
  return worst;
}

// One fit of a set of references and the verdict on it, before anything is published.
struct OffsetFitStage::Judgement {
  SolveResult res;
  SolveOptions so;
  Failure failure = Failure::kNone;
  std::string why;      // the failure, for a person
  std::string summary;  // what was fitted
  double spread = 0;    // heading span of the references, deg
  bool magnitude_trusted = false;  // the field magnitude constrained the fit (it agreed with the headings)
};

OffsetFitStage::Judgement OffsetFitStage::judge(const std::vector<fit::Reference>& refs, const msg::Calibration* cur,
                                                bool count) {
  Judgement j;
  const size_t n = refs.size();
  std::vector<double> headings;
  std::vector<Eigen::Vector3d> ups;
  for (const auto& r : refs) {
    headings.push_back(r.phone_heading_deg);
    ups.push_back(r.up);
  }
  const double spread = fit::heading_span_deg(headings);
  const double gravity_spread = fit::max_pairwise_angle_deg(ups);
  const bool narrow = spread < o_.min_heading_spread_deg;
  const bool hold_phi = narrow && o_.narrow_arc_commit;
  const fit::ExpectedField field = expected_field(refs.back().sample_time_ns);

  const bool committed = cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED;
  SolveOptions base = o_.solver;
  // A committed calibration is the best prior for what this fit cannot
  // determine (z at one tilt, R, φ); after a drop nothing is known.
  base.prior_offset_ut = committed ? Eigen::Vector3d(cur->offset_x_ut(), cur->offset_y_ut(), cur->offset_z_ut())
                                   : Eigen::Vector3d::Zero();
  base.prior_scale_ratio = committed ? cur->scale_ratio() : 1.0;
  base.prior_facing_offset_deg = committed ? cur->facing_offset_deg() : 0.0;

  // Over a narrow arc the magnitude decides the offset along the field, so
  // the field there matters more than the model's: the phone measured it at
  // every reference (reference_checks held it within field_tolerance of
  // WMM). Its median, with WMM's inclination, and weighted by how well a
  // phone knows it; elsewhere WMM, whose agreement the check below tests.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double magnitude = field.total_ut, vertical = field.horizontal_ut > 0 ? -field.down_ut : nan;
  bool phone_magnitude = false;
  if (hold_phi && o_.phone_magnitude_sigma_ut > 0 && field.total_ut > 0) {
    std::vector<double> pf;
    for (const auto& r : refs)
      if (r.phone_field_ut > 0) pf.push_back(r.phone_field_ut);
    if (pf.size() == refs.size()) {
      std::nth_element(pf.begin(), pf.begin() + static_cast<long>(pf.size() / 2), pf.end());
      const double local = pf[pf.size() / 2];
      vertical *= local / field.total_ut;
      magnitude = local;
      phone_magnitude = true;
    }
  }
  SolveOptions so;
  SolveResult res;
  std::string fixed_note, magnitude_note;
  // Chooses the free parameters, solves, and while a free optional
  // parameter is worse determined than its limit fixes the worst one and
  // solves again.
  auto fit_with = [&](double magnitude_ut, double vertical_ut) {
    so = base;
    so.expected_field_ut = magnitude_ut;
    so.expected_vertical_ut = vertical_ut;
    so.estimate_z = false;
    so.estimate_scale_ratio = false;
    // Keep at least two more equations than unknowns, so residuals mean
    // something: one heading per reference, and its |B| and vertical
    // component when the field residuals are on (without them a
    // committed-looking fit could hold z at an uninformed prior of 0 while
    // its tilt makes z turn the heading). Two references so give six.
    int unknowns = 2;
    const int per_reference = 1 + (magnitude_ut > 0 ? 1 : 0) + (magnitude_ut > 0 && std::isfinite(vertical_ut) ? 1 : 0);
    const int equations = static_cast<int>(n) * per_reference;
    auto room = [&] { return equations >= unknowns + 2; };
    // φ has its prior, so it is always free, but it still takes information:
    // it counts as an unknown when deciding what else the references can carry.
    so.estimate_facing_offset = o_.estimate_facing_offset && !hold_phi;
    // Over a narrow arc the headings fix only the offset across the field:
    // the Earth's magnitude and vertical component must fix the rest.
    if (phone_magnitude)
      so.magnitude_weight_deg_per_ut = o_.solver.reference_noise_deg / o_.phone_magnitude_sigma_ut;
    // The Earth's vertical component is known as well as its magnitude and
    // pins z at any tilt and latitude (near the magnetic equator, where the
    // field is nearly horizontal, the magnitude alone hardly does).
    so.vertical_weight_deg_per_ut =
        magnitude_ut > 0 && std::isfinite(vertical_ut) ? so.magnitude_weight_deg_per_ut : 0.0;
    so.facing_offset_prior_sigma_deg = o_.facing_offset_prior_sigma_deg;
    if (so.estimate_facing_offset) ++unknowns;
    if ((gravity_spread >= o_.min_gravity_spread_deg || magnitude_ut > 0) && room()) {
      so.estimate_z = true;
      ++unknowns;
    }
    // The magnitude constrains mostly z; with z held, a magnitude the held z
    // cannot meet would only drag x and y.
    if (!so.estimate_z) so.expected_field_ut = so.vertical_weight_deg_per_ut = 0;
    if (o_.estimate_scale_ratio && spread >= o_.scale_ratio_min_spread_deg && room()) {
      so.estimate_scale_ratio = true;
      ++unknowns;
    }
    std::string fixed;
    for (int round = 0; round < 4; ++round) {
      res = solve(refs, so);
      if (!res.converged) break;
      struct Candidate { bool* flag; int index; double limit; const char* name; };
      const Candidate candidates[] = {
          {&so.estimate_scale_ratio, kScaleRatio, o_.max_scale_ratio_sigma, "R"},
          {&so.estimate_z, kOffsetZ, o_.max_z_sigma_ut, "z"},
      };
      const Candidate* worst = nullptr;
      double worst_ratio = 1.0;
      for (const auto& c : candidates) {
        if (!*c.flag) continue;
        // Over a narrow arc z is what the magnitude and vertical pin: holding
        // it would leave the offset along the field to nothing at all.
        if (hold_phi && c.index == kOffsetZ) continue;
        double limit = c.limit;
        if (c.index == kOffsetZ) {
          // Where z hardly turns a heading (a strong horizontal field, small
          // tilts) a loosely determined z still beats z held at a guess:
          // what counts is the heading its sigma costs at these references.
          const double per_ut = unknown_z_turn_deg(refs, res, 1.0);
          if (per_ut > 0) limit = std::max(limit, o_.max_z_heading_sigma_deg / per_ut);
        }
        const double ratio = res.sigma(c.index) / limit;
        if (!(ratio <= worst_ratio)) {  // NaN or infinite σ counts as worst
          worst = &c;
          worst_ratio = std::isfinite(ratio) ? ratio : 1e300;
        }
      }
      if (worst == nullptr) break;
      *worst->flag = false;
      fixed += std::string(fixed.empty() ? "" : ",") + worst->name;
      if (!so.estimate_z && so.expected_field_ut > 0) {
        so.expected_field_ut = so.vertical_weight_deg_per_ut = 0;  // as above
        // Without the field residuals only the headings are equations: R
        // stays free only if they still leave two to spare.
        const int heading_unknowns = 2 + (so.estimate_facing_offset ? 1 : 0) + 1;
        if (so.estimate_scale_ratio && static_cast<int>(n) < heading_unknowns + 2) {
          so.estimate_scale_ratio = false;
          fixed += ",R";
        }
      }
    }
    fixed_note = fixed.empty() ? "" : " (fixed " + fixed + ")";
  };
  fit_with(magnitude, vertical);
  // Only a fit whose offsets the headings determine can judge the magnitude.
  // (Also when z was fixed again for its sigma: a magnitude no offset can meet
  // is why z was ill-determined.)
  if (res.converged && magnitude > 0 && (!narrow || hold_phi)) {
    // The magnitude is trusted only if the fit agrees with it where the
    // headings, not the magnitude, decide: the horizontal field, which WMM
    // also predicts (for a fixed magnitude only the total can be compared).
    // A gateway configured for another place, a magnetic anomaly or a gain
    // far from 1 shows here; the constraint is then dropped rather than
    // allowed to bend z. (Rescaling it instead would be right for a gain
    // error only: another place also has another inclination.)
    const bool horizontal = field.horizontal_ut > 0;
    const double measured = horizontal ? res.mean_horizontal_ut : res.mean_total_ut;
    // With the phones' |B| the expectation is theirs, at WMM's inclination.
    const double local = phone_magnitude ? magnitude / field.total_ut : 1.0;
    const double expected = (horizontal ? field.horizontal_ut : field.total_ut) * local;
    if (!(std::abs(measured - expected) <= o_.magnitude_tolerance * expected)) {
      if (count) reject_("magnitude_distrusted");
      magnitude_note = fit::format(" (magnitude off: %s %.1f vs %.1f uT)", horizontal ? "H" : "F", measured, expected);
      fit_with(0.0, nan);
    } else {
      j.magnitude_trusted = true;
    }
  }
  j.res = res;
  j.so = so;
  if (!res.converged) {
    j.failure = Failure::kFitFailed;
    j.why = "fit failed: " + res.message;
    return j;
  }

  const double latest = res.residuals_deg.back();
  const double offset_sigma = std::max(res.sigma(kOffsetX), res.sigma(kOffsetY));
  double z_turn = 0;  // what an unknown z costs, computed only when z is held without a prior
  Failure failure = Failure::kNone;
  std::string why;
  if (narrow && !hold_phi) {
    failure = Failure::kNotObservable;
    why = fit::format("not observable: heading span %.1f < %.1f deg", spread, o_.min_heading_spread_deg);
  } else if (hold_phi && !(so.expected_field_ut > 0 && so.estimate_z)) {
    // Over a narrow arc the headings say nothing about the offset along the
    // field; without a trusted magnitude (and z free) nothing else does.
    failure = Failure::kNotObservable;
    why = fit::format("not observable: heading span %.1f < %.1f deg and no trusted field magnitude", spread,
                      o_.min_heading_spread_deg);
  } else if (!so.estimate_z && !committed &&
             !((z_turn = unknown_z_turn_deg(refs, res, o_.unknown_z_sigma_ut)) <= o_.unknown_z_max_turn_deg)) {
    // z held at 0 is a guess, not a prior: a tilted bud turns its heading by
    // the z offset's projection on the horizontal (10 deg for 20 uT at 10 deg
    // of roll where the horizontal field is 19 uT), which references at about
    // one tilt cannot show. Where the horizontal field is strong (near the
    // magnetic equator) the same z turns headings little, and the guess may stand.
    failure = Failure::kNotObservable;
    why = fit::format("not observable: z offset not determined%s%s; an unknown z (%.0f uT) would turn the "
                      "headings by up to %.1f deg (limit %.1f)",
                      fixed_note.c_str(), magnitude_note.c_str(), o_.unknown_z_sigma_ut, z_turn,
                      o_.unknown_z_max_turn_deg);
  } else if (!(res.condition_number <= o_.max_condition_number)) {
    failure = Failure::kNotObservable;
    why = fit::format("not observable: condition number %.3g > %.3g", res.condition_number,
                      o_.max_condition_number);
  } else if (const double limit = hold_phi ? o_.narrow_arc_max_offset_sigma_ut : o_.max_offset_sigma_ut;
             !(offset_sigma <= limit)) {
    failure = Failure::kNotObservable;
    why = fit::format("not observable: offset sigma %.2g > %.2g uT", offset_sigma, limit);
  } else if (!(std::abs(latest) <= o_.sanity_threshold_deg)) {
    failure = Failure::kSanity;
    why = fit::format("sanity check failed: %.1f deg at the newest reference", latest);
  } else if (!(res.rms_deg <= o_.max_residual_deg)) {
    failure = Failure::kResidual;
    why = fit::format("residual too large: %.1f deg rms", res.rms_deg);
  } else if (!(res.outliers <= o_.max_outlier_fraction * static_cast<double>(n))) {
    // The robust loss tolerates a bad reference or two; when many disagree
    // the references describe more than one calibration.
    failure = Failure::kResidual;
    why = fit::format("too many outliers: %d of %zu", res.outliers, n);
  } else if (so.estimate_facing_offset && o_.facing_offset_prior_sigma_deg > 0 &&
             (!(std::abs(res.facing_offset_deg - so.prior_facing_offset_deg) <= 3.0 * o_.facing_offset_prior_sigma_deg) ||
              std::abs(res.facing_offset_deg) >= so.max_facing_offset_deg - 0.05)) {  // or pinned at its bound
    // A bud sits in an ear with a few degrees of yaw; a fit that needs three
    // times the prior's spread of it is bending to references that disagree
    // (offsets moved between them), not measuring a mounting.
    failure = Failure::kResidual;
    why = fit::format("facing offset %.1f deg beyond 3 sigma of its prior (%.1f +- %.1f) or at its bound: the "
                      "references disagree",
                      res.facing_offset_deg, so.prior_facing_offset_deg, o_.facing_offset_prior_sigma_deg);
  } else if (const FieldSpread f = field_spread(refs, res.calibration);
             !(std::max(f.total_ut, f.vertical_ut) <= o_.max_field_spread_ut)) {
    // Under one calibration every reference sees the same Earth's field:
    // the same |B| and the same vertical component. Headings alone cannot
    // tell references taken under two sets of offsets apart when there are
    // hardly more of them than unknowns (a few references either side of a
    // creep fit well enough); the field they calibrate to can.
    failure = Failure::kResidual;
    why = fit::format("references disagree on the field: |B| spread %.1f, vertical %.1f uT (limit %.1f)",
                      f.total_ut, f.vertical_ut, o_.max_field_spread_ut);
  }

  std::string estimated = "xy";
  if (so.estimate_z) estimated += ",z";
  if (so.estimate_scale_ratio) estimated += ",R";
  if (so.estimate_facing_offset) estimated += ",phi";
  const std::string summary =
      fit::format("%zu refs, span %.0f deg, rms %.2f deg, %d outl, phi %.1f deg, fit %s", n, spread,
                  res.rms_deg, res.outliers, res.facing_offset_deg, estimated.c_str()) +
      fixed_note + magnitude_note +
      (hold_phi ? fit::format("; narrow arc (< %.0f deg): phi held, offsets give the facing direction%s",
                              o_.min_heading_spread_deg, phone_magnitude ? ", phone |B|" : "")
                : std::string());
  j.failure = failure;
  j.why = why;
  j.summary = summary;
  j.spread = spread;
  return j;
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

void OffsetFitStage::evaluate(const std::string& id, Device& d, int64_t now_ns,
                              std::vector<msg::Calibration>& out) {
  const size_t n = d.refs.size();
  const uint32_t min_refs = std::max<uint32_t>(o_.min_references, 2);
  const msg::Calibration* cur = book_.current(id);
  const bool committed = cur != nullptr && cur->state() == msg::CALIBRATION_COMMITTED;
  if (n < min_refs) {
    if (n == 1 && o_.first_reference_provisional && !committed) {
      publish_first_reference(id, d, now_ns, out);
      return;
    }
    d.reason = fit::format("collecting: %zu of %u references", n, min_refs);
    return;
  }
  Judgement j = judge(d.refs, cur, true);
  // The calibration in force, at the newest reference: the paper's sanity
  // check, for a committed calibration and a usable provisional one (one
  // reference, or a restored prior) alike. Far beyond what its own references
  // scatter, the offsets have moved (or the reference is bad). Either way a
  // refit would blend it with references from before, passing its checks
  // with a calibration that is right for neither (a creep fits that way); it
  // counts as a failed check instead, and the next reference, or the drift
  // monitor's phone check, decides.
  const bool vouched = usable_provisional(cur);
  const bool in_force = committed || vouched;
  const double off = in_force ? residual_at(*cur, d.refs.back()) : 0.0;
  const double limit = o_.sanity_threshold_deg + (in_force ? std::max(0.0f, cur->residual_deg()) : 0.0f);
  const bool in_force_agrees = std::abs(off) <= limit;
  if (committed && d.one_reference_average && in_force_agrees && j.failure == Failure::kNotObservable &&
      commit_confirmed(id, d, *cur, fit::format("again by the newest reference (%.1f deg; no fit yet: ", off) + j.why + ")",
                       now_ns, out))
    return;
  if (in_force && !in_force_agrees && j.failure == Failure::kNone) {
    j.failure = Failure::kSanity;
    j.why = fit::format("the calibration in force is %.1f deg off at the newest reference (limit %.1f)", off, limit);
  }
  // A committed fit the field magnitude agreed with is not replaced by one
  // that had to drop it: the place has not changed since, so the newer
  // references disagreeing with the Earth's field more likely hold a bad one
  // (a head turn the checks let through) than a truth the magnitude hides.
  // It counts as a failed check: if the disagreement persists, the
  // calibration is dropped and refitted from the newer references.
  if (committed && d.magnitude_trusted && !j.magnitude_trusted && j.failure == Failure::kNone) {
    j.failure = Failure::kResidual;
    j.why = "the refit disagrees with the field magnitude the calibration in force agreed with";
  }
  // The references disagree and no calibration says which are right.
  if (!committed && (j.failure == Failure::kSanity || j.failure == Failure::kResidual) && n > min_refs)
    adopt_agreeing_subset(d, cur, min_refs, j);
  // No fit passes yet: a one-reference calibration confirmed by another
  // reference is committed instead (first_calibration.cpp) — the usable one in
  // force when the newest reference agrees with it, else the newest one's
  // own when the previous reference agrees with that.
  if (!committed && j.failure != Failure::kNone && j.failure != Failure::kFitFailed) {
    if (vouched && in_force_agrees &&
        commit_confirmed(id, d, *cur, fit::format("by the newest reference (%.1f deg; no fit yet: ", off) + j.why + ")",
                         now_ns, out))
      return;
    if (confirm_newest(id, d, now_ns, out)) return;
    if (vouched && !in_force_agrees) {
      // The pair disagrees and nothing says which reference is bad: headings
      // must not use the provisional calibration any more. Withdrawn as it
      // is, so that the drift monitor's verdict on it (or the next reference)
      // tells which reference it came from.
      reject_("sanity_check_failed");
      msg::Calibration c = *cur;
      c.usable(false);
      d.reason = fit::format("sanity check failed: provisional version %u is %.1f deg off at the newest reference",
                             cur->version(), off);
      fit::set_text(c.reason(), d.reason);
      out.push_back(book_.publish(c, now_ns, extra(d)));
      return;
    }
  }
  d.fit = j.res;
  if (j.failure == Failure::kFitFailed) {
    reject_("fit_failed");
    d.reason = j.why;
    warn_("offset_fit: " + id + ": " + d.reason);
    return;
  }
  const SolveResult& res = j.res;
  const SolveOptions& so = j.so;
  const Failure failure = j.failure;
  const std::string& why = j.why;
  const std::string& summary = j.summary;
  const double spread = j.spread;
  const size_t n_used = d.refs.size();
  msg::Calibration c;
  c.device_id(id);
  c.sample_time_ns(d.refs.back().sample_time_ns);
  c.offset_x_ut(static_cast<float>(res.calibration.offset_ut.x()));
  c.offset_y_ut(static_cast<float>(res.calibration.offset_ut.y()));
  c.offset_z_ut(static_cast<float>(res.calibration.offset_ut.z()));
  c.scale_ratio(static_cast<float>(res.calibration.scale_ratio));
  c.scale_ratio_estimated(so.estimate_scale_ratio);
  c.residual_deg(static_cast<float>(res.rms_deg));
  c.reference_count(static_cast<uint32_t>(n_used));
  c.heading_spread_deg(static_cast<float>(spread));
  // φ as the references saw it (the prior when it was not estimated).
  c.facing_offset_deg(static_cast<float>(res.facing_offset_deg));

  if (failure == Failure::kNone) {
    d.failed_checks = 0;
    d.one_reference_average = false;
    d.magnitude_trusted = j.magnitude_trusted;
    d.reason = "committed: " + summary;
    c.state(msg::CALIBRATION_COMMITTED);
    fit::set_text(c.reason(), d.reason);
    out.push_back(book_.publish(c, now_ns, extra(d)));
    return;
  }
  if (!committed && failure == Failure::kNotObservable) {
    // What the references cannot determine is not worth publishing, even as
    // PROVISIONAL (over a narrow arc the offsets can be anything); the count
    // and the reason say why there is nothing yet.
    reject_(failure_counter(failure));
    d.reason = why + "; " + summary;
    return;
  }
  if (!committed) {
    d.reason = why + "; " + summary;
    c.state(msg::CALIBRATION_PROVISIONAL);
    fit::set_text(c.reason(), d.reason);
    out.push_back(book_.publish(c, now_ns, extra(d)));
    return;
  }
  // A good calibration is in force: keep it, count why this fit is not better.
  reject_(failure_counter(failure));
  d.reason = why + " (keeping version " + std::to_string(cur->version()) + ")";
  if (failure == Failure::kNotObservable) return;  // says nothing about the offsets
  if (d.failed_checks++ == 0) d.first_failure_time_ns = d.refs.back().sample_time_ns;
  if (o_.failed_checks_to_drop == 0 || d.failed_checks < o_.failed_checks_to_drop) return;
  // The newest references keep disagreeing with what the older ones say:
  // the offsets have moved. Withdraw the calibration and start again from
  // the references that disagreed.
  const std::string reason =
      fit::format("dropped: %u failed checks in a row, last: ", d.failed_checks) + why;
  const int64_t first = d.first_failure_time_ns;
  d.refs.erase(std::remove_if(d.refs.begin(), d.refs.end(),
                              [&](const fit::Reference& r) { return r.sample_time_ns < first; }),
               d.refs.end());
  d.failed_checks = 0;
  d.one_reference_average = false;
  d.reason = reason;
  out.push_back(book_.publish(fit::dropped_from(*cur, d.refs.back().sample_time_ns, reason), now_ns, extra(d)));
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
