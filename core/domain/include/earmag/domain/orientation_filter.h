// earmag::domain::OrientationFilter — a 9D orientation filter (gyro +
// accelerometer + calibrated magnetometer) for one earbud.
//
// WHY IT EXISTS
//   A per-sample tilt-compensated compass turns every error of a single sample
//   (a tilt error times tan(inclination), a spatially non-uniform field, the
//   magnetometer's latency while the head turns) into heading error, and its
//   gravity estimate is pulled by any acceleration (walking, tapping, a tram's
//   vibration). This filter integrates the gyro and uses the accelerometer and
//   the magnetometer only as slow, gated references, the way the best open
//   filters do, so that applications get a heading that is smooth, accurate,
//   honest about its uncertainty and robust to magnetic disturbances
//   (issue 11). It depends on Eigen only; no I/O, no allocation after
//   construction, no exceptions.
//
// HOW TO USE IT
//   earmag::domain::OrientationFilter f;                   // default options
//   // for every IMU sample, in time order:
//   f.update_imu(t_ns, gyro_radps, accel_mps2);
//   // for every magnetometer sample, in time order (its own clock and rate;
//   // it may be up to ~history_size IMU samples older than the newest IMU):
//   f.update_mag(t_ns, mag_ut_calibrated);
//   if (f.heading_initialized()) use(f.heading_deg(), f.heading_sigma_deg());
//   Every update returns a FilterInput: kAccepted, or why the sample was
//   rejected (NaN/inf, time not increasing, out of sensor range, …). A rejected
//   sample leaves the state exactly as it was.
//
// UNITS AND FRAMES (docs/conventions.md)
//   t_ns               int64 ns since the UNIX epoch (any monotonic epoch works;
//                      IMU and magnetometer must share it). Per stream strictly
//                      increasing.
//   gyro_radps         rad/s, body frame (FLU for an earbud), right-handed.
//   accel_mps2         specific force, m/s², body frame: (0, 0, +9.81) at rest, level.
//   mag_ut_calibrated  µT, body frame, already calibrated (hard/soft iron removed).
//   orientation()      unit quaternion rotating body vectors into the world frame
//                      x = magnetic north, y = west, z = up.
//   heading_deg()      azimuth of the body x axis projected on the horizontal plane,
//                      degrees clockwise from magnetic north, [0, 360).
//   *_sigma_deg()      1σ, degrees.
//   gyro_bias_radps()  rad/s, body frame; subtracted from the gyro before integration.
//   mag_latency_s()    seconds by which the magnetometer's stamps are late: a sample
//                      stamped t measured the field at t − mag_latency_s().
//
// METHOD (own implementation; the ideas and where they come from)
//   [VQF] D. Laidig, T. Seel, "VQF: Highly accurate IMU orientation estimation with
//         bias estimation and magnetic disturbance rejection", Information Fusion 91,
//         2023, arXiv:2203.17024 (and the reference implementation
//         github.com/dlaidig/vqf, read, not copied). Taken from it:
//         - the factorisation q = Rz(δ) ⊗ q_tilt ⊗ q_gyro: strapdown integration into
//           an almost-inertial frame, a tilt correction, and a heading offset δ;
//         - low-pass filtering the accelerometer *in the inertial frame* (second-order,
//           time constant tau_acc_s), so that accelerations, whose inertial-frame mean is
//           ~0 (velocity stays bounded), cancel and only gravity remains;
//         - heading-only magnetometer correction: the field is rotated into the tilt-
//           corrected frame and only its horizontal azimuth is used;
//         - gyro-bias Kalman filter fed at rest (low-passed gyro) and in motion (the tilt
//           correction rate, with the low-passed rotation matrix as measurement model);
//           choosing each measurement variance W so that the steady-state bias variance
//           equals a stated 1σ (W = p²/V + p);
//         - magnetic-disturbance detection from the field's norm and dip against learned
//           references, bounded rejection time, acceptance of a new homogeneous field.
//   Departures from VQF (and why):
//         - independent, irregular timestamps for IMU and magnetometer: all filters are
//           written in continuous time (a second-order low-pass in state-space form,
//           discretised exactly for each dt) instead of fixed-rate biquads, so the same
//           options work at 100 Hz IMU + 80 Hz magnetometer with batches and at 285.7 Hz;
//           magnetometer samples ahead of the newest IMU sample wait (up to 64) for it;
//         - magnetometer latency: a short history of the strapdown orientation lets a
//           magnetometer sample be compared with the orientation when it was measured
//           (stamp − latency). The latency is estimated online: the zero-lag heading
//           innovation is regressed on the rate at which the field's azimuth moves in
//           the tilt frame (α̇ from ṁ = ω × m; for a lag L the innovation is +α̇·L plus
//           slowly varying field errors, removed by a 2 s high-pass), over an exponential
//           30 s window, as a posterior mean with a prior N(0, 25 ms) so that weakly
//           excited windows stay near 0, clamped to ±max_mag_latency_s; samples with an
//           ill-defined azimuth (near-vertical field) are skipped, outliers beyond 3σ of
//           the fit down-weighted (Huber). Minimising the
//           innovation variance over the lag is the same estimate to first order. VQF
//           assumes synchronous samples; BROAD's magnetometer lags its IMU by ~10–15 ms;
//         - adaptive heading time constant: instead of a fixed 9 s, the averaging time
//           T = (2 σ_m² T_c / σ_d²)^(1/3) that minimises the heading error of a first-order
//           filter fed a magnetometer heading with error σ_m correlated over T_c, with a
//           gyro whose heading drift rate is uncertain by σ_d. σ_d² = max(the bias
//           filter's vertical variance, the observed drift²), the observed drift being the
//           mean heading-correction rate over 20 s (an innovation-based adaptive estimate,
//           cf. [Mehra]). Clamped to [3, 30] s: ~27 s once rest phases know the bias,
//           shorter while the bias is unknown or the gyro is seen to drift;
//         - the very first field may also be accepted at rest or while the head moves
//           without turning (norm within the Earth's 22–67 µT), not only while rotating:
//           the input is calibrated, and an earbud user often starts still or walks
//           straight on; VQF runs at half gain until the head has turned;
//         - the motion bias updates run to the rest updates' steady state (0.03 °/s, VQF
//           0.1 °/s): a consumer gyro's turn-on bias is otherwise left to tilt the inertial
//           low-pass (see bias_sigma_motion_dps for the figures); an optional update of the
//           vertical bias from the heading correction (mag_bias_estimation, off by default);
//         - a tilt trust that falls when |specific force| departs from gravity more than
//           rotation explains: the inertial low-pass then averages longer (every sample
//           still enters, so it stays unbiased; dropping samples would not). The averaging
//           time follows the accelerometer-noise / gyro-drift balance (∝ rms(|f| − g), ÷ the
//           scale-error drift of fast turns); see OrientationFilterOptions::accel_dynamic_mps2;
//         - heading and tilt 1σ propagated with the gain actually used (Joseph form of a
//           scalar Kalman filter with a suboptimal gain), augmented with the bias
//           uncertainty, so the σ grows linearly while coasting on the gyro; the gravity
//           reference's variance scales with the measured specific-force disturbance;
//         - an IMU gap longer than restart_gap_s restarts tilt and heading (the rotation in
//           it is unknown), and restart_heading() relearns the field after a calibration change
//           (relearn_field() the field only, keeping a heading the gyro carried);
//         - input validation with rejection reasons; the motion bias update waits for the
//           tilt low-pass to initialise (VQF clips the first, large, correction instead).
//   [Mehra] R. K. Mehra, "On the identification of variances and adaptive Kalman
//         filtering", IEEE TAC 15(2), 1970: adapting a filter's noise levels from its own
//         innovations.
//   [Mahony] R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on
//         the special orthogonal group", IEEE TAC 53(5), 2008: the complementary-filter
//         view (gyro high-pass, references low-pass, bias from the correction rate).
//
// COST: ~0.35 µs per IMU sample, ~0.31 µs per magnetometer sample (-O2, one core of the
// project's AMD EPYC build machine; core/domain/tools/broad_filter_eval.cpp --bench).
//
// ACCURACY: core/domain/README.md (BROAD trials, against VQF).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <vector>

namespace earmag::domain {

// Why an input sample was or was not used.
enum class FilterInput {
  kAccepted = 0,
  kNonFinite,          // a NaN or ±inf in the sample
  kTimeNotIncreasing,  // t_ns not greater than the previous sample of the same stream
  kOutOfRange,         // beyond any MEMS sensor's full scale (see OrientationFilterOptions)
  kZeroVector,         // all three axes exactly 0 (a sensor that reports nothing)
  kTooOld,             // magnetometer sample older than the IMU history kept
  kNoImuYet,           // magnetometer sample before the first IMU sample
  kTimeJump,           // further ahead of the previous sample than max_time_jump_s (a bogus stamp)
};
const char* to_string(FilterInput r);

// What the magnetometer correction is doing.
enum class MagState {
  kUndisturbed = 0,     // field matches the learned norm and dip: heading corrected
  kDisturbedCoasting,   // field departs from them: heading coasts on the gyro (bounded time)
  kReconverging,        // after a disturbance, a new field or at start: reduced or catching-up gain
};
const char* to_string(MagState s);

struct OrientationFilterOptions {
  // --- tilt (accelerometer) ---
  // Time constant of the inertial-frame low-pass of the specific force. Head and body
  // accelerations last well under a second (their inertial mean is 0 over a few s),
  // while a MEMS gyro (bias after estimation ≲0.1 °/s) drifts < 0.3° in 3 s [VQF].
  double tau_acc_s = 3.0;
  // |specific force| − g that is still "quiet": ~0.2 g. Quiet head motion and slow
  // walking stay below it (≈0.5–1.5 m/s² RMS), shocks and vehicle vibration exceed it.
  // Above it the trust falls (see imu_step: the averaging time that balances accelerometer
  // noise against gyro drift) and the inertial-frame low-pass runs with tau_acc_s / trust
  // (more averaging, still unbiased).
  double accel_dynamic_mps2 = 2.0;
  // The residual gyro bias (°/s) against which the scale error's drift is weighed: below
  // |ω| = trust_bias_ref_dps / gyro_scale_error (20 °/s) the gyro drifts at the bias
  // rate, above it ∝ |ω|.
  double trust_bias_ref_dps = 0.1;
  // Lowest trust: the low-pass never averages longer than tau_acc_s / 0.1 = 30 s, so a
  // residual gyro bias of 0.05 °/s cannot tilt it by more than ~1.5°.
  double accel_min_trust = 0.1;
  // Standard gravity; local g varies by ±0.03 m/s², far below accel_dynamic_mps2.
  double gravity_mps2 = 9.80665;

  // --- heading (magnetometer) ---
  // Time constant of the heading correction [VQF] when adaptive_tau_mag is false: long
  // enough to average the spatially non-uniform indoor field (errors of a few degrees
  // over ~0.5 m), short enough that a residual vertical bias of 0.05 °/s lags < 0.5°.
  // Always: the length of the initial running-mean phase of the heading.
  double tau_mag_s = 9.0;
  // Adaptive heading averaging time (a departure from [VQF]): the time that balances the
  // magnetometer heading error (mag_heading_noise_deg, correlated over
  // mag_error_correlation_s) against the gyro's heading drift (vertical-bias uncertainty,
  // or the drift the correction is seen to remove), (2 σ_m² T_c / σ_d²)^(1/3), clamped to
  // [tau_mag_min_s, tau_mag_max_s]. When false, tau_mag_s is used throughout.
  bool adaptive_tau_mag = true;
  double tau_mag_min_s = 3.0;   // a few head turns
  double tau_mag_max_s = 30.0;  // the reference learns for 20 s (mag_ref_tau_s): keep within 1.5×
  // Window of the observed-drift estimate (mean correction rate): long against the field
  // error's correlation (1 s) so field noise stays below ~0.05 °/s in it.
  double mag_drift_window_s = 20.0;
  // Magnetic disturbance detection [VQF]: the low-pass of the current norm and dip
  // (50 ms: a few samples at 80–300 Hz, removes sensor noise, keeps head turns).
  double mag_current_tau_s = 0.05;
  // Time constant with which the undisturbed norm/dip references follow slow changes
  // (temperature, moving through a building): 20 s.
  double mag_ref_tau_s = 20.0;
  // Relative norm deviation and absolute dip deviation counted as disturbance. Earth's
  // field varies < 1 % and < 1° over a room; a calibration residual of ~1 µT on 45 µT
  // plus tilt error keeps an undisturbed field within 10 % / 10°.
  double mag_norm_threshold = 0.1;
  double mag_dip_threshold_deg = 10.0;
  // A new field (after a disturbance) is accepted when it stayed consistent for this
  // long while the head rotated (≥ mag_new_min_gyro_dps): a local disturbance changes
  // norm/dip as the head turns, a homogeneous new field does not.
  double mag_new_time_s = 20.0;
  double mag_new_first_time_s = 5.0;  // the same for the very first field
  // The Earth's field strength anywhere (WMM: ~22 µT over South America to ~67 µT near the
  // magnetic poles): the very first field may also be accepted at rest within this range
  // (a departure from [VQF], which waits for rotation: an earbud user often sits still).
  bool mag_first_field_at_rest = true;
  // ...and also while the head moves without turning much (a further departure): a
  // listener who walks straight on keeps |ω| below mag_new_min_gyro_dps for minutes,
  // and every new calibration (restart_heading) forgets the field, so VQF's rule left
  // the heading at half gain behind a 0.5 °/s vertical bias for most of a walk (sim
  // wild-outdoor seed 9: 60 % of samples "reconverging", fused error 7–9° behind a
  // compass that was within 3°). The input is calibrated, so an Earth-like norm held
  // for mag_new_first_time_s is the same evidence as at rest; a body-fixed magnet is
  // still revealed as a disturbance once the head turns.
  bool mag_first_field_in_motion = true;
  double earth_field_min_ut = 22.0;
  double earth_field_max_ut = 67.0;
  double mag_new_min_gyro_dps = 20.0;
  // Undisturbed time before the reference is trusted again (10× the current low-pass).
  double mag_min_undisturbed_s = 0.5;
  // Longest coasting on the gyro: with a bias known to ~0.05 °/s, 60 s cost ~3°.
  double mag_max_rejection_s = 60.0;
  // After that, or while re-converging, the heading gain is divided by this factor.
  double mag_rejection_factor = 2.0;
  // 1σ of one magnetometer heading measurement (noise ~0.3 µT on a ~15 µT horizontal
  // field, tilt error × tan(inclination), room non-uniformity) and the time over which
  // its error stays correlated (head moving through the non-uniform field). Used for
  // the reported σ, the adaptive heading time constant and the latency estimate's
  // standard error.
  double mag_heading_noise_deg = 3.0;
  double mag_error_correlation_s = 1.0;

  // --- magnetometer–IMU latency ---
  double mag_latency_init_s = 0.0;     // start value and prior mean (prior 1σ: max/2)
  double max_mag_latency_s = 0.05;     // estimate clamped to ±this (ODR filters: ≲ 2 samples)
  // Regression window (exponential): several head turns.
  double mag_latency_window_s = 30.0;
  // High-pass of innovation and azimuth rate before the regression: head turns last
  // 0.3–2 s; heading errors that vary more slowly (field non-uniformity along the path)
  // are removed.
  double mag_latency_highpass_s = 2.0;
  bool estimate_mag_latency = true;
  bool mag_latency_huber = true;  // down-weight regression outliers beyond 3σ of the fit

  // --- gyro bias [VQF] ---
  double bias_sigma_init_dps = 0.5;     // initial 1σ (MEMS turn-on bias after factory trim)
  double bias_forgetting_time_s = 100.0;  // bias random walk: variance grows by (0.1 °/s)² in this time
  double bias_clip_dps = 2.0;           // |bias| and per-step disagreement bound (consumer MEMS ZRO spec)
  // Steady-state 1σ from motion (tilt) updates: the rest updates' 0.03 °/s (a departure from
  // [VQF]'s 0.1). The tilt correction's rate is a noisy but unbiased view of the bias; 0.1 °/s
  // stops averaging it early, and a consumer gyro's turn-on bias (~0.5 °/s) then leaves a
  // residual that tilts the inertial low-pass by ~0.3° (0.7° of heading at 67° inclination).
  // Measured on every BROAD trial (02/10/14/24/30/32: 1.08→1.07, 1.64→1.47, 0.59→0.47,
  // 1.20→1.20, 2.25→2.10, 1.93→1.20°) and on the simulator (wild-indoor 1200 s seed 1 oracle,
  // fused 0.90→0.49°); the bias random walk (bias_forgetting_time_s) still lets it follow
  // temperature drift.
  double bias_sigma_motion_dps = 0.03;
  double bias_vertical_forgetting = 1e-4;  // vertical part is unobservable from tilt: 10⁴× weaker
  double bias_sigma_rest_dps = 0.03;    // steady-state 1σ from rest updates
  // Vertical bias from the magnetometer heading correction (undisturbed field only).
  // The same rate-through-a-slow-correction observation as the tilt's, but the heading
  // reference (a non-uniform indoor field, ~3°) is ~3× noisier than the gravity
  // reference (low-passed, ~1°), so its steady-state 1σ is 3× [VQF]'s motion value (0.1 °/s).
  // Off by default since the motion updates run at 0.03 °/s: a head's nods already make
  // the vertical bias observable through the tilt, and the magnetometer's update then only
  // adds heading noise (synthetic 0.4 °/s vertical bias without rest: 0.53° heading RMS
  // without it, 0.61° with; BROAD unchanged to 0.002°).
  bool mag_bias_estimation = false;
  double bias_sigma_mag_dps = 0.3;
  // Rest detection: low-pass 0.5 s; gyro within 2 °/s and acc within 0.5 m/s² of that
  // low-pass (MEMS noise is ~0.1 °/s and ~0.02 m/s² RMS) for 1.5 s.
  double rest_min_s = 1.5;
  double rest_filter_tau_s = 0.5;
  double rest_gyro_threshold_dps = 2.0;
  double rest_accel_threshold_mps2 = 0.5;

  // --- noise for the reported σ ---
  double gyro_noise_dps_rthz = 0.01;    // angle random walk (MEMS: 0.005–0.015 °/s/√Hz)
  double gyro_scale_error = 0.005;      // scale-factor error after factory trim (0.5 %)
  double tilt_noise_deg = 1.0;          // 1σ of the low-passed gravity direction...
  double tilt_error_correlation_s = 1.0;  // ...correlated over this time

  // --- inputs ---
  double max_imu_gap_s = 0.1;           // longer gaps are integrated as this long (σ grows)
  // A gap this long (an earbud back from its case, a dropped link): how far the head
  // turned meanwhile is unknown, so tilt and heading start again from the next samples
  // (gyro bias and magnetometer latency are kept: they belong to the sensor).
  double restart_gap_s = 1.0;
  // A stamp this far ahead of the previous sample of its stream is not a gap but a bogus
  // stamp: taking it would leave every later sample "not increasing".
  double max_time_jump_s = 86400.0;
  double max_gyro_radps = 70.0;         // > 4000 °/s: beyond any MEMS full scale
  double max_accel_mps2 = 1000.0;       // > 100 g
  double max_mag_ut = 5000.0;           // > 5 mT: beyond magnetometer full scales
  int history_size = 256;               // IMU samples kept (≥ 0.9 s at 285 Hz, 2.5 s at 100 Hz)
};

class OrientationFilter {
 public:
  using Vec3 = Eigen::Vector3d;
  using Quat = Eigen::Quaterniond;

  explicit OrientationFilter(const OrientationFilterOptions& options = OrientationFilterOptions());

  // One IMU sample (gyro and accelerometer measured together at t_ns).
  FilterInput update_imu(int64_t t_ns, const Vec3& gyro_radps, const Vec3& accel_mps2);
  // One calibrated magnetometer sample, stamped t_ns on the IMU's clock.
  FilterInput update_mag(int64_t t_ns, const Vec3& mag_ut_calibrated);

  // Body -> world (north, west, up) at the newest IMU sample.
  Quat orientation() const;
  // Tilt only (heading arbitrary but continuous): body -> a level frame.
  Quat orientation_6d() const;
  double heading_deg() const;        // [0, 360), clockwise from magnetic north
  // The orientation at t_ns: the strapdown orientation of the IMU history at t (interpolated;
  // past the newest IMU sample extrapolated with its rate, for at most max_imu_gap_s) with
  // the current tilt and heading corrections. A heading stage asks for the time of each
  // magnetometer sample, which may lie between or just beyond IMU samples. False when t_ns
  // is older than the history or no IMU sample came yet.
  bool orientation_at(int64_t t_ns, Quat* q) const;
  bool orientation_6d_at(int64_t t_ns, Quat* q) const;  // tilt only, like orientation_6d()
  // A tilt-only orientation (from orientation_6d_at) with the current heading correction:
  // orientation_at without a second history lookup.
  Quat with_heading(const Quat& q6) const;
  // The heading correction (rad) a calibrated field seen in the tilt-only frame q6 asks for:
  // the magnetometer's own heading is heading_of(Rz(it) q6). 0 for a field without a
  // horizontal part.
  static double field_heading_offset_rad(const Quat& q6, const Vec3& mag);
  // Azimuth of the body x axis of a body -> world quaternion, degrees in [0, 360).
  static double heading_of(const Quat& q);
  // Forgets the learned field and the heading, keeps tilt, gyro bias and the latency
  // estimate: for a magnetometer calibration that changed, whose corrected field must be
  // learned anew rather than taken for a disturbance and coasted through. Magnetometer
  // samples waiting for the IMU (calibrated the old way) are dropped.
  void restart_heading();
  // Forgets the learned field only (norm, dip, a candidate new field) and keeps the
  // heading, its σ, tilt, gyro bias and latency: for a corrected field that may have
  // stepped while the heading did not, e.g. an interference model applied while the gyro
  // carried the heading. The field is learned anew as a first field (mag_new_first_time_s);
  // meanwhile the heading is corrected at the reduced re-converging gain. Magnetometer
  // samples waiting for the IMU (corrected the old way) are dropped.
  void relearn_field();
  // The latest magnetometer sample departed from the learned norm or dip (or no field is
  // learned yet): while true the heading coasts on the gyro (mag_state()).
  bool mag_disturbed() const { return mag_dist_; }
  double heading_sigma_deg() const;  // 1σ
  double tilt_sigma_deg() const;     // 1σ of the gravity direction (per axis)
  Vec3 gyro_bias_radps() const { return bias_; }
  double gyro_bias_sigma_dps() const;  // largest axis
  MagState mag_state() const { return mag_state_; }
  double mag_latency_s() const { return latency_s_; }
  double heading_time_constant_s() const { return heading_tau_s(); }
  // Last magnetometer heading innovation (measured minus predicted azimuth), degrees.
  double last_heading_innovation_deg() const { return last_innov_ * 57.29577951308232; }
  bool tilt_initialized() const { return acc_lp_.ready; }
  bool heading_initialized() const { return heading_init_; }
  bool at_rest() const { return rest_; }
  double accel_trust() const { return trust_; }
  // Learned undisturbed field (0 before the first acceptance): µT and degrees.
  double mag_ref_norm_ut() const { return mag_ref_norm_; }
  double mag_ref_dip_deg() const;
  int64_t last_imu_ns() const { return t_imu_; }
  const OrientationFilterOptions& options() const { return opt_; }

  void reset();

 private:
  // Second-order Butterworth low-pass in state space, exact for each dt.
  struct Lp2Coeffs {
    double p11 = 1, p12 = 0, p21 = 0, p22 = 1, g1 = 0, g2 = 0;
    int64_t dt_ns = -1;
    double tau = -1;
    void set(double tau_s, int64_t dt_ns);
  };
  template <int N>
  struct Lp2 {
    Eigen::Matrix<double, N, 1> y, v, sum;
    double t = 0;
    int n = 0;
    bool ready = false;
    void clear() { y.setZero(); v.setZero(); sum.setZero(); t = 0; n = 0; ready = false; }
    const Eigen::Matrix<double, N, 1>& step(const Eigen::Matrix<double, N, 1>& x, const Lp2Coeffs& c,
                                            double dt_s, double tau_s);
  };
  struct HistoryEntry {
    int64_t t_ns;
    Quat q_gyr;
    Vec3 w_gyr;  // bias-corrected rate, body frame, used for extrapolation
  };

  void imu_step(double dt, const Vec3& gyr, const Vec3& acc);
  // imu_step's steps.
  struct TiltStep {
    Vec3 corr_rate = Vec3::Zero();  // rotation rate of the tilt correction, tilt frame (rad/s)
    double k_tilt = 0;              // its gain (0: no correction)
    bool was_ready = false;         // the low-pass had initialised before this sample
  };
  void detect_rest(double dt, int64_t dt_ns, const Vec3& gyr, const Vec3& acc);
  double accelerometer_trust(double dt, int64_t dt_ns, const Vec3& acc, const Vec3& w, bool first);
  TiltStep tilt_step(double dt, int64_t dt_ns, const Vec3& acc, double tau_acc);
  void propagate_uncertainty(double dt, const Vec3& w, const Eigen::Matrix3d& R6, const TiltStep& t);
  void remember_gyro(const Vec3& w);
  void bias_step(double dt, const Quat& q6, const Vec3& corr_rate, double weight);
  bool gyro_quat_at(int64_t t_ns, Quat* q, Vec3* w) const;
  FilterInput process_mag(int64_t t_ns, const Vec3& mag);
  // process_mag's steps.
  struct MagGain {
    double k_base = 0;       // the heading filter's gain from its time constant
    double k = 0;            // the gain used: 0 while coasting, reduced while reconverging
    double r_scale = 1.0;    // how much less a disturbed field's heading is worth
    bool init_step = false;  // the running mean of the first tau_mag_s
  };
  void detect_disturbance(const Vec3& m6, double norm, double dt, int64_t dt_ns);
  MagGain heading_gain(double dt);
  void vertical_bias_step(const Quat& qg, double innov, const MagGain& g, double dt);
  void heading_sigma_step(const MagGain& g, double dt);
  void latency_step(const Quat& qg0, const Vec3& w0, const Vec3& mag, double norm, double dt);
  void drain_pending_mag();
  void forget_field_reference();  // the learned field and its candidate
  void forget_field();  // the learned field, its candidate, the heading's initialisation
  bool too_far_ahead(int64_t t_ns, int64_t previous_ns) const;
  double heading_tau_s() const;

  OrientationFilterOptions opt_;
  // orientation: q = Rz(delta_) * q_acc_ * q_gyr_
  Quat q_gyr_, q_acc_;
  double delta_ = 0;
  Vec3 bias_;
  Eigen::Matrix3d bias_P_;
  // time
  int64_t t_imu_ = 0, t_mag_ = 0;
  bool have_imu_ = false, have_mag_ = false;
  // filters
  Lp2Coeffs c_acc_, c_rest_, c_mag_cur_;
  Lp2<3> acc_lp_, rest_gyr_lp_, rest_acc_lp_;
  Lp2<9> r_lp_;
  Lp2<2> rb_lp_;
  Lp2<2> mag_nd_lp_;
  double dyn_ms_ = 0;  // low-passed (|a| − g)², m²/s⁴
  double rot_ms_ = 0;  // low-passed |ω|², rad²/s²
  double var_bv_ = 0;  // variance of the bias along the vertical, (rad/s)²
  double drift_rate_ = 0;  // mean heading-correction rate, rad/s
  // gains of the constant time constants, for the last dt seen
  int64_t gc_imu_dt_ns_ = -1, gc_mag_dt_ns_ = -1;
  double gc_kd_ = 0, gc_kref_ = 0, gc_kdrift_ = 0, gc_khp_ = 0, gc_flat_ = 1;
  double trust_ = 1;
  double rest_t_ = 0;
  bool rest_ = false;
  Vec3 last_gyr_lp_;
  // magnetometer
  double mag_ref_norm_ = 0, mag_ref_dip_ = 0;
  double mag_cand_norm_ = -1, mag_cand_dip_ = 0, mag_cand_t_ = 0;
  double mag_undist_t_ = 0, mag_reject_t_ = 0;
  bool mag_dist_ = true;
  MagState mag_state_ = MagState::kReconverging;
  double last_innov_ = 0;
  double k_mag_init_ = 1;
  bool heading_init_ = false;
  double heading_init_t_ = 0;
  // latency regression (exponentially weighted sums)
  double latency_s_ = 0;
  double lr_w_ = 0, lr_x_ = 0, lr_y_ = 0, lr_xx_ = 0, lr_xy_ = 0, lr_yy_ = 0;
  bool lat_hp_init_ = false;
  // vertical bias from the heading correction: low-passed world-up in body and its · bias
  bool mb_init_ = false;
  Vec3 mb_r3_ = Vec3::Zero();
  double mb_r3b_ = 0;
  double lat_lp_e_ = 0, lat_lp_w_ = 0, lat_resid_ = 0;
  // uncertainty: heading (rad²), heading–vertical-bias, tilt (rad²), tilt–horizontal-bias
  double P_hh_ = 0, P_hb_ = 0, P_tt_ = 0, P_tb_ = 0;
  // IMU history ring buffer
  std::vector<HistoryEntry> hist_;  // ring, allocated once (history_size)
  int hist_n_ = 0, hist_head_ = 0;
  // magnetometer samples ahead of the newest IMU sample, waiting for it (ring of 64)
  struct PendingMag {
    int64_t t_ns;
    Vec3 mag;
  };
  std::vector<PendingMag> pend_;
  int pend_n_ = 0, pend_head_ = 0;
  bool have_mag_in_ = false;
  int64_t t_mag_in_ = 0;  // newest accepted magnetometer stamp (queued or processed)
};

}  // namespace earmag::domain
