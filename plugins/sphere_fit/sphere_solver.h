// sphere_fit's solver: hard-iron offsets (and optionally the paper's R) from
// raw magnetometer samples alone, with no phone.
//
// Why it works: a magnetometer turned in every direction in a constant field
// measures points on a sphere of radius |B| (an axis-aligned ellipsoid when
// the axes' gains differ) centred on the hard-iron offset. So the offset is
// the centre of the best-fitting sphere — the classic "figure 8" calibration
// (paper §VI), here fed by whatever the user's head does.
//
// How: first the linear (algebraic) sphere fit, |p − c|² = r² rewritten as
// 2 p·c + (r² − |c|²) = |p|², linear in (c, r² − |c|²), solved by
// column-pivoting QR with a rank check; then Levenberg–Marquardt (Ceres)
// on the geometric residual |diag(1, g_y, g_z)(p − c)| − r with a Huber
// loss, the gains g_y, g_z free only when coverage is good enough to tell an
// ellipsoid from a sphere. The paper's R (calibrated y = R (y − y_off)) is
// g_y; g_z has no place in the calibration message and only keeps z's gain
// from biasing the others.
//
// Why a coverage check: samples from a head that only turns about the
// vertical lie on a circle (a cone of directions), and a circle lies on
// infinitely many spheres — the fit would return a confident, wrong centre.
// The check looks at the unit directions d_k = (p_k − c)/|p_k − c| from the
// linear centre: the eigenvalues of their covariance are 1/3 each for a full
// sphere and 0 in the direction a flat arc does not explore. The smallest
// must reach min_coverage_eigenvalue, or the fit is refused with the reason.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace earmag::sphere_fit {

struct SphereOptions {
  double min_coverage_eigenvalue = 0.02;   // refuse below (a full sphere gives 1/3)
  bool fit_gains = true;                   // axis-aligned ellipsoid when coverage allows
  double ellipsoid_min_eigenvalue = 0.05;  // below this only a sphere is fitted
  double min_gain = 0.8;
  double max_gain = 1.25;
  double loss_scale_ut = 1.0;              // Huber scale of the geometric residual
  int max_iterations = 50;
};

struct SphereFit {
  bool ok = false;
  std::string reason;                                  // why not, when not
  Eigen::Vector3d center_ut = Eigen::Vector3d::Zero(); // the hard-iron offset
  double radius_ut = 0;                                // |B| in x's gain
  Eigen::Vector3d gains = Eigen::Vector3d::Ones();     // (1, g_y, g_z)
  bool gains_fitted = false;
  double rms_ut = 0;                                   // RMS geometric residual
  Eigen::Vector3d coverage = Eigen::Vector3d::Zero();  // direction covariance eigenvalues, ascending
};

// Eigenvalues (ascending) of the covariance of the unit directions from centre.
Eigen::Vector3d direction_coverage(const std::vector<Eigen::Vector3d>& samples, const Eigen::Vector3d& centre);

SphereFit fit_sphere(const std::vector<Eigen::Vector3d>& samples, const SphereOptions& options);

}  // namespace earmag::sphere_fit
