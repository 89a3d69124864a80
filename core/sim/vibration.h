// When one user rides a vehicle, and what its vibration adds to the buds'
// IMU: scenario.h's VibrationParams as a timeline.
//
// Why closed form: like the head motion and the radio timeline, every part
// is a sum of sinusoids inside time windows, drawn once, so a sensor can be
// sampled at any time in any order and the message merge stays free to
// interleave streams. Band-limited noise is such a sum too: many sinusoids
// of random frequency in the band and random phase (a random-phase
// multisine), which is noise-like to the chain but needs no filter state.
//
// Determinism: the episodes and their shared parts come from the user's
// "vibration" stream, each bud's own noise from its "<side>/vibration"
// stream; no other stream is touched, so switching vibration on changes no
// other draw of a seed.
#pragma once

#include "sim/rng.h"
#include "sim/scenario.h"

#include <Eigen/Core>

#include <utility>
#include <vector>

namespace earmag::sim {

// A sinusoid per axis at one frequency: amplitude_i sin(2 pi hz t + phase_i).
struct Wave {
  double hz = 0.0;
  Eigen::Vector3d amplitude = Eigen::Vector3d::Zero();
  Eigen::Vector3d phase_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d at(double t_s) const;
};

// Sums of waves, each set active in its own time window and faded in and out
// at the window's ends; zero outside every window.
class WavePackets {
 public:
  struct Packet {
    double start_s = 0.0;
    double stop_s = 0.0;
    std::vector<Wave> waves;
  };
  // Packets are added in time order and do not overlap.
  void add(Packet packet) { packets_.push_back(std::move(packet)); }
  Eigen::Vector3d at(double t_s) const;
  const std::vector<Packet>& packets() const { return packets_; }

 private:
  std::vector<Packet> packets_;
};

// chosen: a vehicle pulling away or stopping takes about a second to shake fully.
inline constexpr double kVibrationFadeS = 1.0;

class VibrationTimeline {
 public:
  struct Episode {
    double start_s = 0.0;
    double stop_s = 0.0;
    double rms_mps2 = 0.0;  // the vector RMS of tones + each bud's noise
  };

  VibrationTimeline() = default;  // no vibration
  VibrationTimeline(const VibrationParams& params, double duration_s, Rng rng);

  bool active(double t_s) const;
  // The parts both buds share: the vehicle's tones and sway (world frame,
  // m/s^2) and the head's angular vibration (head frame, rad/s).
  Eigen::Vector3d accel_world_mps2(double t_s) const { return accel_world_.at(t_s); }
  Eigen::Vector3d rate_head_radps(double t_s) const { return rate_head_.at(t_s); }
  const std::vector<Episode>& episodes() const { return episodes_; }

 private:
  void add_episode(const VibrationParams& p, double start_s, Rng& rng);

  std::vector<Episode> episodes_;
  WavePackets accel_world_;
  WavePackets rate_head_;
};

// One bud's own band-limited noise for every episode of the timeline (bud
// frame, m/s^2), noise_share of each episode's power.
WavePackets draw_bud_vibration(const VibrationTimeline& timeline, const VibrationParams& params, Rng rng);

}  // namespace earmag::sim
