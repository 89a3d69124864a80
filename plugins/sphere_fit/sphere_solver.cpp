#include "sphere_solver.h"

#include "fit_reference.h"  // fit::format

#include <ceres/ceres.h>

#include <Eigen/Dense>

#include <cmath>

namespace earmag::sphere_fit {
namespace {

// |diag(1, g_y, g_z)(p − c)| − r.
struct GeometricCost {
  Eigen::Vector3d p;
  template <typename T>
  bool operator()(const T* c, const T* r, const T* g, T* residual) const {
    const T dx = T(p.x()) - c[0];
    const T dy = g[0] * (T(p.y()) - c[1]);
    const T dz = g[1] * (T(p.z()) - c[2]);
    residual[0] = sqrt(dx * dx + dy * dy + dz * dz) - r[0];
    return true;
  }
};

}  // namespace

Eigen::Vector3d direction_coverage(const std::vector<Eigen::Vector3d>& samples, const Eigen::Vector3d& centre) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  int n = 0;
  for (const auto& p : samples) {
    const Eigen::Vector3d v = p - centre;
    const double len = v.norm();
    if (!(len > 1e-9)) continue;
    const Eigen::Vector3d d = v / len;
    mean += d;
    second += d * d.transpose();
    ++n;
  }
  if (n < 2) return Eigen::Vector3d::Zero();
  mean /= n;
  const Eigen::Matrix3d cov = second / n - mean * mean.transpose();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues();
}

namespace {

// The linear sphere fit, centred on the samples' mean for conditioning:
// its centre and r², or why there is none (*reason set).
bool linear_sphere(const std::vector<Eigen::Vector3d>& samples, Eigen::Vector3d* centre, double* r2,
                   std::string* reason) {
  const int n = static_cast<int>(samples.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : samples) mean += p;
  mean /= n;
  Eigen::MatrixXd a(n, 4);
  Eigen::VectorXd b(n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d q = samples[k] - mean;
    a.row(k) << 2 * q.x(), 2 * q.y(), 2 * q.z(), 1.0;
    b(k) = q.squaredNorm();
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  qr.setThreshold(1e-9);
  if (qr.rank() < 4) {
    *reason = "poor coverage: samples coplanar";
    return false;
  }
  const Eigen::Vector4d x = qr.solve(b);
  *centre = mean + x.head<3>();
  *r2 = x(3) + x.head<3>().squaredNorm();
  if (!std::isfinite(*r2) || *r2 <= 0) {
    *reason = "no sphere through the samples";
    return false;
  }
  return true;
}

// The geometric refinement from the linear fit (gains too when the coverage allows).
bool refine_sphere(const std::vector<Eigen::Vector3d>& samples, const SphereOptions& o, const Eigen::Vector3d& centre,
                   double r2, SphereFit& out) {
  double c[3] = {centre.x(), centre.y(), centre.z()};
  double r[1] = {std::sqrt(r2)};
  double g[2] = {1.0, 1.0};
  ceres::Problem problem;
  ceres::LossFunction* loss = o.loss_scale_ut > 0 ? new ceres::HuberLoss(o.loss_scale_ut) : nullptr;
  for (const auto& p : samples)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GeometricCost, 1, 3, 1, 2>(new GeometricCost{p}),
                             loss, c, r, g);
  out.gains_fitted = o.fit_gains && out.coverage(0) >= o.ellipsoid_min_eigenvalue;
  if (out.gains_fitted) {
    for (int i = 0; i < 2; ++i) {
      problem.SetParameterLowerBound(g, i, o.min_gain);
      problem.SetParameterUpperBound(g, i, o.max_gain);
    }
  } else {
    problem.SetParameterBlockConstant(g);
  }
  problem.SetParameterLowerBound(r, 0, 1e-3);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable() || !std::isfinite(c[0] + c[1] + c[2] + r[0] + g[0] + g[1])) {
    out.reason = "solver failed: " + summary.message;
    return false;
  }
  out.center_ut = Eigen::Vector3d(c[0], c[1], c[2]);
  out.radius_ut = r[0];
  out.gains = Eigen::Vector3d(1.0, g[0], g[1]);
  return true;
}

}  // namespace

SphereFit fit_sphere(const std::vector<Eigen::Vector3d>& samples, const SphereOptions& o) {
  SphereFit out;
  const int n = static_cast<int>(samples.size());
  if (n < 10) {
    out.reason = "too few samples";
    return out;
  }
  Eigen::Vector3d centre;
  double r2 = 0;
  if (!linear_sphere(samples, &centre, &r2, &out.reason)) return out;
  out.coverage = direction_coverage(samples, centre);
  if (!(out.coverage(0) >= o.min_coverage_eigenvalue)) {
    out.reason = fit::format("poor coverage: smallest direction eigenvalue %.3f < %.3f", out.coverage(0),
                             o.min_coverage_eigenvalue);
    return out;
  }
  if (!refine_sphere(samples, o, centre, r2, out)) return out;
  double sum2 = 0;
  for (const auto& p : samples) {
    const double e = (out.gains.asDiagonal() * (p - out.center_ut)).norm() - out.radius_ut;
    sum2 += e * e;
  }
  out.rms_ut = std::sqrt(sum2 / n);
  out.ok = true;
  return out;
}

}  // namespace earmag::sphere_fit
