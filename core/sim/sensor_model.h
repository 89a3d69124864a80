// One earbud's magnetometer and IMU: what the bud reports at a given time.
//
// Why: the calibration chain only ever sees raw readings, so this is where
// the simulated world becomes data with every distortion the paper
// describes, and where the ground truth of that distortion comes from.
//
// Magnetometer (body frame FLU, uT):
//   raw = G b + o_hard + o_drift(t) + x(t) o_radio(session) + tone(t) + n, quantised
// with b the Earth's field (WMM) rotated into the bud frame, G =
// diag(scale) (I + X) the per-axis gains with small cross-axis terms X,
// o_hard the hard-iron offset (speaker and docking magnets), o_drift the
// drift timeline, x(t) o_radio the radio/audio offset (radio_audio.h: x the
// bud's own level with its own time constants and the scenario's transient
// shape; o_radio the plateau of the session's player, or the call's, plus
// volume^k times the speaker's part), tone a
// sinusoid at the audio tone frequency while audio plays, and n white noise
// (plus wideband noise while the radio is active). Readings are rounded to
// the LSB and clipped to the full scale.
// Ground truth: offset = o_hard + o_drift + x o_radio and scale =
// diag(G) (so raw ~ scale * b + offset, per axis; X is not in the truth).
// Latency: the sample stamped t is all of the above at t - L (L per bud,
// BudSpec::mag_latency_s; clamped to the start of the run), because a real
// magnetometer's stamps lag what it measured; the truth stays at t.
//
// IMU (body frame FLU): gyro = the bud's angular rate (+ the head's angular
// vibration in a vehicle) + a constant bias + white noise; accelerometer =
// specific force (R^T (a + a_vehicle + g z_up) + the bud's own vibration
// noise, vibration.h) + white noise; both quantised to their LSB.
#pragma once

#include "earmag/messages.hpp"
#include "sim/drift.h"
#include "sim/head_motion.h"
#include "sim/radio_audio.h"
#include "sim/rng.h"
#include "sim/scenario.h"
#include "sim/vibration.h"

#include <Eigen/Core>

namespace earmag::sim {

// The fixed properties of one bud, drawn once per run.
struct BudSpec {
  Eigen::Matrix3d mount;              // bud frame -> head frame
  Eigen::Vector3d hard_iron_ut;
  Eigen::Vector3d scale;              // per-axis gains (diagonal of gain)
  Eigen::Matrix3d gain;               // diag(scale) (I + cross-axis)
  Eigen::Vector3d radio_offset_ut;    // plateau of the radio/audio offset
  Eigen::Vector3d tone_direction;     // unit; the speaker's field at the sensor
  double tone_phase_rad;
  Eigen::Vector3d gyro_bias_radps;
  // Drawn last, so that adding it left every earlier property of a seed as it was.
  double mag_latency_s = 0.0;         // the magnetometer's sample stamped t measured the field at t - this
  // Drawn after that (interference.players and the rest; off by default):
  double build_tau_factor = 1.0;      // this bud's time constants: the scenario's times these
  double recover_tau_factor = 1.0;
  Eigen::Vector3d call_offset_ut = Eigen::Vector3d::Zero();   // plateau during calls (call_own_offset)
  Eigen::Vector3d volume_offset_ut = Eigen::Vector3d::Zero(); // the speaker's part per unit volume^k
  std::vector<Eigen::Vector3d> player_offset_ut;              // players 1.. (player 0: radio_offset_ut)
};

// Draws every property of a bud; every draw is taken even when the side fixes
// the value, so fixing one property leaves the others as they were. New
// properties are drawn after all older ones, so a seed keeps its buds.
BudSpec draw_bud_spec(const BudParams& buds, const BudSide& side, const InterferenceParams& interference,
                      const ImuParams& imu, Rng& rng);

class BudSensor {
 public:
  // head, radio and vibration must outlive the sensor. field_world_ut:
  // north-west-up. own_vibration: this bud's vibration noise (bud frame,
  // draw_bud_vibration), on top of the user's shared vibration.
  BudSensor(BudSpec spec, const MagParams& mag, const ImuParams& imu, const InterferenceParams& interference,
            const HeadMotion& head, const RadioAudio& radio, DriftTimeline drift,
            const Eigen::Vector3d& field_world_ut, const VibrationTimeline& vibration,
            WavePackets own_vibration);

  Eigen::Matrix3d bud_to_world(const HeadPose& head) const { return head.head_to_world * spec_.mount; }
  Eigen::Vector3d true_offset_ut(double t_s) const;
  // The radio/audio part of it at t_s, and the bud's level (0..1, or above in an overshoot).
  Eigen::Vector3d interference_ut(double t_s) const;
  double interference_level(double t_s) const;
  const Eigen::Vector3d& true_scale() const { return spec_.scale; }
  bool in_case(double t_s) const { return drift_.in_case(t_s); }
  const BudSpec& spec() const { return spec_; }

  // Noise is drawn from `noise` (the caller's per-stream generator). t_s is
  // the sample's stamp in seconds from the start (stamp_ns is what the
  // message carries); the magnetometer measures at t_s - mag_latency_s.
  msg::MagSample mag_sample(double t_s, int64_t stamp_ns, Rng& noise) const;
  msg::ImuSample imu_sample(double t_s, int64_t stamp_ns, Rng& noise) const;

 private:
  BudSpec spec_;
  MagParams mag_;
  InterferenceParams interference_;
  double gyro_sigma_radps_;
  double accel_sigma_mps2_;
  double gyro_lsb_radps_;
  double accel_lsb_mps2_;
  const HeadMotion& head_;
  const RadioAudio& radio_;
  DriftTimeline drift_;
  Eigen::Vector3d field_world_ut_;
  const VibrationTimeline& vibration_;
  WavePackets own_vibration_;
  std::vector<std::pair<double, LevelTimeline>> level_parts_;  // weight, timeline: the transient's shape
};

}  // namespace earmag::sim
