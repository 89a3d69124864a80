// earmag::domain::OrientationFilter — see the header for the method, the
// sources of its ideas ([VQF], [Mahony]) and the units of every argument.
#include "earmag/domain/orientation_filter.h"

#include <algorithm>
#include <cmath>

namespace earmag::domain {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

double sq(double x) { return x * x; }

double wrap_pi(double a) {
  if (a > kPi) a -= 2 * kPi;
  else if (a < -kPi) a += 2 * kPi;
  if (a > kPi || a < -kPi) a = std::remainder(a, 2 * kPi);
  return a;
}

// First-order smoothing gain for a step dt and time constant tau (continuous time).
double gain_from_tau(double dt, double tau) {
  if (tau <= 0) return 1.0;
  return 1.0 - std::exp(-dt / tau);
}

bool finite3(const Eigen::Vector3d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

// Rotation by the rotation vector w*dt (right-multiplied onto a body->frame quaternion).
Eigen::Quaterniond exp_step(const Eigen::Vector3d& w, double dt) {
  const double n = w.norm();
  if (n * dt < 1e-12) return Eigen::Quaterniond(1, 0.5 * w.x() * dt, 0.5 * w.y() * dt, 0.5 * w.z() * dt).normalized();
  const double half = 0.5 * n * dt;
  const double s = std::sin(half) / n;
  return Eigen::Quaterniond(std::cos(half), s * w.x(), s * w.y(), s * w.z());
}

}  // namespace

const char* to_string(FilterInput r) {
  switch (r) {
    case FilterInput::kAccepted: return "accepted";
    case FilterInput::kNonFinite: return "non_finite";
    case FilterInput::kTimeNotIncreasing: return "time_not_increasing";
    case FilterInput::kOutOfRange: return "out_of_range";
    case FilterInput::kZeroVector: return "zero_vector";
    case FilterInput::kTooOld: return "too_old";
    case FilterInput::kNoImuYet: return "no_imu_yet";
    case FilterInput::kTimeJump: return "time_jump";
  }
  return "unknown";
}

const char* to_string(MagState s) {
  switch (s) {
    case MagState::kUndisturbed: return "undisturbed";
    case MagState::kDisturbedCoasting: return "disturbed_coasting";
    case MagState::kReconverging: return "reconverging";
  }
  return "unknown";
}

// x'' = ω²(u − x) − √2 ω x', ω = √2/τ (Butterworth, the same cut-off as [VQF]'s
// fc = √2/(2πτ)); zero-order-hold discretisation: Φ = e^{A dt} in closed form
// (poles −a ± ia, a = ω/√2), Γ = (I − Φ)·e1 (the fixed point for a constant input).
void OrientationFilter::Lp2Coeffs::set(double tau_s, int64_t dt) {
  if (dt == dt_ns && tau_s == tau) return;
  dt_ns = dt;
  tau = tau_s;
  const double h = static_cast<double>(dt) * 1e-9;
  const double w = std::sqrt(2.0) / tau_s;
  const double a = w / std::sqrt(2.0);
  const double e = std::exp(-a * h), c = std::cos(a * h), s = std::sin(a * h) / a;
  // A + aI = [[a, 1], [−ω², −a]]
  p11 = e * (c + s * a);
  p12 = e * s;
  p21 = e * (-s * w * w);
  p22 = e * (c - s * a);
  g1 = 1.0 - p11;
  g2 = -p21;
}

template <int N>
const Eigen::Matrix<double, N, 1>& OrientationFilter::Lp2<N>::step(const Eigen::Matrix<double, N, 1>& x,
                                                                    const Lp2Coeffs& c, double dt_s,
                                                                    double tau_s) {
  if (!ready) {
    // Start from the mean of the first tau seconds instead of one sample [VQF].
    sum += x;
    ++n;
    t += dt_s;
    y = sum / n;
    if (t >= tau_s) {
      ready = true;
      v.setZero();
    }
    return y;
  }
  const Eigen::Matrix<double, N, 1> y0 = y;
  y = c.p11 * y0 + c.p12 * v + c.g1 * x;
  v = c.p21 * y0 + c.p22 * v + c.g2 * x;
  return y;
}

bool OrientationFilter::too_far_ahead(int64_t t_ns, int64_t previous_ns) const {
  // In doubles: the difference of two arbitrary int64 stamps may overflow.
  return static_cast<double>(t_ns) - static_cast<double>(previous_ns) > opt_.max_time_jump_s * 1e9;
}

OrientationFilter::OrientationFilter(const OrientationFilterOptions& options) : opt_(options) {
  opt_.history_size = std::clamp(opt_.history_size, 4, 100000);
  hist_.resize(static_cast<size_t>(opt_.history_size));
  pend_.resize(64);
  reset();
}

void OrientationFilter::reset() {
  q_gyr_.setIdentity();
  q_acc_.setIdentity();
  delta_ = 0;
  bias_.setZero();
  bias_P_ = Eigen::Matrix3d::Identity() * sq(opt_.bias_sigma_init_dps * kDeg);
  t_imu_ = t_mag_ = 0;
  have_imu_ = have_mag_ = false;
  c_acc_ = c_rest_ = c_mag_cur_ = Lp2Coeffs();
  acc_lp_.clear();
  rest_gyr_lp_.clear();
  rest_acc_lp_.clear();
  r_lp_.clear();
  rb_lp_.clear();
  mag_nd_lp_.clear();
  dyn_ms_ = rot_ms_ = 0;
  drift_rate_ = 0;
  trust_ = 1;
  rest_t_ = 0;
  rest_ = false;
  last_gyr_lp_.setZero();
  forget_field();
  latency_s_ = std::clamp(opt_.mag_latency_init_s, -opt_.max_mag_latency_s, opt_.max_mag_latency_s);
  lr_w_ = lr_x_ = lr_y_ = lr_xx_ = lr_xy_ = lr_yy_ = 0;
  lat_hp_init_ = false;
  mb_init_ = false;
  mb_r3_.setZero();
  mb_r3b_ = 0;
  lat_lp_e_ = lat_lp_w_ = 0;
  lat_resid_ = 0;
  var_bv_ = sq(opt_.bias_sigma_init_dps * kDeg);
  P_hh_ = sq(kPi);  // heading unknown
  P_hb_ = 0;
  P_tt_ = sq(kPi / 2);  // tilt unknown
  P_tb_ = 0;
  gc_imu_dt_ns_ = gc_mag_dt_ns_ = -1;
  hist_n_ = hist_head_ = 0;
  pend_n_ = pend_head_ = 0;
  have_mag_in_ = false;
  t_mag_in_ = 0;
}

OrientationFilter::Quat OrientationFilter::orientation_6d() const { return (q_acc_ * q_gyr_).normalized(); }

OrientationFilter::Quat OrientationFilter::orientation() const {
  const Quat qz(Eigen::AngleAxisd(delta_, Vec3::UnitZ()));
  return (qz * q_acc_ * q_gyr_).normalized();
}

double OrientationFilter::heading_of(const Quat& q) {
  const Vec3 x = q * Vec3::UnitX();             // north, west, up
  double h = std::atan2(-x.y(), x.x()) / kDeg;  // clockwise from north
  if (h < 0) h += 360.0;
  if (h >= 360.0) h -= 360.0;
  return h;
}

double OrientationFilter::heading_deg() const { return heading_of(orientation()); }

bool OrientationFilter::orientation_6d_at(int64_t t_ns, Quat* q) const {
  Quat qg;
  Vec3 w;
  if (!gyro_quat_at(t_ns, &qg, &w)) return false;
  *q = (q_acc_ * qg).normalized();
  return true;
}

OrientationFilter::Quat OrientationFilter::with_heading(const Quat& q6) const {
  return (Quat(Eigen::AngleAxisd(delta_, Vec3::UnitZ())) * q6).normalized();
}

double OrientationFilter::field_heading_offset_rad(const Quat& q6, const Vec3& mag) {
  const Vec3 m6 = q6 * mag;
  return (m6.x() == 0 && m6.y() == 0) ? 0.0 : -std::atan2(m6.y(), m6.x());
}

bool OrientationFilter::orientation_at(int64_t t_ns, Quat* q) const {
  Quat q6;
  if (!orientation_6d_at(t_ns, &q6)) return false;
  *q = with_heading(q6);
  return true;
}

void OrientationFilter::forget_field_reference() {
  mag_ref_norm_ = mag_ref_dip_ = 0;
  mag_cand_norm_ = -1;
  mag_cand_dip_ = mag_cand_t_ = 0;
  mag_undist_t_ = 0;
  mag_reject_t_ = opt_.mag_max_rejection_s;
  mag_dist_ = true;
  mag_state_ = MagState::kReconverging;
  last_innov_ = 0;
}

void OrientationFilter::forget_field() {
  forget_field_reference();
  k_mag_init_ = 1;
  heading_init_ = false;
  heading_init_t_ = 0;
}

void OrientationFilter::relearn_field() {
  forget_field_reference();
  mag_nd_lp_.clear();
  lat_hp_init_ = false;  // the innovation may step with the field
  pend_n_ = pend_head_ = 0;
}

void OrientationFilter::restart_heading() {
  relearn_field();
  k_mag_init_ = 1;
  heading_init_ = false;
  // The tilt is known already: the first sample's running mean is the magnetometer's own
  // heading, as good as a compass's, so the heading counts as initialised at once.
  heading_init_t_ = 0.5;
  drift_rate_ = 0;
  mb_init_ = false;
  P_hh_ = sq(kPi);
  P_hb_ = 0;
  have_mag_ = false;
}

double OrientationFilter::heading_sigma_deg() const { return std::sqrt(std::max(P_hh_, 0.0)) / kDeg; }
double OrientationFilter::tilt_sigma_deg() const { return std::sqrt(std::max(P_tt_, 0.0)) / kDeg; }
double OrientationFilter::gyro_bias_sigma_dps() const { return std::sqrt(bias_P_.diagonal().maxCoeff()) / kDeg; }
double OrientationFilter::mag_ref_dip_deg() const { return mag_ref_dip_ / kDeg; }

FilterInput OrientationFilter::update_imu(int64_t t_ns, const Vec3& gyr, const Vec3& acc) {
  if (!finite3(gyr) || !finite3(acc)) return FilterInput::kNonFinite;
  if (have_imu_ && t_ns <= t_imu_) return FilterInput::kTimeNotIncreasing;
  if (have_imu_ && too_far_ahead(t_ns, t_imu_)) return FilterInput::kTimeJump;
  if (gyr.norm() > opt_.max_gyro_radps || acc.norm() > opt_.max_accel_mps2) return FilterInput::kOutOfRange;
  if (acc.x() == 0 && acc.y() == 0 && acc.z() == 0) return FilterInput::kZeroVector;

  if (have_imu_ && static_cast<double>(t_ns - t_imu_) * 1e-9 > opt_.restart_gap_s) {
    // The rotation during the gap is unknown: keep what belongs to the sensor.
    const Vec3 bias = bias_;
    const Eigen::Matrix3d bias_P = bias_P_;
    const double latency = latency_s_, var_bv = var_bv_;
    const bool had_mag_in = have_mag_in_;
    const int64_t t_mag_in = t_mag_in_;
    reset();
    bias_ = bias;
    bias_P_ = bias_P;
    var_bv_ = var_bv;
    latency_s_ = latency;
    have_mag_in_ = had_mag_in;
    t_mag_in_ = t_mag_in;
  }
  int64_t dt_ns = 0;
  if (have_imu_) {
    dt_ns = t_ns - t_imu_;
    const int64_t max_ns = static_cast<int64_t>(opt_.max_imu_gap_s * 1e9);
    if (dt_ns > max_ns) {
      // A gap: the rotation during it is unknown; integrate as max_imu_gap_s and say so
      // in the σ (the heading and tilt variance grow by a turn of up to 90°/s over the gap).
      const double gap = static_cast<double>(dt_ns - max_ns) * 1e-9;
      P_hh_ += sq(std::min(gap * kPi / 2, kPi));
      P_tt_ += sq(std::min(gap * kPi / 4, kPi / 2));
      dt_ns = max_ns;
    }
  }
  have_imu_ = true;
  t_imu_ = t_ns;
  imu_step(static_cast<double>(dt_ns) * 1e-9, gyr, acc);
  if (pend_n_ > 0) drain_pending_mag();
  return FilterInput::kAccepted;
}

void OrientationFilter::imu_step(double dt, const Vec3& gyr, const Vec3& acc) {
  const int64_t dt_ns = static_cast<int64_t>(std::llround(dt * 1e9));
  const bool first = hist_n_ == 0;
  detect_rest(dt, dt_ns, gyr, acc);

  // --- strapdown integration of the bias-corrected gyro
  const Vec3 w = gyr - bias_;
  if (dt > 0) {
    q_gyr_ = q_gyr_ * exp_step(w, dt);
    q_gyr_.normalize();
  }
  const double trust_q = accelerometer_trust(dt, dt_ns, acc, w, first);
  const TiltStep t = tilt_step(dt, dt_ns, acc, opt_.tau_acc_s / trust_q);

  const Quat q6 = q_acc_ * q_gyr_;
  // --- gyro bias [VQF]
  bias_step(dt, q6, t.corr_rate, t.was_ready ? trust_q : 0.0);
  propagate_uncertainty(dt, w, q6.toRotationMatrix(), t);
  remember_gyro(w);
}

// Rest detection [VQF]: gyro and acc close to their 0.5 s low-passes for rest_min_s.
void OrientationFilter::detect_rest(double dt, int64_t dt_ns, const Vec3& gyr, const Vec3& acc) {
  c_rest_.set(opt_.rest_filter_tau_s, dt_ns);
  const Vec3& g_lp = rest_gyr_lp_.step(gyr, c_rest_, dt, opt_.rest_filter_tau_s);
  const Vec3& a_lp = rest_acc_lp_.step(acc, c_rest_, dt, opt_.rest_filter_tau_s);
  last_gyr_lp_ = g_lp;
  const double clip = opt_.bias_clip_dps * kDeg;
  const bool quiet = (gyr - g_lp).squaredNorm() < sq(opt_.rest_gyro_threshold_dps * kDeg) &&
                     g_lp.cwiseAbs().maxCoeff() <= clip &&
                     (acc - a_lp).squaredNorm() < sq(opt_.rest_accel_threshold_mps2);
  if (quiet) {
    rest_t_ += dt;
    if (rest_t_ >= opt_.rest_min_s) rest_ = true;
  } else {
    rest_t_ = 0;
    rest_ = false;
  }

}

// The accelerometer's trust (trust_), and its value quantised for the tilt filter.
double OrientationFilter::accelerometer_trust(double dt, int64_t dt_ns, const Vec3& acc, const Vec3& w, bool first) {
  // --- accelerometer trust: low-passed (|f| − g)²; under strong dynamics the
  // inertial-frame low-pass averages longer (tau_acc_s / trust), which keeps it unbiased
  // (every sample still enters) and lowers the noise that vibration leaves in it.
  // The averaging time that balances accelerometer noise R against gyro drift q is
  // sqrt(R/q) (steady-state complementary/Kalman filter): R grows with (|f| − g)², q with
  // the residual bias² + (scale error·|ω|)². So the trust (tau_acc_s / averaging time) is
  //   sqrt(1 + (|ω|/ω_ref)²) / (rms(|f| − g) / accel_dynamic),  ω_ref = bias_ref / scale error,
  // clamped to [accel_min_trust, 1]: vibration without rotation averages longer, fast
  // turns (whose gyro errors grow with |ω|) do not.
  const double dn = acc.norm() - opt_.gravity_mps2;
  if (dt_ns != gc_imu_dt_ns_) {  // constant time constants: recomputed only when dt changes
    gc_imu_dt_ns_ = dt_ns;
    gc_kd_ = gain_from_tau(dt, opt_.rest_filter_tau_s);
  }
  const double kd = gc_kd_;
  dyn_ms_ = first ? dn * dn : dyn_ms_ + kd * (dn * dn - dyn_ms_);
  rot_ms_ = first ? w.squaredNorm() : rot_ms_ + kd * (w.squaredNorm() - rot_ms_);
  const double w_ref = opt_.trust_bias_ref_dps * kDeg / std::max(opt_.gyro_scale_error, 1e-6);
  trust_ = std::clamp(std::sqrt((1.0 + rot_ms_ / sq(w_ref)) * sq(opt_.accel_dynamic_mps2) / std::max(dyn_ms_, 1e-12)),
                      opt_.accel_min_trust, 1.0);
  // quantised to 1/32 so that the filter coefficients are recomputed only when it moves
  const double trust_q = std::max(opt_.accel_min_trust, std::round(trust_ * 32.0) / 32.0);
  return trust_q;

}

// The tilt: the specific force low-passed in the strapdown (inertial) frame [VQF], q_acc_ aligned to it.
OrientationFilter::TiltStep OrientationFilter::tilt_step(double dt, int64_t dt_ns, const Vec3& acc, double tau_acc) {
  // --- tilt: low-pass the specific force in the strapdown (inertial) frame [VQF]
  c_acc_.set(tau_acc, dt_ns);
  TiltStep t;
  t.was_ready = acc_lp_.ready;
  const int n_before = acc_lp_.n;
  const Vec3& a_inertial_lp = acc_lp_.step(q_gyr_ * acc, c_acc_, dt, opt_.tau_acc_s);
  Vec3 a6 = q_acc_ * a_inertial_lp;
  const double an = a6.norm();
  if (an > 1e-9) {
    a6 /= an;
    const double h = std::hypot(a6.x(), a6.y());
    // While the low-pass initialises it is a running mean; either way align to it.
    t.k_tilt = t.was_ready ? gain_from_tau(dt, tau_acc) : 1.0 / (n_before + 1);
    if (h > 1e-12) {
      const double theta = std::atan2(h, a6.z());  // angle from the low-passed gravity to +z
      const Vec3 axis(a6.y() / h, -a6.x() / h, 0.0);
      q_acc_ = Quat(Eigen::AngleAxisd(theta, axis)) * q_acc_;
      q_acc_.normalize();
      if (dt > 0) t.corr_rate = axis * (theta / dt);
    }
  }

  return t;
}

// Uncertainty propagation (rad², per axis): heading and tilt with their bias covariances.
void OrientationFilter::propagate_uncertainty(double dt, const Vec3& w, const Eigen::Matrix3d& R6, const TiltStep& t) {
  const double k_tilt = t.k_tilt;
  const bool was_ready = t.was_ready;
  const Vec3 zb = R6.row(2).transpose();  // world vertical in body
  const double var_bv = zb.dot(bias_P_ * zb);
  var_bv_ = var_bv;
  const double var_bh = std::max(0.0, 0.5 * (bias_P_.trace() - var_bv));
  const double arw = sq(opt_.gyro_noise_dps_rthz * kDeg);
  const double wz = (R6 * w).z();
  const double wh = std::sqrt(std::max(0.0, w.squaredNorm() - wz * wz));
  // scale-factor error treated as correlated over ~1 s (a head turn): variance rate (s·ω)²·1 s
  const double qh = arw + sq(opt_.gyro_scale_error * wz);
  const double qt = arw + sq(opt_.gyro_scale_error * wh);
  P_hh_ += -2 * dt * P_hb_ + dt * dt * var_bv + qh * dt;
  P_hb_ += -dt * var_bv;
  P_tt_ += -2 * dt * P_tb_ + dt * dt * var_bh + qt * dt;
  P_tb_ += -dt * var_bh;
  if (k_tilt > 0) {
    // The gravity reference is as noisy as the specific force is disturbed: trust is
    // accel_dynamic / rms(|f| − g) (imu_step), so its variance scales with 1/trust².
    const double R = sq(opt_.tilt_noise_deg * kDeg) * std::max(1.0, dt > 0 ? opt_.tilt_error_correlation_s / dt : 1.0) /
                     sq(std::max(trust_, opt_.accel_min_trust));
    P_tt_ = sq(1 - k_tilt) * P_tt_ + sq(k_tilt) * (was_ready ? R : sq(opt_.tilt_noise_deg * kDeg));
    P_tb_ *= (1 - k_tilt);
  }
  P_hb_ = std::clamp(P_hb_, -std::sqrt(P_hh_ * var_bv), std::sqrt(P_hh_ * var_bv));
  P_tb_ = std::clamp(P_tb_, -std::sqrt(P_tt_ * var_bh), std::sqrt(P_tt_ * var_bh));
  P_hh_ = std::min(P_hh_, sq(kPi));
  P_tt_ = std::min(P_tt_, sq(kPi / 2));

}

// The gyro's orientation at this IMU sample, for the magnetometer's samples to look up.
void OrientationFilter::remember_gyro(const Vec3& w) {
  HistoryEntry& e = hist_[static_cast<size_t>(hist_head_)];
  e.t_ns = t_imu_;
  e.q_gyr = q_gyr_;
  e.w_gyr = w;
  hist_head_ = (hist_head_ + 1) % opt_.history_size;
  hist_n_ = std::min(hist_n_ + 1, opt_.history_size);
}

void OrientationFilter::bias_step(double dt, const Quat& q6, const Vec3& corr_rate, double weight) {
  if (dt <= 0) return;
  const double clip = opt_.bias_clip_dps * kDeg;
  const Eigen::Matrix3d R = q6.toRotationMatrix();
  // Low-pass R and R·b with the tilt low-pass: the correction rate reflects the bias
  // through that filter, so the measurement model must see the same filter [VQF].
  Eigen::Matrix<double, 9, 1> rv = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(R.data());
  const Eigen::Vector2d rb = (R * bias_).head<2>();
  const Eigen::Matrix<double, 9, 1>& rlp = r_lp_.step(rv, c_acc_, dt, opt_.tau_acc_s);
  const Eigen::Vector2d& rblp = rb_lp_.step(rb, c_acc_, dt, opt_.tau_acc_s);
  const Eigen::Matrix3d Rlp = Eigen::Map<const Eigen::Matrix3d>(rlp.data());

  // Random walk: variance grows by (0.1 °/s)² per bias_forgetting_time_s, up to P0.
  const double V = sq(0.1 * kDeg) * dt / opt_.bias_forgetting_time_s;
  const double P0 = sq(opt_.bias_sigma_init_dps * kDeg);
  for (int i = 0; i < 3; ++i)
    if (bias_P_(i, i) < P0) bias_P_(i, i) += V;

  Eigen::Vector3d e;
  Eigen::Matrix3d H;
  Eigen::Vector3d Wd;
  if (rest_) {
    e = last_gyr_lp_ - bias_;
    H.setIdentity();
    const double p = sq(opt_.bias_sigma_rest_dps * kDeg);
    Wd.setConstant(p * p / V + p);
  } else if (weight > 0) {
    e.head<2>() = -corr_rate.head<2>() + rblp - Rlp.topRows<2>() * bias_;
    e.z() = -Rlp.row(2).dot(bias_);
    H = Rlp;
    const double p = sq(opt_.bias_sigma_motion_dps * kDeg);
    const double wm = (p * p / V + p) / weight;
    Wd << wm, wm, wm / std::max(opt_.bias_vertical_forgetting, 1e-10);
  } else {
    return;
  }
  e = e.cwiseMax(-clip).cwiseMin(clip);
  const Eigen::Matrix3d PHt = bias_P_ * H.transpose();
  Eigen::Matrix3d S = H * PHt;
  S.diagonal() += Wd;
  const Eigen::Matrix3d K = PHt * S.inverse();
  bias_ += K * e;
  bias_P_ -= K * H * bias_P_;
  bias_P_ = 0.5 * (bias_P_ + bias_P_.transpose()).eval();
  bias_ = bias_.cwiseMax(-clip).cwiseMin(clip);
}

bool OrientationFilter::gyro_quat_at(int64_t t_ns, Quat* q, Vec3* w) const {
  if (hist_n_ == 0) return false;
  const int cap = opt_.history_size;
  auto at = [&](int k) -> const HistoryEntry& {  // k = 0 newest
    return hist_[static_cast<size_t>((hist_head_ - 1 - k + 2 * cap) % cap)];
  };
  const HistoryEntry& newest = at(0);
  if (t_ns >= newest.t_ns) {
    const double h = std::min(static_cast<double>(t_ns - newest.t_ns) * 1e-9, opt_.max_imu_gap_s);
    *q = (newest.q_gyr * exp_step(newest.w_gyr, h)).normalized();
    *w = newest.w_gyr;
    return true;
  }
  for (int k = 1; k < hist_n_; ++k) {
    const HistoryEntry& older = at(k);
    if (older.t_ns <= t_ns) {
      const HistoryEntry& newer = at(k - 1);
      const double f = static_cast<double>(t_ns - older.t_ns) / static_cast<double>(newer.t_ns - older.t_ns);
      Eigen::Vector4d a = older.q_gyr.coeffs(), b = newer.q_gyr.coeffs();
      if (a.dot(b) < 0) b = -b;
      Eigen::Vector4d c = (1 - f) * a + f * b;  // nlerp: neighbouring samples differ by < 1°
      c.normalize();
      q->coeffs() = c;
      *w = (1 - f) * older.w_gyr + f * newer.w_gyr;
      return true;
    }
  }
  return false;
}

// Heading averaging time. The heading error after averaging the magnetometer for T is
// σ_m²·T_c/T (its error, correlated over T_c, averaged) + (σ_d·T/2)² (the gyro's heading
// drift-rate uncertainty σ_d integrated, on average over the window); the minimum is at
// T = (2 σ_m² T_c / σ_d²)^(1/3). σ_d² = max(vertical-bias variance, observed drift²),
// the observed drift being the mean rate at which the heading correction turns δ (an
// innovation-based adaptive estimate, as in adaptive Kalman filtering: a gyro that
// drifts through scale or axis errors while the head turns fast shows up there).
// 4 s with an unknown bias (0.5 °/s), 12 s at 0.1 °/s, 27 s once rest phases know it to
// 0.03 °/s. [VQF] uses a constant 9 s.
double OrientationFilter::heading_tau_s() const {
  if (!opt_.adaptive_tau_mag) return opt_.tau_mag_s;
  // drift-rate variance: the vertical-bias uncertainty, or the drift the heading
  // correction is observed to compensate (its mean rate), whichever is larger
  const double sb2 = std::max(std::max(var_bv_, sq(drift_rate_)), 1e-16);
  const double t = std::cbrt(2.0 * sq(opt_.mag_heading_noise_deg * kDeg) * opt_.mag_error_correlation_s / sb2);
  return std::clamp(t, opt_.tau_mag_min_s, opt_.tau_mag_max_s);
}

FilterInput OrientationFilter::update_mag(int64_t t_ns, const Vec3& mag) {
  if (!finite3(mag)) return FilterInput::kNonFinite;
  if (have_mag_in_ && t_ns <= t_mag_in_) return FilterInput::kTimeNotIncreasing;
  if (have_mag_in_ && too_far_ahead(t_ns, t_mag_in_)) return FilterInput::kTimeJump;
  if (mag.norm() > opt_.max_mag_ut) return FilterInput::kOutOfRange;
  if (mag.x() == 0 && mag.y() == 0 && mag.z() == 0) return FilterInput::kZeroVector;
  if (!have_imu_) return FilterInput::kNoImuYet;
  const int64_t lat_ns = static_cast<int64_t>(std::llround(latency_s_ * 1e9));
  if (pend_n_ > 0 || std::max(t_ns, t_ns - lat_ns) > t_imu_) {
    // Ahead of the IMU (a magnetometer batch delivered before the IMU batch that covers
    // it): wait for the IMU, so that it is compared with integrated, not extrapolated,
    // orientation. A full queue hands its oldest sample over with extrapolation.
    if (pend_n_ == static_cast<int>(pend_.size())) {
      const PendingMag old = pend_[static_cast<size_t>(pend_head_)];
      pend_head_ = (pend_head_ + 1) % static_cast<int>(pend_.size());
      --pend_n_;
      process_mag(old.t_ns, old.mag);
    }
    pend_[static_cast<size_t>((pend_head_ + pend_n_) % static_cast<int>(pend_.size()))] = {t_ns, mag};
    ++pend_n_;
    have_mag_in_ = true;
    t_mag_in_ = t_ns;
    return FilterInput::kAccepted;
  }
  const FilterInput r = process_mag(t_ns, mag);
  if (r == FilterInput::kAccepted) {
    have_mag_in_ = true;
    t_mag_in_ = t_ns;
  }
  return r;
}

void OrientationFilter::drain_pending_mag() {
  while (pend_n_ > 0) {
    const PendingMag& p = pend_[static_cast<size_t>(pend_head_)];
    const int64_t lat_ns = static_cast<int64_t>(std::llround(latency_s_ * 1e9));
    if (std::max(p.t_ns, p.t_ns - lat_ns) > t_imu_) return;
    const PendingMag x = p;
    pend_head_ = (pend_head_ + 1) % static_cast<int>(pend_.size());
    --pend_n_;
    process_mag(x.t_ns, x.mag);
  }
}

FilterInput OrientationFilter::process_mag(int64_t t_ns, const Vec3& mag) {
  // The orientation when the field was measured (stamp − latency) and at the stamp.
  const int64_t t_meas = t_ns - static_cast<int64_t>(std::llround(latency_s_ * 1e9));
  Quat qg, qg0;
  Vec3 w_meas, w0;
  if (!gyro_quat_at(t_meas, &qg, &w_meas)) return FilterInput::kTooOld;
  if (!gyro_quat_at(t_ns, &qg0, &w0)) return FilterInput::kTooOld;

  double dt = 0;
  if (have_mag_) dt = std::min(static_cast<double>(t_ns - t_mag_) * 1e-9, opt_.max_imu_gap_s);
  have_mag_ = true;
  t_mag_ = t_ns;
  const int64_t dt_ns = static_cast<int64_t>(std::llround(dt * 1e9));

  const Vec3 m6 = q_acc_ * (qg * mag);
  const double norm = m6.norm();
  if (norm < 1e-9) return FilterInput::kAccepted;

  detect_disturbance(m6, norm, dt, dt_ns);
  // --- heading correction: δ follows −azimuth(field in the tilt frame)
  const double innov = wrap_pi(-std::atan2(m6.y(), m6.x()) - delta_);
  last_innov_ = innov;
  const MagGain g = heading_gain(dt);
  delta_ = wrap_pi(delta_ + g.k * innov);
  // the heading drift the gyro shows: the mean rate of the correction (settled filter,
  // trusted field only: a disturbed field's corrections say nothing about the gyro)
  if (g.k > 0 && dt > 0 && !g.init_step && heading_init_ && !mag_dist_)
    drift_rate_ += gc_kdrift_ * (g.k * innov / dt - drift_rate_);
  // --- vertical gyro bias from the heading correction (departure from [VQF], which
  // leaves it to rest phases): the same measurement model as the tilt's, with the
  // heading filter's first-order low-pass. A residual vertical bias β makes the
  // strapdown turn by β·t, and δ then corrects at the rate −β once settled.
  if (opt_.mag_bias_estimation && dt > 0 && !g.init_step) vertical_bias_step(qg, innov, g, dt);
  heading_sigma_step(g, dt);
  // --- latency: regress the zero-lag innovation on the vertical rate (see header).
  // Both are high-passed (mag_latency_highpass_s) so that slowly varying heading
  // errors (the field's non-uniformity along the path, δ still converging) cannot
  // masquerade as a lag; shocks (low accelerometer trust) and disturbed fields are
  // left out. The slope's standard error treats residuals as correlated over
  // mag_error_correlation_s; the estimate is the posterior mean with a prior
  // N(mag_latency_init_s, (max_mag_latency_s/2)²).
  if (opt_.estimate_mag_latency && heading_init_ && dt > 0) latency_step(qg0, w0, mag, norm, dt);
  return FilterInput::kAccepted;
}

// Disturbance detection [VQF]: the field's norm and dip against the learned
// reference, and a new homogeneous field learnt while the head rotates.
void OrientationFilter::detect_disturbance(const Vec3& m6, double norm, double dt, int64_t dt_ns) {
  if (dt > 0) c_mag_cur_.set(opt_.mag_current_tau_s, dt_ns);
  const Eigen::Vector2d nd_raw(norm, -std::asin(std::clamp(m6.z() / norm, -1.0, 1.0)));
  const Eigen::Vector2d nd = dt > 0 ? mag_nd_lp_.step(nd_raw, c_mag_cur_, dt, opt_.mag_current_tau_s) : nd_raw;
  if (dt_ns != gc_mag_dt_ns_) {  // constant time constants: recomputed only when dt changes
    gc_mag_dt_ns_ = dt_ns;
    gc_kref_ = gain_from_tau(dt, opt_.mag_ref_tau_s);
    gc_kdrift_ = gain_from_tau(dt, opt_.mag_drift_window_s);
    gc_khp_ = opt_.mag_latency_highpass_s > 0 ? gain_from_tau(dt, opt_.mag_latency_highpass_s) : 0.0;
    gc_flat_ = std::exp(-dt / opt_.mag_latency_window_s);
  }
  const double k_ref = gc_kref_;
  const double dip_th = opt_.mag_dip_threshold_deg * kDeg;
  if (std::fabs(nd[0] - mag_ref_norm_) < opt_.mag_norm_threshold * mag_ref_norm_ &&
      std::fabs(nd[1] - mag_ref_dip_) < dip_th) {
    mag_undist_t_ += dt;
    if (mag_undist_t_ >= opt_.mag_min_undisturbed_s) {
      mag_dist_ = false;
      mag_ref_norm_ += k_ref * (nd[0] - mag_ref_norm_);
      mag_ref_dip_ += k_ref * (nd[1] - mag_ref_dip_);
    }
  } else {
    mag_undist_t_ = 0;
    mag_dist_ = true;
  }
  // a new homogeneous field: consistent norm and dip while the head rotates
  if (std::fabs(nd[0] - mag_cand_norm_) < opt_.mag_norm_threshold * mag_cand_norm_ &&
      std::fabs(nd[1] - mag_cand_dip_) < dip_th) {
    // Rotation tells a body-fixed disturbance (its world-frame field changes as the head
    // turns) from a field of the place [VQF]. For the very first field, rest or motion
    // without turning also counts when its norm is one the Earth has (the input is
    // calibrated, so a body-fixed offset would be a new magnet, which rotation later
    // reveals as a disturbance).
    const bool first_earthlike = mag_ref_norm_ == 0.0 && nd[0] >= opt_.earth_field_min_ut &&
                                 nd[0] <= opt_.earth_field_max_ut &&
                                 (rest_ ? opt_.mag_first_field_at_rest : opt_.mag_first_field_in_motion);
    if (last_gyr_lp_.norm() >= opt_.mag_new_min_gyro_dps * kDeg || first_earthlike) mag_cand_t_ += dt;
    mag_cand_norm_ += k_ref * (nd[0] - mag_cand_norm_);
    mag_cand_dip_ += k_ref * (nd[1] - mag_cand_dip_);
    if (mag_dist_ && (mag_cand_t_ >= opt_.mag_new_time_s ||
                      (mag_ref_norm_ == 0.0 && mag_cand_t_ >= opt_.mag_new_first_time_s))) {
      mag_ref_norm_ = mag_cand_norm_;
      mag_ref_dip_ = mag_cand_dip_;
      mag_dist_ = false;
      mag_undist_t_ = opt_.mag_min_undisturbed_s;
    }
  } else {
    mag_cand_t_ = 0;
    mag_cand_norm_ = nd[0];
    mag_cand_dip_ = nd[1];
  }

}

// The heading correction's gain for this sample: coasting (0) through a
// disturbance, reduced when reconverging, a running mean at the start [VQF].
OrientationFilter::MagGain OrientationFilter::heading_gain(double dt) {
  MagGain g;
  const double tau_h = heading_tau_s();
  g.k_base = gain_from_tau(dt, tau_h);
  g.k = g.k_base;
  if (mag_dist_) {
    if (mag_reject_t_ <= opt_.mag_max_rejection_s) {
      mag_reject_t_ += dt;
      g.k = 0;
      mag_state_ = MagState::kDisturbedCoasting;
    } else {
      g.k /= opt_.mag_rejection_factor;
      // a field known to be disturbed: its heading error is taken as ~10× an undisturbed
      // one's; the first field, not yet verified (no reference learned), as 2×
      g.r_scale = mag_ref_norm_ == 0.0 ? sq(opt_.mag_rejection_factor) : 100.0;
      mag_state_ = MagState::kReconverging;
    }
  } else {
    mag_reject_t_ = std::max(mag_reject_t_ - opt_.mag_rejection_factor * dt, 0.0);
    mag_state_ = mag_reject_t_ > 0 ? MagState::kReconverging : MagState::kUndisturbed;
  }
  if (k_mag_init_ != 0.0) {
    // the first tau_mag_s: a running mean (gain 1/N) instead of a slow start [VQF]
    if (g.k < k_mag_init_) {
      g.k = k_mag_init_;
      g.init_step = true;
    }
    k_mag_init_ = k_mag_init_ / (k_mag_init_ + 1);
    if (k_mag_init_ * opt_.tau_mag_s < dt) k_mag_init_ = 0.0;
  }
  return g;
}

// The vertical gyro bias from the heading correction: one Kalman step.
void OrientationFilter::vertical_bias_step(const Quat& qg, double innov, const MagGain& g, double dt) {
  const double k = g.k;
  const Vec3 r3 = (q_acc_ * qg).conjugate() * Vec3::UnitZ();  // world up in body
  const double kl = g.k_base;  // the heading filter's own low-pass
  if (!mb_init_) {
    mb_r3_ = r3;
    mb_r3b_ = r3.dot(bias_);
    mb_init_ = true;
  } else {
    mb_r3_ += kl * (r3 - mb_r3_);
    mb_r3b_ += kl * (r3.dot(bias_) - mb_r3b_);
  }
  if (!mag_dist_ && k > 0 && acc_lp_.ready) {
    const double clip = opt_.bias_clip_dps * kDeg;
    const double e = std::clamp(-k * innov / dt + mb_r3b_ - mb_r3_.dot(bias_), -clip, clip);
    const double V = sq(0.1 * kDeg) * dt / opt_.bias_forgetting_time_s;
    const double p = sq(opt_.bias_sigma_mag_dps * kDeg);
    const double W = p * p / V + p;
    const Vec3 PH = bias_P_ * mb_r3_;
    const double S = mb_r3_.dot(PH) + W;
    const Vec3 K = PH / S;
    bias_ += K * e;
    bias_P_ -= K * PH.transpose();
    bias_P_ = 0.5 * (bias_P_ + bias_P_.transpose()).eval();
    bias_ = bias_.cwiseMax(-clip).cwiseMin(clip);
  }
}

void OrientationFilter::heading_sigma_step(const MagGain& g, double dt) {
  const double k = g.k;
  const bool init_step = g.init_step;
  const double r_scale = g.r_scale;
  // σ: Joseph form with the gain used; R of one sample is the correlated noise scaled
  // to the sample interval (an error correlated over T_c counts as T_c/dt samples' worth).
  const double sm = sq(opt_.mag_heading_noise_deg * kDeg) * r_scale;
  const double R = dt > 0 ? sm * std::max(1.0, opt_.mag_error_correlation_s / dt) : sm;
  if (k > 0) {
    P_hh_ = sq(1 - k) * P_hh_ + k * k * (init_step && P_hh_ >= sq(kPi) * 0.99 ? sm : R);
    P_hb_ *= (1 - k);
  }
  if (!heading_init_ && acc_lp_.ready && k > 0) {
    heading_init_t_ += dt;
    if (heading_init_t_ >= 0.5) heading_init_ = true;  // 0.5 s of field after the tilt is known
  }

}

void OrientationFilter::latency_step(const Quat& qg0, const Vec3& w0, const Vec3& mag, double norm, double dt) {
  const Quat q60 = q_acc_ * qg0;
  const Vec3 m0 = q60 * mag;
  const double e0 = wrap_pi(-std::atan2(m0.y(), m0.x()) - delta_);
  // d/dτ of the field's azimuth in the tilt frame as the orientation moves (ṁ = ω × m,
  // both in the tilt frame): the exact first-order effect of a lag, which for a turn
  // about a tilted axis differs from ω_z (the vertical field is rotated into the horizontal).
  const Vec3 mdot = (q60 * w0).cross(m0);
  const double h2 = m0.x() * m0.x() + m0.y() * m0.y();
  // Only where the azimuth is well defined (horizontal part ≥ 15 % of the field, i.e.
  // an apparent inclination below ~81°): near-vertical fields give huge, meaningless
  // α̇ that would dominate the regression.
  const bool defined = h2 >= sq(0.15 * norm);
  const double wz0 = defined ? (m0.x() * mdot.y() - m0.y() * mdot.x()) / h2 : 0.0;
  const double khp = gc_khp_;
  // Only a field that is not known to be disturbed may teach the latency.
  const bool field_ok = mag_state_ != MagState::kDisturbedCoasting && (!mag_dist_ || mag_ref_norm_ == 0.0);
  if (defined) {
    if (!lat_hp_init_) {
      lat_lp_e_ = e0;
      lat_lp_w_ = wz0;
      lat_hp_init_ = true;
    }
    lat_lp_e_ += khp * wrap_pi(e0 - lat_lp_e_);
    lat_lp_w_ += khp * (wz0 - lat_lp_w_);
    const double x = wz0 - lat_lp_w_, y = wrap_pi(e0 - lat_lp_e_);
    if (field_ok && trust_ >= 0.5) {
      // Huber weight against the current fit (outliers: a local disturbance within the
      // norm threshold, a shock): full weight within 3σ of the residual
      const double sr = std::sqrt(std::max(lat_resid_, sq(opt_.mag_heading_noise_deg * kDeg) * 0.01));
      const double r = std::fabs(y + latency_s_ * x);
      const double u = (opt_.mag_latency_huber && r > 3 * sr) ? 3 * sr / r : 1.0;
      const double wdt = dt * u;
      const double f = gc_flat_;
      lr_w_ = f * lr_w_ + wdt;
      lr_x_ = f * lr_x_ + wdt * x;
      lr_y_ = f * lr_y_ + wdt * y;
      lr_xx_ = f * lr_xx_ + wdt * x * x;
      lr_xy_ = f * lr_xy_ + wdt * x * y;
      lr_yy_ = f * lr_yy_ + wdt * y * y;
      const double mx = lr_x_ / lr_w_, my = lr_y_ / lr_w_;
      const double sxx = lr_xx_ - lr_w_ * mx * mx, sxy = lr_xy_ - lr_w_ * mx * my, syy = lr_yy_ - lr_w_ * my * my;
      if (sxx > 0) {
        const double slope = sxy / sxx;
        lat_resid_ = std::max(syy - slope * sxy, 0.0) / lr_w_;  // rad²
        // Σ (x − x̄)² over independent stretches: the time sum / correlation time
        const double info = sxx / std::max(opt_.mag_error_correlation_s, dt);
        const double var_meas = lat_resid_ / std::max(info, 1e-30) + 1e-12;
        const double var0 = sq(0.5 * opt_.max_mag_latency_s);
        const double L = (-slope / var_meas + opt_.mag_latency_init_s / var0) / (1 / var_meas + 1 / var0);
        latency_s_ = std::clamp(L, -opt_.max_mag_latency_s, opt_.max_mag_latency_s);
      }
    }
  }
}

}  // namespace earmag::domain
