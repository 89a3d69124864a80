// When one user's earbuds stream audio, when their radio is busy, and how
// far the interference offset has built up: paper §III-B as a timeline.
//
// What the paper measured, and how it is modelled here:
//  - While audio streams, the magnetometer drifts by about 10 uT and recovers
//    gradually after the audio stops: a first-order state x in [0, 1] that
//    approaches 1 with build_tau_s while streaming and 0 with recover_tau_s
//    afterwards. The offset is x times a per-bud vector (sensor_model.h).
//  - The Bluetooth radio keeps sending for a while after the audio stops and
//    that period matches the recovery: radio_active stays true for
//    radio_tail_s after each session.
//  - Wideband noise while the radio is active; a spike at the tone frequency
//    whose amplitude grows with the volume (above a threshold).
//  - Voice calls behave alike ("analogous trend").
// x(t) is closed-form between session boundaries (precomputed), so any
// sample time can be evaluated in any order.
#pragma once

#include "sim/rng.h"
#include "sim/scenario.h"

#include <vector>

namespace earmag::sim {

struct RadioAudioState {
  bool radio_active = false;  // Bluetooth streaming (a session, or its tail)
  bool audio_active = false;  // speaker playing
  AudioKind kind = AudioKind::kMusic;
  double volume = 0.0;        // 0..1 while audio_active
  double level = 0.0;         // interference offset as a fraction of its plateau, 0..1
  double tone_gain = 0.0;     // tone amplitude as a fraction of interference.tone_ut
  double tone_hz = 0.0;
  double tone_time_s = 0.0;   // time since the session started (the tone's phase clock)
  int player = 0;             // the music player of the last session started (interference.players)
  double session_volume = 0.0;  // that session's volume (also after it stopped: the offset decays from it)
};

// The first-order level x(t) of every session boundary with given time
// constants: towards 1 while a session plays (build_tau_s), towards 0 after
// (recover_tau_s). Closed-form between boundaries, any time in any order.
class LevelTimeline {
 public:
  struct Span {
    double start_s, stop_s;
  };
  LevelTimeline() = default;
  LevelTimeline(const std::vector<Span>& sessions, double build_tau_s, double recover_tau_s);
  double at(double t_s) const;

 private:
  struct Knot {  // from time_s on, x relaxes from x towards drive with tau
    double time_s;
    double x;
    double drive;
    double tau_s;
  };
  std::vector<Knot> knots_;
};

class RadioAudio {
 public:
  // players: which music player each session uses when interference.players > 1 (its own
  // stream, so other draws stay as they were).
  RadioAudio(const AudioParams& audio, const InterferenceParams& interference, double duration_s, Rng rng,
             Rng players);

  RadioAudioState state(double t_s) const;
  double level(double t_s) const;
  // The sessions in time order, absolute start/stop, never overlapping.
  struct Session {
    double start_s;
    double stop_s;
    AudioKind kind;
    double volume;
    double tone_hz;
    int player;
  };
  const std::vector<Session>& sessions() const { return sessions_; }
  std::vector<LevelTimeline::Span> spans() const;
  const Session* session_at(double t_s) const;  // the last session started at or before t_s

 private:
  InterferenceParams p_;
  std::vector<Session> sessions_;
  LevelTimeline level_;
};

}  // namespace earmag::sim
