#include "linear_heading_fit.h"

#include <Eigen/Dense>

#include <cmath>
#include <limits>

namespace earmag::fit {
namespace {

// Least squares by SVD, reporting the condition number of the design matrix;
// solving through the normal equations would square it.
LinearFit solve(const Eigen::MatrixXd& a, const Eigen::VectorXd& b, int cols) {
  LinearFit out;
  if (a.rows() < cols) return out;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& s = svd.singularValues();
  const double smax = s(0);
  const double smin = s(s.size() - 1);
  out.condition_number = smin > 1e-12 * std::max(smax, 1e-300) ? smax / smin
                                                               : std::numeric_limits<double>::infinity();
  if (!std::isfinite(out.condition_number)) return out;
  const Eigen::VectorXd x = svd.solve(b);
  if (!x.allFinite()) return out;
  out.offset_ut.head(cols) = x.head(cols);
  out.ok = true;
  return out;
}

}  // namespace

LinearFit paper_linear_fit(const std::vector<Eigen::Vector2d>& raw_xy, const std::vector<double>& h_deg) {
  const int n = static_cast<int>(raw_xy.size());
  if (n < 2 || h_deg.size() != raw_xy.size()) return LinearFit{};
  // o_x sin h − o_y cos h = x sin h − y cos h   (eq. 2 multiplied by cos h · (x − o_x))
  Eigen::MatrixXd a(n, 2);
  Eigen::VectorXd b(n);
  for (int k = 0; k < n; ++k) {
    const double s = std::sin(h_deg[k] * kDegToRad), c = std::cos(h_deg[k] * kDegToRad);
    a(k, 0) = s;
    a(k, 1) = -c;
    b(k) = raw_xy[k].x() * s - raw_xy[k].y() * c;
  }
  return solve(a, b, 2);
}

LinearFit tilt_linear_fit(const std::vector<Eigen::Vector3d>& raw, const std::vector<LevelFrame>& frames,
                          const std::vector<double>& h_deg, bool solve_z, const Eigen::Vector3d& prior,
                          double ridge) {
  const int n = static_cast<int>(raw.size());
  if (n < 2 || frames.size() != raw.size() || h_deg.size() != raw.size()) return LinearFit{};
  const int cols = solve_z ? 3 : 2;
  const int ridge_rows = ridge > 0 ? cols : 0;
  Eigen::MatrixXd a(n + ridge_rows, cols);
  Eigen::VectorXd b(n + ridge_rows);
  for (int k = 0; k < n; ++k) {
    const double s = std::sin(h_deg[k] * kDegToRad), c = std::cos(h_deg[k] * kDegToRad);
    // (raw − o)·a_k = 0: the calibrated field has no component across heading h_k.
    const Eigen::Vector3d ak = frames[k].left * c - frames[k].forward * s;
    a.row(k) = ak.head(cols).transpose();
    b(k) = raw[k].dot(ak) - (solve_z ? 0.0 : ak.z() * prior.z());
  }
  for (int j = 0; j < ridge_rows; ++j) {
    a.row(n + j).setZero();
    a(n + j, j) = ridge;
    b(n + j) = ridge * prior(j);
  }
  LinearFit out = solve(a, b, cols);
  if (out.ok && !solve_z) out.offset_ut.z() = prior.z();
  return out;
}

}  // namespace earmag::fit
