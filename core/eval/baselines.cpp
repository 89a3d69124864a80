#include "eval/baselines.h"
#include "earmag/domain/units.h"

#include "earmag/domain/orientation_filter.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::eval {
namespace {

using domain::kDegToRad;
using domain::kRadToDeg;

Eigen::Vector3d vec(const std::array<float, 3>& v) { return {v[0], v[1], v[2]}; }

// The heading stage's rules for the samples it takes.
bool usable_imu(const ImuSample& s, const domain::SampleLimits& l) {
  return domain::check_imu_sample(vec(s.accel_mps2), vec(s.gyro_radps), l) == nullptr;
}

bool usable_mag(const MagSample& s, const domain::SampleLimits& l) {
  return domain::check_mag_sample(vec(s.field_ut), l) == nullptr;
}

double heading_or_nan(const Eigen::Vector3d& field, const Eigen::Vector3d& up, double min_level) {
  const auto tc = domain::tilt_compensated_heading(field, up, min_level);
  return tc ? tc->heading_deg : NAN;
}

}  // namespace

std::vector<BaselineSample> device_baselines(const std::vector<MagSample>& mag, const std::vector<ImuSample>& imu,
                                             const std::vector<TruthSample>& truth, const BaselineOptions& options) {
  const double min_level = options.rules.min_forward_level();
  domain::GravityEstimator gravity(options.gravity);
  domain::OrientationFilter filter(options.filter);
  std::vector<BaselineSample> out;
  out.reserve(mag.size());
  size_t next_imu = 0, next_truth = 0;
  const TruthSample* model = nullptr;  // latest true calibration at or before the sample
  int64_t last_mag_ns = INT64_MIN;
  for (const MagSample& m : mag) {
    // Gravity as the stage would have it at this sample: every IMU sample up
    // to the magnetometer sample's time, each strictly later than the last.
    for (; next_imu < imu.size() && imu[next_imu].t_ns <= m.t_ns; ++next_imu) {
      const ImuSample& s = imu[next_imu];
      if (!usable_imu(s, options.limits)) continue;
      if (gravity.initialized() && s.t_ns <= gravity.last_time_ns()) continue;
      gravity.update(vec(s.accel_mps2), vec(s.gyro_radps), s.t_ns);
      filter.update_imu(s.t_ns, vec(s.gyro_radps), vec(s.accel_mps2));
    }
    for (; next_truth < truth.size() && truth[next_truth].t_ns <= m.t_ns; ++next_truth)
      if (truth[next_truth].has_calibration) model = &truth[next_truth];
    if (!usable_mag(m, options.limits) || m.t_ns <= last_mag_ns) continue;
    last_mag_ns = m.t_ns;
    const bool gravity_fresh =
        gravity.initialized() &&
        std::abs(static_cast<double>(m.t_ns - gravity.last_time_ns())) * 1e-9 <= options.rules.max_gravity_age_s;
    if (!gravity_fresh) continue;
    BaselineSample b;
    b.t_ns = m.t_ns;
    const Eigen::Vector3d raw = vec(m.field_ut);
    b.uncalibrated_deg = heading_or_nan(raw, gravity.up(), min_level);
    b.oracle_deg = b.compass_oracle_deg = NAN;
    if (model != nullptr) {
      Eigen::Vector3d field;
      bool ok = true;
      for (int k = 0; k < 3; ++k) {
        const double s = model->scale[static_cast<size_t>(k)];
        ok = ok && std::isfinite(s) && std::abs(s) > 1e-6;
        field[k] = (raw[k] - model->offset_ut[static_cast<size_t>(k)]) / s;
      }
      if (ok) {
        b.compass_oracle_deg = heading_or_nan(field, gravity.up(), min_level);
        filter.update_mag(m.t_ns, field);
        Eigen::Quaterniond q;
        if (filter.heading_initialized() && filter.orientation_at(m.t_ns, &q) &&
            std::hypot((q * Eigen::Vector3d::UnitX()).x(), (q * Eigen::Vector3d::UnitX()).y()) >= min_level)
          b.oracle_deg = domain::OrientationFilter::heading_of(q);
      }
    }
    if (std::isnan(b.uncalibrated_deg) && std::isnan(b.oracle_deg) && std::isnan(b.compass_oracle_deg)) continue;
    out.push_back(b);
  }
  return out;
}

std::vector<BaselineSample> fused_baselines(const std::vector<BudBaseline>& buds, const TruthSeries& head_truth,
                                            const BaselineOptions& options) {
  // Each bud's baselines as facing-direction estimates, merged in time order.
  struct Facing {
    int64_t t_ns;
    size_t bud;
    double value[3];  // uncalibrated, oracle, compass oracle; NaN when unavailable
  };
  std::vector<Facing> events;
  for (size_t i = 0; i < buds.size(); ++i) {
    for (const BaselineSample& b : *buds[i].samples) {
      const auto bud = buds[i].truth->match(b.t_ns);
      const auto head = head_truth.match(b.t_ns);
      if (!bud || !head) continue;
      const double mounting = domain::angle_diff_deg(bud->heading_deg, head->heading_deg);
      events.push_back(Facing{b.t_ns, i, {domain::wrap_360(b.uncalibrated_deg - mounting),
                                          domain::wrap_360(b.oracle_deg - mounting),
                                          domain::wrap_360(b.compass_oracle_deg - mounting)}});
    }
  }
  std::stable_sort(events.begin(), events.end(), [](const Facing& a, const Facing& b) { return a.t_ns < b.t_ns; });

  const auto skew_ns = static_cast<int64_t>(options.fused_max_skew_s * 1e9);
  struct Latest {
    int64_t t_ns = INT64_MIN;
    double value = NAN;
  };
  std::vector<std::array<Latest, 3>> latest(buds.size());
  std::vector<BaselineSample> out;
  out.reserve(events.size());
  for (const Facing& e : events) {
    BaselineSample s;
    s.t_ns = e.t_ns;
    double* result[3] = {&s.uncalibrated_deg, &s.oracle_deg, &s.compass_oracle_deg};
    for (int k = 0; k < 3; ++k) {
      if (!std::isnan(e.value[k])) latest[e.bud][static_cast<size_t>(k)] = Latest{e.t_ns, e.value[k]};
      double sx = 0, sy = 0;
      int n = 0;
      for (const auto& l : latest) {
        const Latest& v = l[static_cast<size_t>(k)];
        if (std::isnan(v.value) || v.t_ns < e.t_ns - skew_ns) continue;
        sx += std::cos(v.value * kDegToRad);
        sy += std::sin(v.value * kDegToRad);
        ++n;
      }
      *result[k] = n > 0 ? domain::wrap_360(std::atan2(sy, sx) * kRadToDeg) : NAN;
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace earmag::eval
