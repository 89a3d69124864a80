#include "fit_reference.h"

#include "earmag/domain/ids.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace earmag::fit {

namespace {

// Why a reference's identity is unusable, or nullptr.
const char* identity_problem(const msg::CalibrationReference& r) {
  if (!r.accepted()) return "reference_not_accepted";
  const std::string id = r.device_id().to_string();
  if (!domain::is_valid_device_id(id)) return "bad_device_id";
  const std::string user = r.user_id().to_string();
  if (!user.empty() && id.compare(0, user.size() + 1, user + "/") != 0) return "user_mismatch";
  return nullptr;
}

// Why its measurements are unusable, or nullptr: the checks in order, each its counter.
const char* measurement_problem(const msg::CalibrationReference& r, const Eigen::Vector3d& field,
                                const Eigen::Vector3d& gravity, const ReferenceLimits& limits) {
  if (!field.allFinite() || !gravity.allFinite() || !std::isfinite(r.phone_heading_deg())) return "reference_not_finite";
  if (r.phone_heading_deg() < 0.0f || r.phone_heading_deg() >= 360.0f) return "reference_heading_out_of_range";
  if (field.cwiseAbs().maxCoeff() > limits.max_field_ut || field.norm() < 1e-3) return "reference_field_out_of_range";
  const double g = gravity.norm();
  if (g < limits.min_gravity_mps2 || g > limits.max_gravity_mps2) return "reference_gravity_implausible";
  if (r.sample_count() == 0) return "reference_no_samples";
  if (!level_frame(gravity, std::cos(limits.max_tilt_deg * kDegToRad))) return "reference_degenerate_tilt";
  if (r.radio_active() && !limits.accept_radio_active) return "reference_radio_active";
  return nullptr;
}

}  // namespace

CheckedReference check_reference(const msg::CalibrationReference& r, const ReferenceLimits& limits) {
  CheckedReference out;
  const Eigen::Vector3d field(r.mean_field_x_ut(), r.mean_field_y_ut(), r.mean_field_z_ut());
  const Eigen::Vector3d gravity(r.mean_gravity_x_mps2(), r.mean_gravity_y_mps2(), r.mean_gravity_z_mps2());
  if (const char* why = identity_problem(r)) {
    out.reject = why;
    return out;
  }
  if (const char* why = measurement_problem(r, field, gravity, limits)) {
    out.reject = why;
    return out;
  }
  Reference ref;
  ref.device_id = r.device_id().to_string();
  ref.candidate_id = r.candidate_id();
  ref.sample_time_ns = r.sample_time_ns();
  ref.phone_heading_deg = r.phone_heading_deg();
  ref.field_ut = field;
  ref.up = gravity / gravity.norm();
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
