// The small, deterministic world behind `earmag demo`: one user's head with a
// left and a right earbud, moving through yaw swings, head dips and rolls in
// the Earth's field.
//
// It is deliberately simple (no interference, no walking; that is the job of
// `earmag sim`): it exists so the main job can run end to end over DDS and
// show calibrated headings next to their truth. Each earbud has its own
// mounting on the head, hard-iron offsets of tens of µT (speaker and docking
// magnets, paper §III) and a y-axis gain different from x (the paper's scale
// ratio R), plus white noise on every sensor.
//
// World frame: x magnetic north, y west, z up. Body frames: FLU.
#pragma once

#include "earmag/messages.hpp"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <random>
#include <string>

namespace earmag::demo {

struct DemoBud {
  std::string device_id;       // "<user>/left"
  Eigen::Matrix3d mount;       // bud body -> head body rotation
  Eigen::Vector3d offset_ut;   // hard-iron offset added to the reading
  double gain_y;               // y-axis gain relative to x (R = 1 / gain_y)
};

class DemoWorld {
 public:
  // field: horizontal (north) and vertical (up, negative in the north) µT.
  DemoWorld(std::string user, double horizontal_ut, double vertical_ut, uint64_t seed);

  const std::string& user() const { return user_; }
  const std::array<DemoBud, 2>& buds() const { return buds_; }

  Eigen::Matrix3d head_rotation(double t_s) const;  // head body -> world
  Eigen::Matrix3d bud_rotation(int bud, double t_s) const;
  double true_heading_deg(int bud, double t_s) const;
  double head_heading_deg(double t_s) const;

  // Raw readings at time t (noise drawn from the seeded generator).
  msg::MagSample mag_sample(int bud, double t_s, int64_t stamp_ns);
  msg::ImuSample imu_sample(int bud, double t_s, int64_t stamp_ns);
  // The calibration that undoes the bud's offsets and gain: what a perfect fitter finds.
  msg::Calibration true_calibration(int bud, uint32_t version, int64_t stamp_ns) const;
  // Heading from the raw reading with no calibration (what an uncalibrated bud shows).
  static double uncalibrated_heading_deg(const msg::MagSample& raw, const Eigen::Matrix3d& bud_to_world);

 private:
  std::string user_;
  Eigen::Vector3d field_world_ut_;
  std::array<DemoBud, 2> buds_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
};

}  // namespace earmag::demo
