// The earbud's own radio/audio interference (paper §III-B) and how to remove
// it from a raw magnetometer reading.
//
// Why: while an earbud streams audio its magnetometer reads an extra offset
// of about 10 µT that builds up over seconds after the audio starts and
// returns as gradually after it stops (the radio keeps sending for a while).
// With a model of that offset a heading stays right while music plays,
// instead of being dropped. One definition here, used by the stage that
// learns the model (interference_fit), the heading stage that applies it and
// the checks that judge the compensated field (drift_monitor,
// reference_checks).
//
// The model, in the bud frame:
//   raw = field + hard_iron + level(t) · (radio_offset + volume · audio_offset_per_volume)
// level(t) in [0, 1] relaxes first-order towards 1 while audio plays (time
// constant build_tau_s) and towards 0 while it does not (recover_tau_s).
// volume is the batch's audio_volume while audio plays, the last one after.
//
// Usage: one InterferenceLevel per device; call advance() for every raw
// sample in time order with the batch's flags, then offset() with the
// device's model gives what to subtract from that sample.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstdint>

namespace earmag::domain {

struct InterferenceModel {
  bool identified = false;  // false: nothing is subtracted, the bud behaves as without a model
  Eigen::Vector3d radio_offset_ut = Eigen::Vector3d::Zero();
  Eigen::Vector3d audio_offset_per_volume_ut = Eigen::Vector3d::Zero();  // µT per unit volume (0..1)
  double build_tau_s = 1.5;    // s, > 0
  double recover_tau_s = 2.0;  // s, > 0
  double residual_ut = 0.0;    // RMS disagreement of the evidence with the model, µT

  // The offset at full level for this volume, µT.
  Eigen::Vector3d full_offset_ut(double volume) const {
    return radio_offset_ut + volume * audio_offset_per_volume_ut;
  }
};

// The first-order level of one device, driven by its audio flag. Time in ns
// (the sample's own clock); a sample not after the previous one leaves the
// level as it is; a gap longer than ten time constants settles it.
class InterferenceLevel {
 public:
  // Advances to t_ns with audio playing or not at that sample; returns the level.
  // volume is ignored (the last one is kept) unless audio_active and 0 <= volume <= 1.
  double advance(int64_t t_ns, bool audio_active, double volume, const InterferenceModel& model) {
    if (audio_active && std::isfinite(volume) && volume >= 0.0 && volume <= 1.0) volume_ = volume;
    const double drive = audio_active ? 1.0 : 0.0;
    const bool first = !started_;
    if (first) {
      // Streaming at the first sample: it has been for long, most likely.
      level_ = drive;
      started_ = true;
    } else if (t_ns > last_ns_) {
      const double tau = audio_active ? model.build_tau_s : model.recover_tau_s;
      const double dt = static_cast<double>(t_ns - last_ns_) * 1e-9;
      level_ = drive + (level_ - drive) * std::exp(-dt / std::max(tau, 1e-3));
    }
    if (t_ns > last_ns_) last_ns_ = t_ns;
    if (!first && audio_active != audio_) edge_ns_ = t_ns;
    audio_ = audio_active;
    return level_;
  }

  double level() const { return level_; }
  double volume() const { return volume_; }
  // The audio flag of the newest sample; meaningful once started().
  bool audio_active() const { return audio_; }
  bool started() const { return started_; }
  // The sample time audio last started or stopped (INT64_MIN: not since the first sample).
  int64_t edge_ns() const { return edge_ns_; }
  // What the interference adds to the raw reading now, µT (zero when the model is not identified).
  Eigen::Vector3d offset_ut(const InterferenceModel& model) const {
    if (!model.identified) return Eigen::Vector3d::Zero();
    return level_ * model.full_offset_ut(volume_);
  }

 private:
  bool started_ = false;
  bool audio_ = false;
  int64_t last_ns_ = INT64_MIN;
  int64_t edge_ns_ = INT64_MIN;
  double level_ = 0.0;
  double volume_ = 0.0;
};

}  // namespace earmag::domain
