// How one simulated user's head moves: its orientation, angular rate and
// linear acceleration at any time of the run.
//
// Why: the calibration chain is judged on motion like the paper's (small and
// large yaw moves, §V-A; walking indoors and outdoors, §V-B) and must cope
// with what people do around an unlock (hold still, or turn away). The
// motion is generated once, from the scenario and a random stream, as a set
// of closed-form tracks, so every sensor samples the same trajectory at its
// own times and the gyro and accelerometer are exactly consistent with the
// orientation the magnetometer and the truth see.
//
// How it is composed (angles in degrees, frames as in docs/conventions.md):
//   heading = initial + body yaw (corner turns) + head yaw on the body
//             (small and large moves, forced turns) + yaw wander
//   pitch   = head dips + pitch wander + walking bob (nose up positive)
//   roll    = roll wander + walking sway (right ear down positive)
//   head -> world rotation R = Rz(-heading) Ry(-pitch) Rx(roll), world x
//   magnetic north, y west, z up; walking adds vertical, fore-aft and lateral
//   accelerations at the step (and stride) frequency.
// Quiet windows (around unlocks) hold the head: no yaw move, dip or corner
// turn overlaps one; forced turns (head-turn unlocks) are placed exactly.
#pragma once

#include "sim/min_jerk_track.h"
#include "sim/rng.h"
#include "sim/scenario.h"

#include <Eigen/Core>

#include <array>
#include <vector>

namespace earmag::sim {

struct TimeWindow {
  double begin_s;
  double end_s;
};

// A head yaw move placed by the phone plan (a head turn during an unlock).
struct ForcedTurn {
  double start_s;
  double duration_s;
  double delta_deg;  // signed; flipped if it would pass the yaw limit
};

struct MotionConstraints {
  std::vector<TimeWindow> quiet;  // no random move overlaps these
  std::vector<ForcedTurn> turns;  // inside quiet windows
};

struct HeadPose {
  Eigen::Matrix3d head_to_world;     // rotates head-frame vectors into the world frame
  Eigen::Vector3d rate_body_radps;   // angular rate in the head frame (what a gyro measures)
  Eigen::Vector3d accel_world_mps2;  // linear acceleration, world frame, gravity excluded
  double heading_deg;                // [0, 360)
  double pitch_deg;
  double roll_deg;
};

class HeadMotion {
 public:
  HeadMotion(const HeadParams& params, double duration_s, const MotionConstraints& constraints, Rng rng);

  HeadPose pose(double t_s) const;
  double heading_deg(double t_s) const;       // head heading, [0, 360)
  double body_heading_deg(double t_s) const;  // walking direction (no head-on-body yaw), [0, 360)
  bool walking(double t_s) const;

 private:
  struct Sines {  // a sum of three sines: smooth wander with a closed-form rate
    std::array<double, 3> amplitude_deg{};
    std::array<double, 3> omega_radps{};
    std::array<double, 3> phase_rad{};
    void at(double t_s, double* value_deg, double* rate_degps) const;
  };
  struct WalkSegment {
    double begin_s;
    double end_s;
    double step_hz;
    double phase_rad;
  };
  struct Gait {  // walking contributions at one time
    double envelope = 0.0;
    double pitch_deg = 0.0, pitch_rate_degps = 0.0;
    double roll_deg = 0.0, roll_rate_degps = 0.0;
    double vertical_mps2 = 0.0, forward_mps2 = 0.0, lateral_mps2 = 0.0;
  };

  void build_walk(double duration_s, Rng& rng);
  void build_yaw(double duration_s, const MotionConstraints& c, Rng& rng);
  void build_corners(double duration_s, const MotionConstraints& c, Rng& rng);
  void build_dips(double duration_s, const MotionConstraints& c, Rng& rng);
  Sines draw_sines(double amplitude_deg, Rng& rng) const;
  const WalkSegment* segment_at(double t_s) const;
  Gait gait(double t_s) const;

  HeadParams p_;
  double initial_heading_deg_ = 0.0;
  MinJerkTrack head_yaw_;  // head on body, degrees
  MinJerkTrack body_yaw_;  // corner turns, degrees (accumulates)
  MinJerkTrack dip_;       // pitch, degrees (<= 0)
  Sines yaw_wander_, pitch_wander_, roll_wander_;
  std::vector<WalkSegment> walk_;
};

// True when [begin, end] overlaps any window (windows need not be sorted).
bool overlaps_any(double begin_s, double end_s, const std::vector<TimeWindow>& windows);

}  // namespace earmag::sim
