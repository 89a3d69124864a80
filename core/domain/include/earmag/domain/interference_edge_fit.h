// The interference offset and its time constant from one audio on/off edge,
// with the head's rotation over the edge removed using the gyro. Needs no
// phone and no calibration.
//
// Why: at the moment an earbud starts or stops playing, the only thing that
// changes its magnetometer's reading, besides the head turning, is the
// radio/audio offset building up or returning (paper §III-B). Integrating the
// gyro from a moment before the edge says how the Earth's field turned in the
// bud frame; what the rotated field and a constant (the hard iron) do not
// explain is the interference, with the shape of interference.h's level.
//
// Model of every magnetometer sample i of the window (bud frame, µT):
//   raw_i = h + C_i e + x_i(τ) o + noise
// h: the hard iron plus everything fixed in the bud (unknown), e: the Earth's
// field in the bud frame at the window's start (unknown), C_i: the gyro's
// rotation from the start to sample i (world-fixed vector at the start ->
// same vector at i), o: the interference offset at full level (unknown), and
// x_i the level: x0 before the edge; after it, 1 + (x0 - 1) e^{-(t-t0)/τ} for
// an edge that starts audio and x0 e^{-(t-t0)/τ} for one that stops it. For
// a given τ the model is linear in (h, e, o): one least-squares solve per τ
// on a log grid, then a parabola through the best three (in log τ).
// With the head still, h and e are one constant (a small ridge splits them);
// o is still fixed by the step's shape.
//
// Usage: EdgeWindow::add_* with the raw samples and the bias-corrected gyro
// of the window in time order, then fit_edge().
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace earmag::domain {

struct EdgeWindow {
  double edge_s = 0.0;       // the edge, s, on the samples' clock
  bool audio_on = true;      // the edge starts audio (else it stops it)
  double level_before = 0.0; // the level at the edge (interference.h), from what is known so far
  std::vector<double> mag_t_s;
  std::vector<Eigen::Vector3d> mag_ut;
  std::vector<double> gyro_t_s;
  std::vector<Eigen::Vector3d> gyro_radps;  // bias removed as well as known

  void add_mag(double t_s, const Eigen::Vector3d& raw_ut) {
    mag_t_s.push_back(t_s);
    mag_ut.push_back(raw_ut);
  }
  void add_gyro(double t_s, const Eigen::Vector3d& w_radps) {
    gyro_t_s.push_back(t_s);
    gyro_radps.push_back(w_radps);
  }
};

struct EdgeFitOptions {
  double min_tau_s = 0.1;  // the grid of time constants searched, s
  double max_tau_s = 20.0;
  int tau_steps = 36;    // 1: the time constant is min_tau_s, not searched
};

struct EdgeFit {
  bool ok = false;
  std::string why;                               // when !ok
  Eigen::Vector3d offset_ut = Eigen::Vector3d::Zero();  // o, at full level
  double tau_s = 0.0;
  double rms_ut = 0.0;        // per-axis RMS of what the model leaves
  double systematic_ut = 0.0; // the same after a 1 s running mean: a shape the model misses, not noise
  double offset_sigma_ut = 0.0;  // 1-sigma of |o| from the noise and the solve's conditioning
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();  // the residual bias the fit found
  double rotation_deg = 0.0;  // the largest net turn from the window's start (gyro): what its scale error acts on
  size_t samples = 0;
};

EdgeFit fit_edge(const EdgeWindow& w, const EdgeFitOptions& o = {});

}  // namespace earmag::domain
