#include "sim/drift.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {

Eigen::Vector3d random_unit_vector(Rng& rng) {
  // Uniform on the sphere: z uniform in [-1, 1], azimuth uniform.
  const double z = rng.uniform(-1.0, 1.0);
  const double phi = rng.uniform(0.0, 2.0 * M_PI);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
}

DriftTimeline::DriftTimeline(const std::vector<DriftEvent>& events, DriftDevice side, double duration_s, Rng rng) {
  for (const DriftEvent& e : events) {
    const Eigen::Vector3d direction = random_unit_vector(rng);
    if (e.device != side && e.device != DriftDevice::kBoth) continue;
    Change c;
    c.kind = e.kind;
    c.start_s = e.time_s ? *e.time_s : e.time_fraction.value_or(0.0) * duration_s;
    c.duration_s = e.duration_s;
    c.offset_ut = e.offset_ut ? Eigen::Vector3d((*e.offset_ut)[0], (*e.offset_ut)[1], (*e.offset_ut)[2])
                              : Eigen::Vector3d(e.magnitude_ut * direction);
    c.gap_s = e.gap_s;
    changes_.push_back(c);
  }
}

Eigen::Vector3d DriftTimeline::offset_ut(double t_s) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Change& c : changes_) {
    if (t_s < c.start_s) continue;
    switch (c.kind) {
      case DriftKind::kJump:
        sum += c.offset_ut;
        break;
      case DriftKind::kCreep:
        sum += std::min(1.0, (t_s - c.start_s) / c.duration_s) * c.offset_ut;
        break;
      case DriftKind::kMagnet:
        if (t_s < c.start_s + c.duration_s) sum += c.offset_ut;
        break;
    }
  }
  return sum;
}

bool DriftTimeline::in_case(double t_s) const {
  for (const Change& c : changes_)
    if (c.kind == DriftKind::kJump && c.gap_s > 0.0 && t_s >= c.start_s - c.gap_s && t_s < c.start_s) return true;
  return false;
}

}  // namespace earmag::sim
