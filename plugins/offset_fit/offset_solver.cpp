#include "offset_solver.h"

#include "linear_heading_fit.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

namespace earmag::offset_fit {
namespace {

using fit::kDegToRad;
using fit::kRadToDeg;

inline double scalar(double x) { return x; }
template <typename T, int N>
double scalar(const ceres::Jet<T, N>& j) {
  return j.a;
}

// Wraps a heading difference into (−180, 180] by a constant multiple of 360,
// which leaves its derivatives alone.
template <typename T>
T wrap_deg(const T& d) {
  const double k = std::round(scalar(d) / 360.0);
  return d - T(360.0 * k);
}

// m = diag(1, R, 1)(r − o): the calibrated field of a raw reading, as every cost sees it.
template <typename T>
struct Calibrated {
  T x, y, z;
};
template <typename T>
Calibrated<T> calibrated(const Eigen::Vector3d& raw, const T* oxy, const T* oz, const T* ratio) {
  return {T(raw.x()) - oxy[0], ratio[0] * (T(raw.y()) - oxy[1]), T(raw.z()) - oz[0]};
}

// e_k = wrap(atan2(m·l, m·f) − φ − p), m = diag(1, R, 1)(r − o).
struct HeadingCost {
  Eigen::Vector3d raw, forward, left;
  double phone_deg;

  template <typename T>
  bool operator()(const T* oxy, const T* oz, const T* ratio, const T* phi, T* residual) const {
    const Calibrated<T> m = calibrated(raw, oxy, oz, ratio);
    const T mf = m.x * forward.x() + m.y * forward.y() + m.z * forward.z();
    const T ml = m.x * left.x() + m.y * left.y() + m.z * left.z();
    const T psi = atan2(ml, mf) * kRadToDeg;
    residual[0] = wrap_deg(psi - phi[0] - T(phone_deg));
    return true;
  }
};

// w·(|m| − F): the calibrated field should have the Earth's magnitude.
struct MagnitudeCost {
  Eigen::Vector3d raw;
  double expected_ut, weight;

  template <typename T>
  bool operator()(const T* oxy, const T* oz, const T* ratio, T* residual) const {
    const Calibrated<T> m = calibrated(raw, oxy, oz, ratio);
    residual[0] = weight * (sqrt(m.x * m.x + m.y * m.y + m.z * m.z) - T(expected_ut));
    return true;
  }
};

// w·(m·up − V): the calibrated field's vertical component should be the
// Earth's (WMM's −Z). With the magnitude it fixes the offset components a
// narrow arc of headings cannot (along the field, and across it in the
// vertical plane), so it is only switched on where those are otherwise
// unobservable: it trusts the model's inclination at the gateway.
struct VerticalCost {
  Eigen::Vector3d raw, up;
  double expected_ut, weight;

  template <typename T>
  bool operator()(const T* oxy, const T* oz, const T* ratio, T* residual) const {
    const Calibrated<T> m = calibrated(raw, oxy, oz, ratio);
    residual[0] = weight * (m.x * up.x() + m.y * up.y() + m.z * up.z() - T(expected_ut));
    return true;
  }
};

// w·(φ − φ₀): the prior on the facing offset, weighted so that its
// "variance" matches a heading residual's (w = reference noise / prior σ).
struct PriorCost {
  double prior, weight;
  template <typename T>
  bool operator()(const T* phi, T* residual) const {
    residual[0] = weight * (phi[0] - T(prior));
    return true;
  }
};

// ρ(e²) of the loss, for ranking start points the way the solver will.
double robust_cost(double e, const SolveOptions& o) {
  const double s = o.loss_scale_deg, e2 = e * e;
  switch (o.loss) {
    case RobustLoss::kNone: return e2;
    case RobustLoss::kHuber: return std::abs(e) <= s ? e2 : 2 * s * std::abs(e) - s * s;
    case RobustLoss::kCauchy: return s * s * std::log1p(e2 / (s * s));
  }
  return e2;
}

ceres::LossFunction* make_loss(const SolveOptions& o) {
  switch (o.loss) {
    case RobustLoss::kNone: return nullptr;
    case RobustLoss::kHuber: return new ceres::HuberLoss(o.loss_scale_deg);
    case RobustLoss::kCauchy: return new ceres::CauchyLoss(o.loss_scale_deg);
  }
  return nullptr;
}

Eigen::MatrixXd dense(const ceres::CRSMatrix& crs) {
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) j(r, crs.cols[k]) = crs.values[k];
  return j;
}

// Condition number of J with every column scaled to unit length: large when
// two free parameters move the residuals alike (not separable), infinite when
// one moves nothing. Unit-free, so µT, degrees and R compare fairly.
double normalised_condition(Eigen::MatrixXd j) {
  if (j.rows() == 0 || j.cols() == 0) return std::numeric_limits<double>::infinity();
  for (int c = 0; c < j.cols(); ++c) {
    const double n = j.col(c).norm();
    if (!(n > 1e-12)) return std::numeric_limits<double>::infinity();
    j.col(c) /= n;
  }
  if (j.rows() < j.cols()) return std::numeric_limits<double>::infinity();
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(j).singularValues();
  const double smin = s(s.size() - 1);
  return smin > 1e-12 ? s(0) / smin : std::numeric_limits<double>::infinity();
}

}  // namespace

double heading_residual_deg(const fit::Reference& r, const domain::FieldCalibration& cal,
                            double facing_offset_deg) {
  auto h = domain::tilt_compensated_heading(domain::apply_calibration(r.field_ut, cal), r.up, 1e-3);
  if (!h) return std::numeric_limits<double>::quiet_NaN();
  return domain::angle_diff_deg(h->heading_deg - facing_offset_deg, r.phone_heading_deg);
}

namespace {

// The unknowns as Ceres holds them: one parameter block each.
struct Unknowns {
  double oxy[2];
  double oz[1];
  double ratio[1];
  double phi[1];
};
// Which SolveResult::sigma entries each free block's Jacobian columns are.
struct FreeBlocks {
  std::vector<double*> blocks;
  std::vector<int> index;
};

// One heading residual per reference; with the field known, its |B| and vertical component too.
void add_residuals(ceres::Problem& problem, const std::vector<fit::Reference>& refs,
                   const std::vector<Eigen::Vector3d>& raw, const std::vector<fit::LevelFrame>& frames,
                   const SolveOptions& o, Unknowns& u) {
  ceres::LossFunction* loss = make_loss(o);  // shared; the problem deletes it once
  const int n = static_cast<int>(refs.size());
  for (int k = 0; k < n; ++k) {
    auto* cost = new ceres::AutoDiffCostFunction<HeadingCost, 1, 2, 1, 1, 1>(
        new HeadingCost{raw[k], frames[k].forward, frames[k].left, refs[k].phone_heading_deg});
    problem.AddResidualBlock(cost, loss, u.oxy, u.oz, u.ratio, u.phi);
  }
  if (o.expected_field_ut > 0 && o.magnitude_weight_deg_per_ut > 0) {
    for (int k = 0; k < n; ++k) {
      auto* cost = new ceres::AutoDiffCostFunction<MagnitudeCost, 1, 2, 1, 1>(
          new MagnitudeCost{raw[k], o.expected_field_ut, o.magnitude_weight_deg_per_ut});
      problem.AddResidualBlock(cost, loss, u.oxy, u.oz, u.ratio);
    }
  }
  if (o.vertical_weight_deg_per_ut > 0 && std::isfinite(o.expected_vertical_ut)) {
    for (int k = 0; k < n; ++k) {
      auto* cost = new ceres::AutoDiffCostFunction<VerticalCost, 1, 2, 1, 1>(
          new VerticalCost{raw[k], refs[k].up.normalized(), o.expected_vertical_ut, o.vertical_weight_deg_per_ut});
      problem.AddResidualBlock(cost, loss, u.oxy, u.oz, u.ratio);
    }
  }
}

// Bounds the estimated unknowns and holds the others constant (φ with its prior).
FreeBlocks free_the_estimated(ceres::Problem& problem, const SolveOptions& o, Unknowns& u, double phi_prior,
                              int* free_parameters) {
  const double omax = o.max_offset_ut;
  const double phi_max = std::max(0.0, o.max_facing_offset_deg);
  FreeBlocks f;
  std::vector<double*>& free_blocks = f.blocks;
  std::vector<int>& free_index = f.index;
  free_blocks = {u.oxy};
  free_index = {kOffsetX, kOffsetY};
  for (int i = 0; i < 2; ++i) {
    problem.SetParameterLowerBound(u.oxy, i, -omax);
    problem.SetParameterUpperBound(u.oxy, i, omax);
  }
  *free_parameters = 2;
  if (o.estimate_z) {
    problem.SetParameterLowerBound(u.oz, 0, -omax);
    problem.SetParameterUpperBound(u.oz, 0, omax);
    free_blocks.push_back(u.oz);
    free_index.push_back(kOffsetZ);
    ++*free_parameters;
  } else {
    problem.SetParameterBlockConstant(u.oz);
  }
  if (o.estimate_scale_ratio) {
    problem.SetParameterLowerBound(u.ratio, 0, o.min_scale_ratio);
    problem.SetParameterUpperBound(u.ratio, 0, o.max_scale_ratio);
    free_blocks.push_back(u.ratio);
    free_index.push_back(kScaleRatio);
    ++*free_parameters;
  } else {
    problem.SetParameterBlockConstant(u.ratio);
  }
  if (o.estimate_facing_offset && phi_max > 0) {
    if (o.facing_offset_prior_sigma_deg > 0)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 1, 1>(new PriorCost{
                                   phi_prior, o.reference_noise_deg / o.facing_offset_prior_sigma_deg}),
                               nullptr, u.phi);
    problem.SetParameterLowerBound(u.phi, 0, -phi_max);
    problem.SetParameterUpperBound(u.phi, 0, phi_max);
    free_blocks.push_back(u.phi);
    free_index.push_back(kFacingOffset);
    ++*free_parameters;
  } else {
    problem.SetParameterBlockConstant(u.phi);
  }

  return f;
}

ceres::Solver::Summary run_solver(ceres::Problem& problem, const SolveOptions& o) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  so.function_tolerance = 1e-10;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  return summary;
}

// Residuals at the solution: the mean field, each reference's heading residual, rms over inliers.
void residuals_at_solution(const std::vector<fit::Reference>& refs, const std::vector<Eigen::Vector3d>& raw,
                           const std::vector<fit::LevelFrame>& frames, const SolveOptions& o, SolveResult& out) {
  const int n = static_cast<int>(refs.size());
  double sum2 = 0;
  int inliers = 0;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d m = domain::apply_calibration(raw[k], out.calibration);
    out.mean_total_ut += m.norm() / n;
    out.mean_horizontal_ut += (m - m.dot(frames[k].up) * frames[k].up).norm() / n;
    const double e = heading_residual_deg(refs[k], out.calibration, out.facing_offset_deg);
    out.residuals_deg.push_back(e);
    if (std::isfinite(e) && std::abs(e) <= o.outlier_threshold_deg) {
      sum2 += e * e;
      ++inliers;
    } else {
      ++out.outliers;
    }
  }
  out.rms_deg = inliers > 0 ? std::sqrt(sum2 / inliers) : std::numeric_limits<double>::infinity();

}

// The σ's and the condition number from the Jacobian of the free blocks.
void observability(ceres::Problem& problem, const FreeBlocks& f, const SolveOptions& o, SolveResult& out) {
  const std::vector<double*>& free_blocks = f.blocks;
  const std::vector<int>& free_index = f.index;
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = free_blocks;
  eo.apply_loss_function = true;  // an outlier the loss ignores tells nothing about observability
  ceres::CRSMatrix jacobian;
  double cost = 0;
  out.sigma.setConstant(std::numeric_limits<double>::quiet_NaN());
  out.condition_number = std::numeric_limits<double>::infinity();
  if (problem.Evaluate(eo, &cost, nullptr, nullptr, &jacobian)) {
    const Eigen::MatrixXd j = dense(jacobian);
    out.condition_number = normalised_condition(j);
    // Gauss-Newton covariance; a singular JᵀJ leaves every σ infinite.
    const Eigen::MatrixXd jtj = j.transpose() * j;
    Eigen::LDLT<Eigen::MatrixXd> ldlt(jtj);
    const bool invertible = ldlt.info() == Eigen::Success && std::isfinite(out.condition_number) &&
                            ldlt.vectorD().minCoeff() > 1e-12 * std::max(1.0, ldlt.vectorD().maxCoeff());
    const Eigen::MatrixXd cov =
        invertible ? Eigen::MatrixXd(ldlt.solve(Eigen::MatrixXd::Identity(jtj.rows(), jtj.cols())))
                   : Eigen::MatrixXd::Constant(jtj.rows(), jtj.cols(), std::numeric_limits<double>::infinity());
    for (size_t c = 0; c < free_index.size(); ++c)
      out.sigma(free_index[c]) = o.reference_noise_deg * std::sqrt(std::max(0.0, cov(c, c)));
  }
}

// Levenberg–Marquardt from one start point, then residuals, σ's and the
// condition number at the solution.
SolveResult refine(const std::vector<fit::Reference>& refs, const std::vector<Eigen::Vector3d>& raw,
                   const std::vector<fit::LevelFrame>& frames, const SolveOptions& o, const Eigen::Vector3d& start,
                   double start_phi, double ratio_prior, double phi_prior) {
  SolveResult out;
  const double omax = o.max_offset_ut;
  Unknowns u{{std::clamp(start.x(), -omax, omax), std::clamp(start.y(), -omax, omax)},
             {std::clamp(start.z(), -omax, omax)}, {ratio_prior}, {start_phi}};
  ceres::Problem problem;
  add_residuals(problem, refs, raw, frames, o, u);
  const FreeBlocks f = free_the_estimated(problem, o, u, phi_prior, &out.free_parameters);
  const ceres::Solver::Summary summary = run_solver(problem, o);
  out.iterations = static_cast<int>(summary.iterations.size());
  if (!summary.IsSolutionUsable() || !std::isfinite(u.oxy[0]) || !std::isfinite(u.oxy[1]) ||
      !std::isfinite(u.oz[0]) || !std::isfinite(u.ratio[0]) || !std::isfinite(u.phi[0])) {
    out.message = "solver failed: " + summary.message;
    return out;
  }
  out.calibration.offset_ut = Eigen::Vector3d(u.oxy[0], u.oxy[1], u.oz[0]);
  out.calibration.scale_ratio = u.ratio[0];
  out.facing_offset_deg = u.phi[0];
  residuals_at_solution(refs, raw, frames, o, out);
  observability(problem, f, o, out);
  out.converged = true;
  out.final_cost = summary.final_cost;
  return out;
}

}  // namespace

namespace {

// The start point: eq. (2) linear, on a grid of facing offsets (φ's prior
// counted), the lowest robust cost of the headings.
struct LinearStart {
  Eigen::Vector3d offset_ut;
  double phi_deg;
};
LinearStart linear_start(const std::vector<fit::Reference>& refs, const std::vector<Eigen::Vector3d>& raw,
                         const std::vector<fit::LevelFrame>& frames, const SolveOptions& o, double phi_max,
                         double phi_prior, double ratio_prior) {
  const int n = static_cast<int>(refs.size());
  std::vector<double> phis;
  if (o.estimate_facing_offset) {
    for (double p = -std::floor(phi_max); p <= phi_max + 1e-9; p += 1.0) phis.push_back(p);
  } else {
    phis.push_back(phi_prior);
  }
  double best_cost = std::numeric_limits<double>::infinity();
  LinearStart st{o.prior_offset_ut, phi_prior};
  for (double phi : phis) {
    std::vector<double> h(n);
    for (int k = 0; k < n; ++k) h[k] = refs[k].phone_heading_deg + phi;
    const fit::LinearFit lin = fit::tilt_linear_fit(raw, frames, h, o.estimate_z, o.prior_offset_ut, 1e-3);
    if (!lin.ok) continue;
    domain::FieldCalibration cal{lin.offset_ut, ratio_prior};
    double cost = 0;
    if (o.estimate_facing_offset && o.facing_offset_prior_sigma_deg > 0) {
      const double p = (phi - phi_prior) * o.reference_noise_deg / o.facing_offset_prior_sigma_deg;
      cost += p * p;
    }
    for (int k = 0; k < n; ++k) {
      const double e = heading_residual_deg(refs[k], cal, phi);
      cost += std::isfinite(e) ? robust_cost(e, o) : robust_cost(180.0, o);
    }
    if (cost < best_cost) {
      best_cost = cost;
      st.offset_ut = lin.offset_ut;
      st.phi_deg = phi;
    }
  }

  return st;
}

  // With the magnitude residual on, |m| = F has two roots along up for z
  // (the field pointing down through the bud, or up), and a local solver
  // started near one stays there; at references of one tilt the headings
  // barely tell them apart (the wrong root only shows as tilt changes). So z
  // starts where the references' mean vertical component is the expected
  // one: WMM's sign (expected_vertical_ut) when known — the field points
  // down in the northern hemisphere — else both roots, keeping the better fit.
struct Start {
  double z;
  bool preferred;
};
std::vector<Start> z_starts(const std::vector<Eigen::Vector3d>& raw, const std::vector<fit::LevelFrame>& frames,
                            const SolveOptions& o, const Eigen::Vector3d& start_offset) {
  const int n = static_cast<int>(raw.size());
  std::vector<Start> starts = {{o.estimate_z ? start_offset.z() : o.prior_offset_ut.z(), true}};
  if (o.estimate_z && o.expected_field_ut > 0) {
    std::vector<double> verticals;
    if (std::isfinite(o.expected_vertical_ut)) {
      verticals = {o.expected_vertical_ut};
    } else {
      double h = 0;
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d m = raw[k] - start_offset;
        h += (m - m.dot(frames[k].up) * frames[k].up).norm() / n;
      }
      const double v = std::sqrt(std::max(0.0, o.expected_field_ut * o.expected_field_ut - h * h));
      verticals = {-v, v};
    }
    starts.clear();
    for (double v : verticals) {
      // (raw_k − (o_x, o_y, z))·u_k = v, least squares over k.
      double num = 0, den = 0;
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d& u = frames[k].up;
        const Eigen::Vector3d q(raw[k].x() - start_offset.x(), raw[k].y() - start_offset.y(), raw[k].z());
        num += u.z() * (q.dot(u) - v);
        den += u.z() * u.z();
      }
      // Without a known sign the downward root (northern hemisphere) breaks ties.
      if (den > 1e-9) starts.push_back({num / den, v <= 0});
    }
    if (starts.empty()) starts.push_back({start_offset.z(), true});
  }
  return starts;
}

}  // namespace

SolveResult solve(const std::vector<fit::Reference>& refs, const SolveOptions& o) {
  SolveResult out;
  const int n = static_cast<int>(refs.size());
  if (n < 2) {
    out.message = "fewer than 2 references";
    return out;
  }
  std::vector<fit::LevelFrame> frames;
  std::vector<Eigen::Vector3d> raw;
  for (const auto& r : refs) {
    auto f = fit::level_frame(r.up);
    if (!f) {
      out.message = "a reference has no level frame";
      return out;
    }
    frames.push_back(*f);
    raw.push_back(r.field_ut);
  }
  const double phi_max = std::max(0.0, o.max_facing_offset_deg);
  const double phi_prior = std::clamp(o.prior_facing_offset_deg, -phi_max, phi_max);
  const double ratio_prior = std::clamp(o.prior_scale_ratio, o.min_scale_ratio, o.max_scale_ratio);
  const LinearStart st = linear_start(refs, raw, frames, o, phi_max, phi_prior, ratio_prior);
  const Eigen::Vector3d& start = st.offset_ut;
  const double start_phi = st.phi_deg;
  const std::vector<Start> starts = z_starts(raw, frames, o, start);
  std::vector<SolveResult> results;
  for (const Start& s0 : starts)
    results.push_back(refine(refs, raw, frames, o, Eigen::Vector3d(start.x(), start.y(), s0.z), start_phi,
                             ratio_prior, phi_prior));
  int best = -1;
  for (int i = 0; i < static_cast<int>(results.size()); ++i)
    if (results[i].converged && (best < 0 || results[i].final_cost < results[best].final_cost)) best = i;
  if (best < 0) return results.front();
  // A near-tie goes to the expected sign.
  for (int i = 0; i < static_cast<int>(results.size()); ++i)
    if (i != best && starts[i].preferred && results[i].converged &&
        results[i].final_cost <= 1.05 * results[best].final_cost)
      best = i;
  return results[best];
}

}  // namespace earmag::offset_fit
