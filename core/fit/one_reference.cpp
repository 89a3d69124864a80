#include "one_reference.h"

#include "earmag/domain/heading_math.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace earmag::fit {

Eigen::Vector3d expected_body_field(const LevelFrame& f, double bud_heading_deg, const domain::ExpectedField& e) {
  const double psi = bud_heading_deg * kDegToRad;
  return e.horizontal_ut * std::cos(psi) * f.forward + e.horizontal_ut * std::sin(psi) * f.left - e.down_ut * f.up;
}

std::optional<Eigen::Vector3d> fixed_heading_offset(const Reference& r, double bud_heading_deg,
                                                    const domain::ExpectedField& e) {
  auto f = level_frame(r.up);
  if (!f) return std::nullopt;
  return Eigen::Vector3d(r.field_ut - expected_body_field(*f, bud_heading_deg, e));
}

namespace {

// The field with its inclination turned by d_deg and its magnitude scaled by k.
domain::ExpectedField perturbed(const domain::ExpectedField& e, double d_deg, double k) {
  const double total = std::hypot(e.horizontal_ut, e.down_ut) * k;
  const double dip = std::atan2(e.down_ut, e.horizontal_ut) + d_deg * kDegToRad;
  domain::ExpectedField p;
  p.horizontal_ut = total * std::cos(dip);
  p.down_ut = total * std::sin(dip);
  p.total_ut = total;
  return p;
}

}  // namespace

std::optional<OneReferenceCalibration> one_reference_calibration(const Reference& r, double bud_heading_deg,
                                                                 const domain::ExpectedField& e,
                                                                 const OneReferenceUncertainty& u) {
  if (!(e.horizontal_ut > 0)) return std::nullopt;
  const std::optional<LevelFrame> frame = level_frame(r.up);
  const std::optional<Eigen::Vector3d> offset = fixed_heading_offset(r, bud_heading_deg, e);
  if (!frame || !offset) return std::nullopt;

  // How each input's 1σ moves the offsets: central differences.
  using Shift = std::optional<Eigen::Vector3d>;
  auto with_up = [&](const Eigen::Vector3d& axis, double deg) -> Shift {
    Reference t = r;
    t.up = Eigen::AngleAxisd(deg * kDegToRad, axis) * r.up.normalized();
    return fixed_heading_offset(t, bud_heading_deg, e);
  };
  auto central = [](const Shift& plus, const Shift& minus) -> Shift {
    if (!plus || !minus) return std::nullopt;
    return Eigen::Vector3d((*plus - *minus) / 2.0);
  };
  const double total = std::hypot(e.horizontal_ut, e.down_ut);
  const double k = total > 0 ? u.magnitude_ut / total : 0.0;
  const std::array<Shift, 5> shifts = {
      central(fixed_heading_offset(r, bud_heading_deg + u.heading_deg, e),
              fixed_heading_offset(r, bud_heading_deg - u.heading_deg, e)),
      central(with_up(frame->forward, u.tilt_deg), with_up(frame->forward, -u.tilt_deg)),
      central(with_up(frame->left, u.tilt_deg), with_up(frame->left, -u.tilt_deg)),
      central(fixed_heading_offset(r, bud_heading_deg, perturbed(e, 0, 1 + k)),
              fixed_heading_offset(r, bud_heading_deg, perturbed(e, 0, 1 - k))),
      central(fixed_heading_offset(r, bud_heading_deg, perturbed(e, u.inclination_deg, 1)),
              fixed_heading_offset(r, bud_heading_deg, perturbed(e, -u.inclination_deg, 1))),
  };
  OneReferenceCalibration c;
  c.offset_ut = *offset;
  for (const Shift& s : shifts) {
    if (!s) return std::nullopt;
    c.offset_sigma_ut += s->cwiseAbs2();
  }
  c.offset_sigma_ut = c.offset_sigma_ut.cwiseSqrt();

  // The heading this calibration gives where the bud holds the reference's
  // tilt and faces anywhere: each shift's error, and R's, added in squares.
  const domain::FieldCalibration nominal{*offset, 1.0};
  double worst = 0;
  for (int step = 0; step < 24; ++step) {
    const double psi = 15.0 * step;
    const Eigen::Vector3d raw = expected_body_field(*frame, psi, e) + *offset;
    auto error_with = [&](const domain::FieldCalibration& cal) {
      auto h = domain::tilt_compensated_heading(domain::apply_calibration(raw, cal), r.up, 1e-3);
      return h ? domain::angle_diff_deg(h->heading_deg, psi) : 180.0;
    };
    double ss = 0;
    for (const Shift& s : shifts) {
      const domain::FieldCalibration moved{*offset + *s, 1.0};
      ss += std::pow(error_with(moved), 2);
    }
    domain::FieldCalibration gain = nominal;
    gain.scale_ratio = 1.0 + u.scale_ratio;
    ss += std::pow(error_with(gain), 2);
    worst = std::max(worst, ss);
  }
  c.heading_sigma_deg = std::sqrt(worst);
  return c;
}

}  // namespace earmag::fit
