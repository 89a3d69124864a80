// A synthetic earbud for the drift monitor and fusion tests: a head turning
// along a known yaw track, its gyro (with bias and noise) and the heading the
// heading stage would publish from a calibration whose error the test
// chooses. Level head, so up is the body z axis and the gyro's yaw rate is
// −ω_z: a heading increasing (turning right, clockwise seen from above) is a
// negative rotation about up.
#pragma once

#include "earmag/messages.hpp"

#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace earmag::drift::testing {

constexpr int64_t kStart = 1'767'225'600'000'000'000LL;  // 2026-01-01, UNIX ns
constexpr int64_t kMs = 1'000'000;

struct BudModel {
  std::string device_id = "u/left";
  std::function<double(double)> yaw_deg = [](double) { return 100.0; };  // true heading at t (s)
  std::function<double(double)> error_deg = [](double) { return 0.0; };  // heading error at t
  double gyro_bias_dps = 0.0;
  double gyro_noise_dps = 0.05;
  double heading_noise_deg = 1.0;
  uint32_t calibration_version = 1;
  float uncertainty_deg = 2.0f;
  uint32_t seed = 1;
};

// Produces the messages of one 50 ms packet at a time: 5 IMU samples
// (100 Hz) and 4 headings (80 Hz).
class SyntheticBud {
 public:
  explicit SyntheticBud(BudModel m) : m_(std::move(m)), rng_(m_.seed) {}

  double t_s() const { return static_cast<double>(packet_) * 0.05; }
  int64_t t_ns() const { return kStart + packet_ * 50 * kMs; }

  msg::ImuBatch imu() {
    msg::ImuBatch b;
    b.device_id(m_.device_id);
    b.user_id(m_.device_id.substr(0, m_.device_id.find('/')));
    for (int i = 0; i < 5; ++i) {
      const double t = t_s() + i * 0.01;
      // Central difference: the gyro measures the true rate, not the sampled one.
      const double rate_dps = (m_.yaw_deg(t + 0.0005) - m_.yaw_deg(t - 0.0005)) / 0.001;
      msg::ImuSample s;
      s.sample_time_ns(t_ns() + i * 10 * kMs);
      s.accel_z_mps2(9.80665f);
      s.gyro_z_radps(static_cast<float>((-rate_dps + m_.gyro_bias_dps + noise(m_.gyro_noise_dps)) * M_PI / 180));
      b.samples().push_back(s);
    }
    return b;
  }

  std::vector<msg::Heading> headings() {
    std::vector<msg::Heading> out;
    for (int i = 0; i < 4; ++i) {
      const double t = t_s() + i * 0.0125;
      double h = std::fmod(m_.yaw_deg(t) + m_.error_deg(t) + noise(m_.heading_noise_deg), 360.0);
      if (h < 0) h += 360.0;
      if (h >= 360.0) h = 0.0;
      msg::Heading x;
      x.device_id(m_.device_id);
      x.user_id(m_.device_id.substr(0, m_.device_id.find('/')));
      x.sample_time_ns(t_ns() + static_cast<int64_t>(i * 12.5 * kMs));
      x.heading_deg(static_cast<float>(h));
      x.mag_heading_deg(static_cast<float>(h));
      x.facing_heading_deg(static_cast<float>(h));
      x.uncertainty_deg(m_.uncertainty_deg);
      x.valid(true);
      x.invalid_reason(msg::HEADING_OK);
      x.calibration_version(m_.calibration_version);
      out.push_back(x);
    }
    return out;
  }

  void next() { ++packet_; }
  BudModel& model() { return m_; }

 private:
  double noise(double sigma) {
    if (sigma <= 0) return 0.0;
    return std::normal_distribution<double>(0.0, sigma)(rng_);
  }
  BudModel m_;
  std::mt19937 rng_;
  int64_t packet_ = 0;
};

// A smooth look-around: yaw ± amplitude with a period, around a centre.
inline std::function<double(double)> swinging(double centre, double amplitude, double period_s) {
  return [=](double t) { return centre + amplitude * std::sin(2 * M_PI * t / period_s); };
}

}  // namespace earmag::drift::testing
