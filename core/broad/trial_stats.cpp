#include "broad/trial_stats.h"

#include "broad/frames.h"
#include "broad/protocol.h"

#include <algorithm>
#include <cmath>

namespace earmag::broad {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double upper = v[mid];
  if (v.size() % 2 == 1) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

bool scored(const TrialRow& row) {
  return row.has_truth && row.moving &&
         std::abs(x_elevation_deg(row.q_truth)) <= protocol::kMaxScoredElevationDeg;
}

TrialStats trial_stats(const Trial& trial) {
  TrialStats s;
  const auto& rows = trial.rows;
  s.rows = rows.size();
  s.truth_rows = trial.truth_rows;
  if (rows.empty()) return s;
  s.duration_s = rows.back().t_s - rows.front().t_s;
  std::vector<double> gaps, field, dip;
  gaps.reserve(rows.size());
  field.reserve(rows.size());
  size_t moving = 0, scored_rows = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const TrialRow& r = rows[i];
    if (i > 0) gaps.push_back(r.t_s - rows[i - 1].t_s);
    if (!r.has_truth && (i == 0 || rows[i - 1].has_truth)) ++s.dropouts;
    field.push_back(r.mag_ut.norm());
    moving += r.moving ? 1 : 0;
    scored_rows += scored(r) ? 1 : 0;
    if (r.has_truth && r.mag_ut.norm() > 0.0) {
      const Eigen::Vector3d g = r.q_truth * r.mag_ut;  // east, north, up
      dip.push_back(std::atan2(-g.z(), std::hypot(g.x(), g.y())) * kDegPerRad);
    }
  }
  s.period_s = median(gaps);
  s.moving_share = static_cast<double>(moving) / static_cast<double>(rows.size());
  s.scored_share = static_cast<double>(scored_rows) / static_cast<double>(rows.size());
  s.median_field_ut = median(field);
  s.inclination_deg = median(dip);
  return s;
}

}  // namespace earmag::broad
