// The paper's eq. (2) as a linear least-squares problem, level and tilt-aware.
//
// Why linear: eq. (2) says the calibrated field of reference k points at the
// phone's heading h_k, tan h_k = (y_k − y_off)/(x_k − x_off). Multiplying out
// the tangent (which blows up at ±90°) gives the equivalent, everywhere-defined
//     (x_k − x_off) sin h_k − (y_k − y_off) cos h_k = 0,
// one linear equation in the offsets per reference: the offset lies on the
// line through the raw reading with direction (cos h_k, sin h_k). k ≥ 2
// references at distinct headings intersect in the offset; more are solved in
// the least-squares sense. This is paper_fit's whole method, and offset_fit's
// starting point before its nonlinear, robust refinement.
//
// Tilt-aware form: with the reference's level frame (forward f, left l) the
// constraint becomes (raw_k − o)·a_k = 0 with a_k = l cos h_k − f sin h_k, a
// linear equation in all three offsets. z is only determined when the
// references' gravity directions differ (for one tilt, moving o along up
// changes no heading), so the z offset is either solved or held at a given
// value, and a small ridge towards the prior keeps a rank-deficient problem
// solvable (its null direction then stays at the prior).
//
// The residual minimised is algebraic (distance from the offset to each line
// in µT), not the heading error; that is the paper's choice and good enough to
// start a nonlinear fit from.
#pragma once

#include "fit_reference.h"

#include <Eigen/Core>

#include <vector>

namespace earmag::fit {

struct LinearFit {
  bool ok = false;
  Eigen::Vector3d offset_ut = Eigen::Vector3d::Zero();
  double condition_number = 0;  // of the (column-scaled) design matrix; inf when singular
};

// Level (paper-exact): raw_xy[k] with heading h_deg[k]; z untouched (0).
LinearFit paper_linear_fit(const std::vector<Eigen::Vector2d>& raw_xy, const std::vector<double>& h_deg);

// Tilt-aware: references with their level frames and the headings the
// calibrated field must show (phone heading plus the facing offset).
// solve_z false holds z at prior.z(); ridge (µT⁻¹-free weight, e.g. 1e-6)
// pulls every offset weakly towards prior.
LinearFit tilt_linear_fit(const std::vector<Eigen::Vector3d>& raw, const std::vector<LevelFrame>& frames,
                          const std::vector<double>& h_deg, bool solve_z, const Eigen::Vector3d& prior,
                          double ridge);

}  // namespace earmag::fit
