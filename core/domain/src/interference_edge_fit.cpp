#include "earmag/domain/interference_edge_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace earmag::domain {
namespace {

constexpr int kN = 12;  // h, e, o, the gyro's residual bias
using MatrixN = Eigen::Matrix<double, kN, kN>;
using VectorN = Eigen::Matrix<double, kN, 1>;
// The unknowns that do not depend on the time constant (h, e, bias), at
// their places in the full vector (o is at 6..8).
using BasisRow = Eigen::Matrix<double, 3, 9>;
constexpr int kBasisIndex[9] = {0, 1, 2, 3, 4, 5, 9, 10, 11};

// chosen: the prior on the gyro's residual bias (after the caller's
// estimate): a consumer gyro's turn-on bias is a few tenths of a degree per
// second, so 1 deg/s keeps the solve well posed without holding it back.
constexpr double kBiasPriorRadps = M_PI / 180.0;

// The rotations over the window and, per sample, S_i = sum of C_k^T dt: a
// residual bias b turns the field seen at sample i by -[C_i e]x C_i S_i b
// (to first order; e the Earth's field at the start, bud frame).
struct Rotations {
  std::vector<Eigen::Matrix3d> c, s;
};

// A longer silence of the gyro than this inside the window: its rotation is unknown.
constexpr double kMaxGyroGapS = 0.25;

// The gyro's rotation at every magnetometer sample: world-fixed vector at the
// first sample -> the same vector in the bud frame at sample i. Zero-order
// hold on the gyro; false when it does not cover the window.
bool integrate_rotations(const EdgeWindow& w, Rotations* out, double* turned_rad) {
  const auto& gt = w.gyro_t_s;
  if (gt.empty() || gt.front() > w.mag_t_s.front() + kMaxGyroGapS ||
      gt.back() < w.mag_t_s.back() - kMaxGyroGapS)
    return false;
  out->c.clear();
  out->s.clear();
  out->c.reserve(w.mag_t_s.size());
  out->s.reserve(w.mag_t_s.size());
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  double t = w.mag_t_s.front();
  size_t k = 0;  // gyro sample in force at t: the last one at or before t
  while (k + 1 < gt.size() && gt[k + 1] <= t) ++k;
  const auto step = [&](double to) {
    while (t < to) {
      const double next = (k + 1 < gt.size()) ? std::min(gt[k + 1], to) : to;
      const double hold = (k + 1 < gt.size() ? gt[k + 1] : to) - gt[k];
      if (hold > kMaxGyroGapS) return false;
      const Eigen::Vector3d rot = w.gyro_radps[k] * (next - t);
      sum += c.transpose() * (next - t);
      const double angle = rot.norm();
      if (angle > 0.0) c = Eigen::AngleAxisd(-angle, rot / angle).toRotationMatrix() * c;
      t = next;
      if (k + 1 < gt.size() && gt[k + 1] <= t) ++k;
    }
    return true;
  };
  for (double tm : w.mag_t_s) {
    if (!step(tm)) return false;
    out->c.push_back(c);
    out->s.push_back(sum);
    *turned_rad = std::max(*turned_rad, Eigen::AngleAxisd(c).angle());
  }
  return true;
}

double level_at(const EdgeWindow& w, double t_s, double tau_s) {
  if (t_s < w.edge_s) return w.level_before;
  const double decay = std::exp(-(t_s - w.edge_s) / tau_s);
  return w.audio_on ? 1.0 + (w.level_before - 1.0) * decay : w.level_before * decay;
}

// Everything of the normal equations that does not depend on the time
// constant, summed once per pass. Per sample the design is B_i = [I, C_i,
// J_i] (J_i zero without the bias), so its sums B_i^T B_i, B_i^T y_i are
// blocks of sums of C_i, J_i and their products, and y_i^T y_i. A time
// constant then only adds the level's column block, sums of x_i, x_i C_i and
// x_i J_i: the grid search costs a fraction of rebuilding the 12 x 12 system
// per time constant. The per-sample rows are not stored (the rotations and
// the bias Jacobians already are): a window's 3 x 9 rows would be 200 kB
// written and read again per pass.
struct Basis {
  const std::vector<Eigen::Matrix3d>* c = nullptr;    // C_i
  const std::vector<Eigen::Matrix3d>* jac = nullptr;  // J_i; null: bias not solved
  Eigen::Matrix<double, 9, 9> bb = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix<double, 9, 1> by = Eigen::Matrix<double, 9, 1>::Zero();
  double yy = 0.0;
  bool with_bias() const { return jac != nullptr; }
  // B_i theta_b, theta_b the 9 unknowns of the basis (h, e, bias).
  Eigen::Vector3d times(size_t i, const Eigen::Matrix<double, 9, 1>& tb) const {
    Eigen::Vector3d v = tb.head<3>() + (*c)[i] * tb.segment<3>(3);
    if (jac != nullptr) v.noalias() += (*jac)[i] * tb.tail<3>();
    return v;
  }
};

// bias_jacobian: per sample, the field's change per unit residual bias (null: bias not solved).
Basis make_basis(const EdgeWindow& w, const Rotations& r, const std::vector<Eigen::Matrix3d>* bias_jacobian) {
  Basis basis;
  basis.c = &r.c;
  basis.jac = bias_jacobian;
  Eigen::Matrix3d sc = Eigen::Matrix3d::Zero(), sj = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d sctc = Eigen::Matrix3d::Zero(), sctj = Eigen::Matrix3d::Zero(), sjtj = Eigen::Matrix3d::Zero();
  Eigen::Vector3d sy = Eigen::Vector3d::Zero(), scty = Eigen::Vector3d::Zero(), sjty = Eigen::Vector3d::Zero();
  const size_t n = w.mag_t_s.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Matrix3d& c = r.c[i];
    const Eigen::Vector3d& y = w.mag_ut[i];
    sc += c;
    sctc.noalias() += c.transpose() * c;
    sy += y;
    scty.noalias() += c.transpose() * y;
    if (bias_jacobian != nullptr) {
      const Eigen::Matrix3d& j = (*bias_jacobian)[i];
      sj += j;
      sctj.noalias() += c.transpose() * j;
      sjtj.noalias() += j.transpose() * j;
      sjty.noalias() += j.transpose() * y;
    }
    basis.yy += y.squaredNorm();
  }
  auto& bb = basis.bb;
  bb.block<3, 3>(0, 0) = static_cast<double>(n) * Eigen::Matrix3d::Identity();
  bb.block<3, 3>(0, 3) = sc;
  bb.block<3, 3>(0, 6) = sj;
  bb.block<3, 3>(3, 3) = sctc;
  bb.block<3, 3>(3, 6) = sctj;
  bb.block<3, 3>(6, 6) = sjtj;
  bb.block<3, 3>(3, 0) = sc.transpose();
  bb.block<3, 3>(6, 0) = sj.transpose();
  bb.block<3, 3>(6, 3) = sctj.transpose();
  basis.by << sy, scty, sjty;
  return basis;
}

struct Solve {
  VectorN theta = VectorN::Zero();
  MatrixN normal = MatrixN::Zero();
  MatrixN ridged = MatrixN::Zero();
  double rss = std::numeric_limits<double>::infinity();
};

Solve solve_at(const EdgeWindow& w, const Basis& basis, double bias_weight, double tau_s) {
  Solve s;
  double xx = 0.0, sx = 0.0;
  Eigen::Matrix3d sxc = Eigen::Matrix3d::Zero(), sxj = Eigen::Matrix3d::Zero();
  Eigen::Vector3d xy = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < w.mag_t_s.size(); ++i) {
    const double x = level_at(w, w.mag_t_s[i], tau_s);
    xx += x * x;
    sx += x;
    sxc.noalias() += x * (*basis.c)[i];
    if (basis.with_bias()) sxj.noalias() += x * (*basis.jac)[i];
    xy.noalias() += x * w.mag_ut[i];
  }
  BasisRow xb;
  xb << sx * Eigen::Matrix3d::Identity(), sxc, sxj;
  VectorN g = VectorN::Zero();
  for (int a = 0; a < 9; ++a) {
    g(kBasisIndex[a]) = basis.by(a);
    for (int b = 0; b < 9; ++b) s.normal(kBasisIndex[a], kBasisIndex[b]) = basis.bb(a, b);
    for (int k = 0; k < 3; ++k) s.normal(6 + k, kBasisIndex[a]) = s.normal(kBasisIndex[a], 6 + k) = xb(k, a);
  }
  g.segment<3>(6) = xy;
  s.normal.block<3, 3>(6, 6) = xx * Eigen::Matrix3d::Identity();
  // With the head still, h and C e are one column block: a ridge splits them
  // evenly without touching o.
  s.ridged = s.normal;
  const double ridge = 1e-6 * s.normal.topLeftCorner<6, 6>().trace() / 6.0;
  for (int j = 0; j < 6; ++j) s.ridged(j, j) += ridge;
  for (int j = 9; j < 12; ++j) s.ridged(j, j) += basis.with_bias() ? bias_weight : 1.0;
  // Columns differ in scale by 10^3 (µT per rad/s of bias over seconds):
  // solve the equilibrated system.
  const VectorN d = s.ridged.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const MatrixN scaled = d.asDiagonal() * s.ridged * d.asDiagonal();
  Eigen::LDLT<MatrixN> ldlt(scaled);
  if (ldlt.info() != Eigen::Success) return s;
  s.theta = d.asDiagonal() * ldlt.solve(d.asDiagonal() * g);
  s.rss = std::max(0.0, basis.yy - 2.0 * s.theta.dot(g) + s.theta.dot(s.normal * s.theta));
  return s;
}

// What the model leaves once noise is averaged out: the residuals' running
// mean over kSystematicWindowS, its per-axis RMS. White noise (and the
// speaker's tone) shrink by the square root of the samples averaged; a
// transient of another shape than the model's, or a rotation the gyro got
// wrong, does not.
constexpr double kSystematicWindowS = 1.0;

double systematic_residual(const EdgeWindow& w, const Basis& basis, const VectorN& theta, double tau_s) {
  const size_t n = w.mag_t_s.size();
  Eigen::Matrix<double, 9, 1> tb;
  for (int a = 0; a < 9; ++a) tb(a) = theta(kBasisIndex[a]);
  std::vector<Eigen::Vector3d> res(n);
  for (size_t i = 0; i < n; ++i)
    res[i] = w.mag_ut[i] - basis.times(i, tb) - level_at(w, w.mag_t_s[i], tau_s) * theta.segment<3>(6);
  double ss = 0.0;
  size_t count = 0, lo = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (size_t hi = 0; hi < n; ++hi) {
    sum += res[hi];
    while (w.mag_t_s[hi] - w.mag_t_s[lo] > kSystematicWindowS) sum -= res[lo++];
    if (w.mag_t_s[hi] - w.mag_t_s.front() < kSystematicWindowS) continue;  // a full window only
    ss += (sum / static_cast<double>(hi - lo + 1)).squaredNorm();
    ++count;
  }
  return count == 0 ? 0.0 : std::sqrt(ss / (3.0 * static_cast<double>(count)));
}

// The best time constant on the log grid, refined by a parabola in log tau
// (or the given one when tau_steps is 1); "" or why there is none.
std::string search_tau(const EdgeWindow& w, const Basis& basis, double weight, const EdgeFitOptions& o, double* tau) {
  if (o.tau_steps == 1) {  // the time constant is given
    *tau = o.min_tau_s;
    return std::isfinite(solve_at(w, basis, weight, *tau).rss) ? "" : "the least-squares solve failed";
  }
  const double log_min = std::log(o.min_tau_s), log_max = std::log(o.max_tau_s);
  const int steps = std::max(o.tau_steps, 3);
  const auto tau_at = [&](double k) { return std::exp(log_min + (log_max - log_min) * k / std::max(steps - 1, 1)); };
  std::vector<double> rss(static_cast<size_t>(steps));
  int best = 0;
  for (int k = 0; k < steps; ++k) {
    rss[k] = solve_at(w, basis, weight, tau_at(k)).rss;
    if (rss[k] < rss[best]) best = k;
  }
  if (!std::isfinite(rss[best])) return "the least-squares solve failed";
  if (best == 0 || best == steps - 1)
    return "the time constant is at the end of the searched range (no step of the expected shape)";
  const double ym = rss[best - 1], y0 = rss[best], yp = rss[best + 1];
  const double denom = ym - 2.0 * y0 + yp;
  const double shift = denom > 0.0 ? std::clamp(0.5 * (ym - yp) / denom, -0.5, 0.5) : 0.0;
  *tau = tau_at(best + shift);
  return "";
}

// The gyro bias's linearised effect on each sample, from an Earth field e.
std::vector<Eigen::Matrix3d> bias_jacobians(const Rotations& rot, const Eigen::Vector3d& e, size_t n) {
  std::vector<Eigen::Matrix3d> jac(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d v = rot.c[i] * e;
    Eigen::Matrix3d vx;
    vx << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    jac[i] = -vx * rot.c[i] * rot.s[i];
  }
  return jac;
}

}  // namespace

EdgeFit fit_edge(const EdgeWindow& w, const EdgeFitOptions& o) {
  EdgeFit out;
  const size_t n = w.mag_t_s.size();
  out.samples = n;
  size_t before = 0;
  for (double t : w.mag_t_s) before += t < w.edge_s ? 1 : 0;
  if (before < 10 || n - before < 20) {
    out.why = "too few magnetometer samples either side of the edge";
    return out;
  }
  Rotations rot;
  double turned_rad = 0.0;
  if (!integrate_rotations(w, &rot, &turned_rad)) {
    out.why = "the gyro does not cover the window";
    return out;
  }
  out.rotation_deg = turned_rad * 180.0 / M_PI;

  const double dof = std::max<double>(1.0, 3.0 * static_cast<double>(n) - kN);
  // Pass 1 without the bias; pass 2 with it, its Jacobian from pass 1's Earth field.
  double tau = 0.0;
  const Basis without_bias = make_basis(w, rot, nullptr);
  if (const std::string why = search_tau(w, without_bias, 0.0, o, &tau); !why.empty()) {
    out.why = why;
    return out;
  }
  const Solve first = solve_at(w, without_bias, 0.0, tau);
  const Eigen::Vector3d e = first.theta.segment<3>(3);
  const std::vector<Eigen::Matrix3d> jac = bias_jacobians(rot, e, n);
  const double noise = std::max(0.1, std::sqrt(first.rss / dof));
  const double weight = noise * noise / (kBiasPriorRadps * kBiasPriorRadps);
  const Basis with_bias = make_basis(w, rot, &jac);
  if (const std::string why = search_tau(w, with_bias, weight, o, &tau); !why.empty()) {
    out.why = why;
    return out;
  }
  const Solve s = solve_at(w, with_bias, weight, tau);
  out.tau_s = tau;
  out.offset_ut = s.theta.segment<3>(6);
  out.gyro_bias_radps = s.theta.tail<3>();
  out.rms_ut = std::sqrt(s.rss / dof);
  const MatrixN cov = s.ridged.ldlt().solve(MatrixN::Identity());
  out.offset_sigma_ut = out.rms_ut * std::sqrt(std::max(0.0, cov.block<3, 3>(6, 6).trace()));
  if (!std::isfinite(out.offset_sigma_ut)) out.offset_sigma_ut = std::numeric_limits<double>::infinity();
  out.systematic_ut = systematic_residual(w, with_bias, s.theta, tau);
  out.ok = true;
  return out;
}

}  // namespace earmag::domain
