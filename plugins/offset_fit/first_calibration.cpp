// offset_fit before its first commit from a fit: the calibration from one
// reference (usable PROVISIONAL), its confirmation by a second (COMMITTED),
// and the restart from the newest agreeing pair when references disagree.
//
// The decision, per device without a committed calibration, as states
// (docs/first-unlock.md has the same table and why each step is enough):
//   no reference   --first reference---------------------> PROVISIONAL usable (one reference)
//   usable         --a reference it agrees with----------> COMMITTED: a fit of the references
//                                                          when it passes its checks, else the
//                                                          mean of their one-reference calibrations
//   (the drift monitor's confirmation by a long turn keeps the heading stage
//    trusting a usable one; it is no commit here: a verdict's arrival order
//    against the references differs between hosts, theirs does not)
//   usable         --a reference it disagrees with-------> PROVISIONAL not usable (the pair conflicts)
//   not usable     --a reference whose own one-reference calibration the previous reference
//                    agrees with-------------------------> COMMITTED from the newest, with the
//                                                          references that agree with it
//   not usable     --health INVALID on it----------------> the references it agrees with are
//                                                          forgotten (they were the bad ones)
//   any            --health INVALID----------------------> DROPPED (offset_fit_stage.cpp), then
//                                                          as "no reference" with what is newer
// A committed mean is refreshed with every agreeing reference until a fit
// passes. The heading stage trusts a usable PROVISIONAL calibration only for
// provisional_valid_s, so a bad first reference costs at most that.
#include "calibration_checks.h"
#include "offset_fit_stage.h"

#include <algorithm>
#include <cmath>

namespace earmag::offset_fit {

std::optional<msg::Calibration> OffsetFitStage::one_reference_candidate(const std::string& id,
                                                                        const fit::Reference& r, std::string* why) {
  domain::ExpectedField e;
  if (auto w = domain::wmm_field(o_.field_source, r.sample_time_ns)) e = *w;
  if (!(e.horizontal_ut > 0)) {
    *why = "one reference needs the Earth's field (WMM) at the site";
    return std::nullopt;
  }
  // The phone measured the local field (reference_checks held it within
  // field_tolerance of WMM); WMM gives its inclination.
  double magnitude_sigma = o_.wmm_magnitude_sigma_ut;
  if (r.phone_field_ut > 0 && std::abs(r.phone_field_ut - e.total_ut) <= o_.magnitude_tolerance * e.total_ut) {
    const double k = r.phone_field_ut / e.total_ut;
    e.horizontal_ut *= k;
    e.down_ut *= k;
    e.total_ut = r.phone_field_ut;
    magnitude_sigma = o_.phone_magnitude_sigma_ut;
  }
  // φ: the bud's mounting yaw as last estimated (a dropped calibration still
  // knows it), else 0 with its prior's spread.
  const msg::Calibration* cur = book_.current(id);
  const double phi = cur != nullptr && std::isfinite(cur->facing_offset_deg()) ? cur->facing_offset_deg() : 0.0;
  const double phone_sigma = r.phone_heading_sigma_deg >= 0 ? r.phone_heading_sigma_deg : o_.phone_heading_sigma_deg;
  fit::OneReferenceUncertainty u;
  u.heading_deg = std::hypot(phone_sigma, o_.facing_offset_prior_sigma_deg);
  u.tilt_deg = o_.reference_tilt_sigma_deg;
  u.magnitude_ut = magnitude_sigma;
  u.inclination_deg = o_.inclination_sigma_deg;
  u.scale_ratio = o_.unknown_scale_ratio_sigma;
  const std::optional<fit::OneReferenceCalibration> one =
      fit::one_reference_calibration(r, r.phone_heading_deg + phi, e, u);
  if (!one) {
    *why = "the reference's tilt leaves no heading";
    return std::nullopt;
  }
  const bool usable = one->heading_sigma_deg <= o_.max_provisional_heading_sigma_deg;
  msg::Calibration c;
  c.device_id(id);
  c.sample_time_ns(r.sample_time_ns);
  c.offset_x_ut(static_cast<float>(one->offset_ut.x()));
  c.offset_y_ut(static_cast<float>(one->offset_ut.y()));
  c.offset_z_ut(static_cast<float>(one->offset_ut.z()));
  c.scale_ratio(1.0f);
  c.scale_ratio_estimated(false);
  c.residual_deg(0.0f);
  c.reference_count(1);
  c.heading_spread_deg(0.0f);
  c.facing_offset_deg(static_cast<float>(phi));
  c.state(msg::CALIBRATION_PROVISIONAL);
  c.usable(usable);
  c.heading_sigma_deg(static_cast<float>(std::min(one->heading_sigma_deg, 180.0)));
  std::string reason = fit::format("provisional: one reference, heading sigma %.1f deg (offset sigma %.1f uT)",
                                   one->heading_sigma_deg, one->offset_sigma_ut.maxCoeff());
  if (!usable) reason += fit::format("; beyond %.1f: not usable", o_.max_provisional_heading_sigma_deg);
  fit::set_text(c.reason(), reason);
  return c;
}

void OffsetFitStage::publish_first_reference(const std::string& id, Device& d, int64_t now_ns,
                                             std::vector<msg::Calibration>& out) {
  const fit::Reference& r = d.refs.back();
  const msg::Calibration* cur = book_.current(id);
  if (usable_provisional(cur) && std::abs(residual_at(*cur, r)) <= o_.sanity_threshold_deg) {
    d.reason = fit::format("provisional version %u agrees with the newest reference; collecting: 1 of %u",
                           cur->version(), std::max<uint32_t>(o_.min_references, 2));
    return;  // a prior that agrees stays; the next reference commits
  }
  std::string why;
  std::optional<msg::Calibration> c = one_reference_candidate(id, r, &why);
  if (!c) {
    d.reason = "collecting: " + why;
    return;
  }
  d.reason = c->reason().to_string();
  out.push_back(book_.publish(*c, now_ns, extra(d)));
}

bool OffsetFitStage::commit_confirmed(const std::string& id, Device& d, const msg::Calibration& confirmed,
                                      const std::string& how, int64_t now_ns, std::vector<msg::Calibration>& out) {
  // Headings agreeing at two orientations can hide a field model that is
  // wrong (a gateway configured for another place: another inclination); the
  // references' calibrated |B| and vertical component cannot.
  const FieldSpread spread = field_spread(d.refs, domain::field_calibration_of(confirmed));
  if (!(std::max(spread.total_ut, spread.vertical_ut) <= o_.max_field_spread_ut)) {
    reject_("fit_residual_too_large");
    d.reason = fit::format("not confirmed: the references disagree on the field under the one-reference "
                           "calibration: |B| spread %.1f, vertical %.1f uT (limit %.1f)",
                           spread.total_ut, spread.vertical_ut, o_.max_field_spread_ut);
    return false;
  }
  msg::Calibration c = confirmed;
  // Several references agree with a calibration from one of them: the mean
  // of their own one-reference calibrations halves the variance of what is
  // independent in each (the phone's heading, the tilt) at two, and so on;
  // the mounting yaw they share stays. A restored prior from a fit is kept.
  const bool one_reference = confirmed.reference_count() <= 1 || d.one_reference_average;
  if (one_reference) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    std::string why;
    for (const auto& r : d.refs)
      if (std::optional<msg::Calibration> o = one_reference_candidate(id, r, &why)) {
        sum += Eigen::Vector3d(o->offset_x_ut(), o->offset_y_ut(), o->offset_z_ut());
        ++n;
      }
    if (n > 0) {
      c.offset_x_ut(static_cast<float>(sum.x() / n));
      c.offset_y_ut(static_cast<float>(sum.y() / n));
      c.offset_z_ut(static_cast<float>(sum.z() / n));
    }
  }
  double ss = 0;
  std::vector<double> headings;
  for (const auto& r : d.refs) {
    ss += std::pow(residual_at(c, r), 2);
    headings.push_back(r.phone_heading_deg);
  }
  c.device_id(id);
  c.state(msg::CALIBRATION_COMMITTED);
  c.sample_time_ns(d.refs.back().sample_time_ns);
  c.reference_count(static_cast<uint32_t>(d.refs.size()));
  c.residual_deg(static_cast<float>(std::sqrt(ss / static_cast<double>(d.refs.size()))));
  c.heading_spread_deg(static_cast<float>(fit::heading_span_deg(headings)));
  // heading_sigma_deg stays: a confirmation says the reference was not bad,
  // it does not make the one-reference offsets more precise.
  d.failed_checks = 0;
  d.one_reference_average = one_reference;
  d.reason = fit::format("committed: %s, %zu refs, confirmed ",
                         one_reference ? "mean of one-reference calibrations" : "restored prior", d.refs.size()) + how;
  fit::set_text(c.reason(), d.reason);
  out.push_back(book_.publish(c, now_ns, extra(d)));
  return true;
}

bool OffsetFitStage::confirm_newest(const std::string& id, Device& d, int64_t now_ns,
                                    std::vector<msg::Calibration>& out) {
  if (!o_.first_reference_provisional || d.refs.size() < 2) return false;
  std::string why;
  std::optional<msg::Calibration> c = one_reference_candidate(id, d.refs.back(), &why);
  if (!c || !c->usable()) return false;
  const double off = residual_at(*c, d.refs[d.refs.size() - 2]);
  if (!(std::abs(off) <= o_.sanity_threshold_deg)) return false;
  // The newest pair agrees: whatever disagrees with it describes offsets
  // that are gone, or was a bad reference.
  std::vector<fit::Reference> agreeing;
  for (const auto& r : d.refs)
    if (std::abs(residual_at(*c, r)) <= o_.sanity_threshold_deg) agreeing.push_back(r);
  std::swap(agreeing, d.refs);
  if (!commit_confirmed(id, d, *c, fit::format("by the previous reference (%.1f deg)", off), now_ns, out)) {
    std::swap(agreeing, d.refs);  // nothing decided: keep them all
    return false;
  }
  if (d.refs.size() < agreeing.size()) reject_("references_outdated_by_disagreement");
  return true;
}

}  // namespace earmag::offset_fit
