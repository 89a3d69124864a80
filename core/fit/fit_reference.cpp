#include "fit_reference.h"

#include "earmag/domain/ids.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace earmag::fit {

CheckedReference check_reference(const msg::CalibrationReference& r, const ReferenceLimits& limits) {
  CheckedReference out;
  if (!r.accepted()) {
    out.reject = "reference_not_accepted";
    return out;
  }
  const std::string id = r.device_id().to_string();
  if (!domain::is_valid_device_id(id)) {
    out.reject = "bad_device_id";
    return out;
  }
  const std::string user = r.user_id().to_string();
  if (!user.empty() && id.compare(0, user.size() + 1, user + "/") != 0) {
    out.reject = "user_mismatch";
    return out;
  }
  const Eigen::Vector3d field(r.mean_field_x_ut(), r.mean_field_y_ut(), r.mean_field_z_ut());
  const Eigen::Vector3d gravity(r.mean_gravity_x_mps2(), r.mean_gravity_y_mps2(),
                                r.mean_gravity_z_mps2());
  if (!field.allFinite() || !gravity.allFinite() || !std::isfinite(r.phone_heading_deg())) {
    out.reject = "reference_not_finite";
    return out;
  }
  if (r.phone_heading_deg() < 0.0f || r.phone_heading_deg() >= 360.0f) {
    out.reject = "reference_heading_out_of_range";
    return out;
  }
  if (field.cwiseAbs().maxCoeff() > limits.max_field_ut || field.norm() < 1e-3) {
    out.reject = "reference_field_out_of_range";
    return out;
  }
  const double g = gravity.norm();
  if (g < limits.min_gravity_mps2 || g > limits.max_gravity_mps2) {
    out.reject = "reference_gravity_implausible";
    return out;
  }
  if (r.sample_count() == 0) {
    out.reject = "reference_no_samples";
    return out;
  }
  if (!level_frame(gravity, std::cos(limits.max_tilt_deg * kDegToRad))) {
    out.reject = "reference_degenerate_tilt";
    return out;
  }
  if (r.radio_active() && !limits.accept_radio_active) {
    out.reject = "reference_radio_active";
    return out;
  }
  Reference ref;
  ref.device_id = id;
  ref.candidate_id = r.candidate_id();
  ref.sample_time_ns = r.sample_time_ns();
  ref.phone_heading_deg = r.phone_heading_deg();
  ref.field_ut = field;
  ref.up = gravity / g;
  ref.sample_count = r.sample_count();
  ref.radio_active = r.radio_active();
  const double pf = r.phone_field_magnitude_ut();
  ref.phone_field_ut = std::isfinite(pf) && pf > 0 && pf < limits.max_field_ut ? pf : 0.0;
  const double acc = r.phone_heading_accuracy_deg();
  ref.phone_heading_sigma_deg = std::isfinite(acc) && acc >= 0 && acc <= 180 ? acc : -1.0;
  out.reference = ref;
  return out;
}

std::optional<LevelFrame> level_frame(const Eigen::Vector3d& up, double min_forward_level) {
  const double n = up.norm();
  if (!std::isfinite(n) || n < 1e-9) return std::nullopt;
  LevelFrame f;
  f.up = up / n;
  // Same construction as domain::tilt_compensated_heading, so the fit's
  // heading is the heading stage's heading.
  f.forward = Eigen::Vector3d::UnitX() - f.up.x() * f.up;
  const double level = f.forward.norm();
  if (level < min_forward_level) return std::nullopt;
  f.forward /= level;
  f.left = f.up.cross(f.forward);
  return f;
}

double heading_span_deg(std::vector<double> h) {
  if (h.size() < 2) return 0.0;
  for (double& x : h) x = domain::wrap_360(x);
  std::sort(h.begin(), h.end());
  double largest_gap = 360.0 - h.back() + h.front();
  for (size_t i = 1; i < h.size(); ++i) largest_gap = std::max(largest_gap, h[i] - h[i - 1]);
  return std::clamp(360.0 - largest_gap, 0.0, 360.0);
}

double max_pairwise_angle_deg(const std::vector<Eigen::Vector3d>& u) {
  double best = 0.0;
  for (size_t i = 0; i < u.size(); ++i)
    for (size_t j = i + 1; j < u.size(); ++j) {
      // atan2 of |a×b| and a·b stays accurate for small angles, unlike acos.
      const double a = std::atan2(u[i].cross(u[j]).norm(), u[i].dot(u[j]));
      best = std::max(best, a * kRadToDeg);
    }
  return best;
}

std::string format(const char* fmt, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  const int n = std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  if (n < 0) return std::string();
  return std::string(buf, std::min<size_t>(static_cast<size_t>(n), sizeof buf - 1));
}

}  // namespace earmag::fit
