#include "calibration_checks.h"
#include "offset_solver.h"

#include <cmath>
#include <vector>

namespace earmag::offset_fit {

bool usable_provisional(const msg::Calibration* c) { return c != nullptr && domain::usable_provisional(*c); }

double residual_at(const msg::Calibration& c, const fit::Reference& r) {
  return heading_residual_deg(r, domain::field_calibration_of(c), c.facing_offset_deg());
}

FieldSpread field_spread(const std::vector<fit::Reference>& refs, const domain::FieldCalibration& cal) {
  FieldSpread f;
  if (refs.size() < 2) return f;
  std::vector<double> total, vertical;
  for (const auto& r : refs) {
    const Eigen::Vector3d m = domain::apply_calibration(r.field_ut, cal);
    total.push_back(m.norm());
    vertical.push_back(m.dot(r.up));
  }
  auto rms_deviation = [](const std::vector<double>& v) {
    double mean = 0, ss = 0;
    for (double x : v) mean += x;
    mean /= static_cast<double>(v.size());
    for (double x : v) ss += (x - mean) * (x - mean);
    return std::sqrt(ss / static_cast<double>(v.size()));
  };
  f.total_ut = rms_deviation(total);
  f.vertical_ut = rms_deviation(vertical);
  return f;
}

}  // namespace earmag::offset_fit
