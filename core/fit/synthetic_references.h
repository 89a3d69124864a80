// Synthetic references with a known answer, for the fitters' tests and benchmarks.
//
// Why: a fitter test must fail when the fitter is wrong, so it needs data
// whose true offsets, scale ratio and mounting yaw are known exactly, produced
// with the same physics as the simulator (docs/simulation.md) but without
// running it: the bud's attitude is the head's times its mounting (each
// rotation_hpr(heading, pitch, roll) = Rz(−heading)·Ry(−pitch)·Rx(roll), body
// to world, world x magnetic north, y west, z up), the raw field is
// scale ⊙ (Rᵀ B_world) + offset + noise, the accelerometer reads Rᵀ(0, 0, g),
// and the phone reports the HEAD's heading plus its error. So the bud's own
// heading is the phone's plus the mounting yaw, the nuisance offset_fit has to
// estimate. Header-only: used by tests and the benchmark, never by a plugin.
#pragma once

#include "earmag/messages.hpp"
#include "fit_reference.h"
#include "earmag/domain/heading_math.h"

#include <Eigen/Geometry>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace earmag::fit::synthetic {

inline Eigen::Matrix3d rotation_hpr(double heading_deg, double pitch_deg, double roll_deg) {
  return (Eigen::AngleAxisd(-heading_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-pitch_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_deg * kDegToRad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Heading of a body's x axis, clockwise from north (east is world −y).
inline double heading_of(const Eigen::Matrix3d& body_to_world) {
  return domain::wrap_360(std::atan2(-body_to_world(1, 0), body_to_world(0, 0)) * kRadToDeg);
}

struct Bud {
  Eigen::Vector3d offset_ut{25.0, -18.0, 12.0};
  Eigen::Vector3d scale{1.0, 1.0, 1.0};  // per-axis gain; the paper's R = scale.x / scale.y
  double mount_yaw_deg = 4.0;            // bud heading minus head heading (at a level head)
  double mount_pitch_deg = 2.0;
  double mount_roll_deg = 10.0;
  double scale_ratio() const { return scale.x() / scale.y(); }
  Eigen::Matrix3d mount() const { return rotation_hpr(mount_yaw_deg, mount_pitch_deg, mount_roll_deg); }
};

// Cambridge UK, 2026 (the simulator's default): H 19.17 µT, Z 45.43 µT down.
struct EarthField {
  double horizontal_ut = 19.17;
  double down_ut = 45.43;
  Eigen::Vector3d world() const { return {horizontal_ut, 0.0, -down_ut}; }
  double total() const { return std::hypot(horizontal_ut, down_ut); }
};

struct Noise {
  double phone_heading_deg = 1.0;  // 1σ of phone heading minus head heading (alignment + compass)
  double mag_ut = 0.05;            // 1σ per axis of the window's MEAN field (0.4 µT / √samples)
  double gravity_mps2 = 0.01;
};

struct Attitude {
  double heading_deg, pitch_deg, roll_deg;  // of the head
};

class Generator {
 public:
  Generator(Bud bud, EarthField field, Noise noise, uint64_t seed)
      : bud_(bud), field_(field), noise_(noise), rng_(seed) {}

  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng_); }
  double normal(double sigma) { return sigma > 0 ? std::normal_distribution<double>(0.0, sigma)(rng_) : 0.0; }

  Eigen::Matrix3d bud_to_world(const Attitude& a) const {
    return rotation_hpr(a.heading_deg, a.pitch_deg, a.roll_deg) * bud_.mount();
  }
  // Raw field of the bud at the attitude, without noise.
  Eigen::Vector3d raw_field(const Attitude& a) const {
    const Eigen::Vector3d b = bud_to_world(a).transpose() * field_.world();
    return bud_.scale.cwiseProduct(b) + bud_.offset_ut;
  }
  double true_bud_heading(const Attitude& a) const { return heading_of(bud_to_world(a)); }

  // One reference at the head attitude; phone_error_deg is added to the head heading.
  Reference reference(const Attitude& a, double phone_error_deg, int64_t t_ns, uint64_t id) {
    Reference r;
    r.device_id = "u0/left";
    r.candidate_id = id;
    r.sample_time_ns = t_ns;
    r.phone_heading_deg = domain::wrap_360(a.heading_deg + phone_error_deg);
    r.field_ut = raw_field(a) + Eigen::Vector3d(normal(noise_.mag_ut), normal(noise_.mag_ut), normal(noise_.mag_ut));
    const Eigen::Vector3d g = bud_to_world(a).transpose() * Eigen::Vector3d(0, 0, domain::kStandardGravity) +
                              Eigen::Vector3d(normal(noise_.gravity_mps2), normal(noise_.gravity_mps2),
                                              normal(noise_.gravity_mps2));
    r.up = g.normalized();
    r.sample_count = 40;
    return r;
  }

  // n references, head headings uniform in [h0, h0 + span], head pitch and
  // roll uniform within ±tilt_deg, one every 60 s from t0.
  std::vector<Reference> references(int n, double h0, double span, double tilt_deg, int64_t t0_ns = 1767225600000000000LL) {
    std::vector<Reference> out;
    for (int k = 0; k < n; ++k) {
      // Evenly spread plus jitter, so even small n spans the range.
      const double frac = n > 1 ? (k + uniform(-0.3, 0.3)) / (n - 1) : 0.5;
      const Attitude a{h0 + span * std::clamp(frac, 0.0, 1.0), uniform(-tilt_deg, tilt_deg),
                       uniform(-tilt_deg, tilt_deg)};
      out.push_back(reference(a, normal(noise_.phone_heading_deg), t0_ns + k * 60'000'000'000LL,
                              static_cast<uint64_t>(k + 1)));
    }
    return out;
  }

  // Largest |calibrated heading − true bud heading| over random attitudes
  // (all headings, head tilt within ±tilt_deg): how good the calibration is
  // where it is used, not only at the references.
  double max_heading_error_deg(const domain::FieldCalibration& cal, double tilt_deg, int trials = 720) {
    double worst = 0;
    for (int i = 0; i < trials; ++i) {
      const Attitude a{uniform(0, 360), uniform(-tilt_deg, tilt_deg), uniform(-tilt_deg, tilt_deg)};
      const Eigen::Matrix3d r = bud_to_world(a);
      const Eigen::Vector3d up = r.transpose() * Eigen::Vector3d::UnitZ();
      auto h = domain::tilt_compensated_heading(domain::apply_calibration(raw_field(a), cal), up, 1e-3);
      if (!h) continue;
      worst = std::max(worst, std::abs(domain::angle_diff_deg(h->heading_deg, true_bud_heading(a))));
    }
    return worst;
  }

  // Largest |calibrated heading − facing_offset − head heading| for head
  // headings in [h_lo, h_hi]: how well the facing direction (what lr_fusion
  // fuses) comes out over that arc.
  double max_facing_error_deg(const domain::FieldCalibration& cal, double facing_offset_deg, double tilt_deg,
                              double h_lo, double h_hi, int trials = 360) {
    double worst = 0;
    for (int i = 0; i < trials; ++i) {
      const Attitude a{uniform(h_lo, h_hi), uniform(-tilt_deg, tilt_deg), uniform(-tilt_deg, tilt_deg)};
      const Eigen::Vector3d up = bud_to_world(a).transpose() * Eigen::Vector3d::UnitZ();
      auto h = domain::tilt_compensated_heading(domain::apply_calibration(raw_field(a), cal), up, 1e-3);
      if (!h) continue;
      worst = std::max(worst, std::abs(domain::angle_diff_deg(h->heading_deg - facing_offset_deg, a.heading_deg)));
    }
    return worst;
  }

  const Bud& bud() const { return bud_; }
  const EarthField& field() const { return field_; }

 private:
  Bud bud_;
  EarthField field_;
  Noise noise_;
  std::mt19937_64 rng_;
};

// The message a data-check stage would publish for r.
inline msg::CalibrationReference to_message(const Reference& r) {
  msg::CalibrationReference m;
  m.device_id(r.device_id);
  m.user_id(r.device_id.substr(0, r.device_id.find('/')));
  m.candidate_id(r.candidate_id);
  m.sample_time_ns(r.sample_time_ns);
  m.receive_time_ns(r.sample_time_ns);
  m.accepted(true);
  m.reason(msg::REJECT_NONE);
  m.phone_heading_deg(static_cast<float>(r.phone_heading_deg));
  m.mean_field_x_ut(static_cast<float>(r.field_ut.x()));
  m.mean_field_y_ut(static_cast<float>(r.field_ut.y()));
  m.mean_field_z_ut(static_cast<float>(r.field_ut.z()));
  const Eigen::Vector3d g = r.up * domain::kStandardGravity;
  m.mean_gravity_x_mps2(static_cast<float>(g.x()));
  m.mean_gravity_y_mps2(static_cast<float>(g.y()));
  m.mean_gravity_z_mps2(static_cast<float>(g.z()));
  m.sample_count(r.sample_count);
  m.radio_active(r.radio_active);
  return m;
}

// A fresh, empty directory under the system's temporary directory, unique per
// process and call, for persistence tests; the caller removes it.
inline std::string make_temp_dir(const std::string& prefix) {
  static int counter = 0;
  const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(stamp) + "_" +
                                   std::to_string(counter++));
  std::filesystem::create_directories(p);
  return p.string();
}

}  // namespace earmag::fit::synthetic
