#include "sim/vibration.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {
namespace {

// chosen: enough sinusoids of random frequency that a bud's own part looks
// like noise across the band rather than a few tones.
constexpr int kNoiseComponents = 12;

// Raised-cosine fade over kVibrationFadeS at both ends of a window.
double fade(double since_start_s, double until_stop_s) {
  const double x = std::min(since_start_s, until_stop_s);
  if (x >= kVibrationFadeS) return 1.0;
  return 0.5 * (1.0 - std::cos(M_PI * std::max(0.0, x) / kVibrationFadeS));
}

// A wave at hz with random per-axis amplitudes (0..1, scaled later) and phases.
Wave random_wave(double hz, Rng& rng) {
  Wave w;
  w.hz = hz;
  // One statement per draw: the order of the draws is part of the output.
  for (int i = 0; i < 3; ++i) w.amplitude[i] = rng.uniform();
  for (int i = 0; i < 3; ++i) w.phase_rad[i] = rng.uniform(0.0, 2.0 * M_PI);
  return w;
}

std::vector<Wave> random_waves(int count, const Range& band_hz, Rng& rng) {
  std::vector<Wave> waves;
  for (int k = 0; k < count; ++k) {
    const double hz = rng.uniform(band_hz.min, band_hz.max);
    waves.push_back(random_wave(hz, rng));
  }
  return waves;
}

// Scales the waves so that the RMS of their vector sum is rms: sinusoids of
// different frequencies are uncorrelated, so the mean square is the sum of
// amplitude^2 / 2 over waves and axes.
void scale_to_rms(std::vector<Wave>& waves, double rms) {
  double mean_square = 0.0;
  for (const Wave& w : waves) mean_square += 0.5 * w.amplitude.squaredNorm();
  if (!(mean_square > 0.0)) return;
  const double k = rms / std::sqrt(mean_square);
  for (Wave& w : waves) w.amplitude *= k;
}

// Braking, pulling away, turning: a slow back-and-forth along one
// horizontal direction (world frame; no vertical part).
Wave sway_wave(const VibrationParams& p, Rng& rng) {
  const double amplitude = rng.uniform(p.sway_mps2.min, p.sway_mps2.max);
  const double hz = rng.uniform(p.sway_hz.min, p.sway_hz.max);
  const double azimuth = rng.uniform(0.0, 2.0 * M_PI);
  const double phase = rng.uniform(0.0, 2.0 * M_PI);
  Wave w;
  w.hz = hz;
  w.amplitude = Eigen::Vector3d(amplitude * std::cos(azimuth), amplitude * std::sin(azimuth), 0.0);
  w.phase_rad = Eigen::Vector3d(phase, phase, 0.0);
  return w;
}

}  // namespace

Eigen::Vector3d Wave::at(double t_s) const {
  const double arg = 2.0 * M_PI * hz * t_s;
  return Eigen::Vector3d(amplitude.x() * std::sin(arg + phase_rad.x()), amplitude.y() * std::sin(arg + phase_rad.y()),
                         amplitude.z() * std::sin(arg + phase_rad.z()));
}

Eigen::Vector3d WavePackets::at(double t_s) const {
  auto it = std::upper_bound(packets_.begin(), packets_.end(), t_s,
                             [](double t, const Packet& p) { return t < p.start_s; });
  if (it == packets_.begin()) return Eigen::Vector3d::Zero();
  const Packet& p = *(it - 1);
  if (!(t_s < p.stop_s)) return Eigen::Vector3d::Zero();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Wave& w : p.waves) sum += w.at(t_s);
  return fade(t_s - p.start_s, p.stop_s - t_s) * sum;
}

VibrationTimeline::VibrationTimeline(const VibrationParams& params, double duration_s, Rng rng) {
  const double per_hour = rng.uniform(params.episodes_per_hour.min, params.episodes_per_hour.max);
  if (!(per_hour > 0.0)) return;
  // A Poisson process over the time without vibration: exponential gaps
  // between the end of one ride and the start of the next.
  const double mean_gap_s = 3600.0 / per_hour;
  double start_s = rng.exponential(mean_gap_s);
  while (start_s < duration_s) {
    add_episode(params, start_s, rng);
    start_s = episodes_.back().stop_s + rng.exponential(mean_gap_s);
  }
}

void VibrationTimeline::add_episode(const VibrationParams& p, double start_s, Rng& rng) {
  Episode e;
  e.start_s = start_s;
  e.stop_s = start_s + rng.uniform(p.duration_s.min, p.duration_s.max);
  e.rms_mps2 = rng.uniform(p.rms_mps2.min, p.rms_mps2.max);

  // The vehicle's tones carry the power the buds' own noise does not.
  std::vector<Wave> tones = random_waves(p.tones, p.frequency_hz, rng);
  scale_to_rms(tones, e.rms_mps2 * std::sqrt(1.0 - p.noise_share));
  // The head rocks at the vehicle's frequencies, with its own amplitudes and phases.
  const double gyro_rms_radps = rng.uniform(p.gyro_rms_radps.min, p.gyro_rms_radps.max);
  std::vector<Wave> rocking;
  for (const Wave& tone : tones) rocking.push_back(random_wave(tone.hz, rng));
  scale_to_rms(rocking, gyro_rms_radps);
  tones.push_back(sway_wave(p, rng));  // not part of rms_mps2

  accel_world_.add(WavePackets::Packet{e.start_s, e.stop_s, std::move(tones)});
  rate_head_.add(WavePackets::Packet{e.start_s, e.stop_s, std::move(rocking)});
  episodes_.push_back(e);
}

bool VibrationTimeline::active(double t_s) const {
  auto it = std::upper_bound(episodes_.begin(), episodes_.end(), t_s,
                             [](double t, const Episode& e) { return t < e.start_s; });
  return it != episodes_.begin() && t_s < (it - 1)->stop_s;
}

WavePackets draw_bud_vibration(const VibrationTimeline& timeline, const VibrationParams& params, Rng rng) {
  WavePackets out;
  for (const VibrationTimeline::Episode& e : timeline.episodes()) {
    std::vector<Wave> noise = random_waves(kNoiseComponents, params.frequency_hz, rng);
    scale_to_rms(noise, e.rms_mps2 * std::sqrt(params.noise_share));
    out.add(WavePackets::Packet{e.start_s, e.stop_s, std::move(noise)});
  }
  return out;
}

}  // namespace earmag::sim
