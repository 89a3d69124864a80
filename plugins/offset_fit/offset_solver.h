// offset_fit's solver: robust, tilt-aware nonlinear least squares (Ceres) for
// the hard-iron offsets, optionally the scale ratio R, and the bud's facing
// offset, from phone-heading references.
//
// The model. Reference k gives the raw mean field r_k (body frame), the up
// direction u_k (from the mean specific force) and the phone heading p_k.
// The calibration under test, m_k = diag(1, R, 1)(r_k − o) (paper eq. 1),
// gives the bud's tilt-compensated heading ψ_k = atan2(m_k·l_k, m_k·f_k) with
// the level frame (f_k, l_k) of u_k — the heading stage's formula, so what
// the fit minimises is exactly the error the heading stage will show.
//
// Why a facing offset. The phone points where the user faces (the head), not
// where the bud's x axis points: each bud sits in the ear with a mounting yaw
// of a few degrees (the simulator draws ±5°). A reference therefore says
// ψ_k ≈ p_k + φ, φ the bud-minus-facing heading, constant per bud. A fitter
// that forces φ = 0 (the paper's assumption) bends the offsets to rotate every
// calibrated heading by φ — it cannot (a rotation is not an offset), so the
// result is a heading error that varies with heading, up to about φ. Here φ
// is a nuisance parameter: each heading residual is
//     e_k = wrap(ψ_k − φ − p_k)     (with δ = −φ, phone minus bud: ψ_k + δ − p_k),
// and φ is published only as Calibration.facing_offset_deg. It is NOT folded
// into the offsets or R, and the heading stage's heading_deg stays the bud's
// own magnetic heading atan2 of the calibrated field: the bud's true heading
// does differ from the phone's by φ, and "correcting" it would make it wrong
// by φ. (Facing direction = heading_deg − facing_offset_deg, for whoever
// wants where the user looks.)
//
// Observability. φ is a constant heading error; an offset error is a
// once-per-revolution heading error (∝ sin/cos of the heading); an R error a
// twice-per-revolution one (∝ sin 2ψ). Over a narrow arc of headings these
// look alike. Fixing φ at 0 there would not remove the ambiguity, only hide
// it: the offsets would silently absorb the true φ. So φ is estimated with a
// Gaussian prior (the spread of mounting yaws): over a narrow arc it stays
// near its prior and the offsets' predicted σ grows to show what φ's
// uncertainty does to them; over a wide arc the references decide. R is only
// estimated when the references span enough heading, and the z offset only
// when it changes some heading — when the references' gravity directions
// differ (for one tilt, moving o along up changes no heading) or the
// field-magnitude residual pins the sphere's centre. The caller decides what
// to estimate; this solver reports the predicted σ of every free parameter
// and the condition number of the column-normalised Jacobian so the caller
// can check the decision held.
//
// Robustness. Heading residuals go through a Huber or Cauchy loss (scale in
// degrees): one bad reference (a landscape phone or a magnetic anomaly the
// data checks let through) is down-weighted instead of bending the fit.
// Optional field-magnitude residuals w·(|m_k| − F) (w in deg/µT, F the
// expected field) use the same loss.
//
// Start point. The atan2 residual is far from linear, so the solve starts
// from the paper's eq. (2) solved linearly (fit_common/linear_heading_fit.h),
// once per candidate φ on a 1° grid when φ is estimated, keeping the start
// with the smallest robust heading cost. With the magnitude residual, z
// starts on the root of |m| = F whose vertical component has WMM's sign (the
// other root, the field pointing up through the bud, fits the headings of
// references at one tilt almost as well).
//
// Limits. "Bud heading = facing heading + φ" is exact for a level head; a
// bud mounted with roll and pitch as well as yaw sees φ change with the
// head's tilt (±0.6° at ±10° of head tilt for a 10° roll), which the fit
// takes as reference noise. References are taken while the user looks at
// the phone, so their tilts vary little.
#pragma once

#include "fit_reference.h"
#include "earmag/domain/heading_math.h"

#include <Eigen/Core>

#include <limits>
#include <string>
#include <vector>

namespace earmag::offset_fit {

enum class RobustLoss { kNone, kHuber, kCauchy };

struct SolveOptions {
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale_deg = 3.0;            // residuals beyond this count less than quadratically
  bool estimate_z = false;                // else o.z stays at prior_offset_ut.z()
  bool estimate_scale_ratio = false;      // else R stays at prior_scale_ratio
  bool estimate_facing_offset = false;    // else φ stays at prior_facing_offset_deg
  double max_facing_offset_deg = 10.0;    // bound on |φ|
  // > 0: an estimated φ also gets the prior N(prior_facing_offset_deg, σ²)
  // (how buds sit in ears), so it is always defined and its ambiguity with
  // the offsets shows in their σ instead of being hidden by fixing φ.
  double facing_offset_prior_sigma_deg = 0.0;
  double min_scale_ratio = 0.8;
  double max_scale_ratio = 1.25;
  Eigen::Vector3d prior_offset_ut = Eigen::Vector3d::Zero();
  double prior_scale_ratio = 1.0;
  double prior_facing_offset_deg = 0.0;
  double expected_field_ut = 0;           // > 0 adds field-magnitude residuals
  // Expected vertical component m·up of the calibrated field (−Z of WMM,
  // negative in the northern hemisphere); NaN when unknown. Picks the right
  // one of the magnitude's two z solutions as the start, and is the target
  // of the vertical residuals when vertical_weight_deg_per_ut > 0.
  double expected_vertical_ut = std::numeric_limits<double>::quiet_NaN();
  double magnitude_weight_deg_per_ut = 0.5;
  // > 0 (and expected_vertical_ut known): also residuals w·(m·up − V), which
  // pin the offsets where headings over a narrow arc cannot.
  double vertical_weight_deg_per_ut = 0.0;
  double outlier_threshold_deg = 10.0;    // |e_k| beyond this: an outlier, left out of the RMS
  double max_offset_ut = 500.0;           // bound on each offset component (keeps a bad start finite)
  double reference_noise_deg = 2.5;       // 1σ of a reference's heading, for the parameter σ's
  int max_iterations = 100;
};

// Index of each parameter in SolveResult::sigma.
enum Param { kOffsetX = 0, kOffsetY, kOffsetZ, kScaleRatio, kFacingOffset, kParamCount };

struct SolveResult {
  bool converged = false;
  std::string message;                    // why not, when not
  domain::FieldCalibration calibration;
  double facing_offset_deg = 0;           // φ: bud heading minus phone (facing) heading
  std::vector<double> residuals_deg;      // e_k per reference, in input order
  double rms_deg = 0;                     // RMS of the inlier residuals
  int outliers = 0;
  double condition_number = 0;            // column-normalised Jacobian at the solution
  // Predicted 1σ of each free parameter (µT, µT, µT, 1, deg) from the
  // Gauss-Newton covariance reference_noise_deg² (JᵀJ)⁻¹; NaN when fixed,
  // infinite when not determined at all.
  Eigen::Matrix<double, kParamCount, 1> sigma;
  int free_parameters = 0;
  int iterations = 0;
  // Mean |calibrated field| and mean |horizontal part| over the references,
  // µT: what a caller compares with the Earth's field to trust the magnitude.
  double mean_total_ut = 0;
  double mean_horizontal_ut = 0;
  double final_cost = 0;                  // the solver's robust cost, to compare start points
};

SolveResult solve(const std::vector<fit::Reference>& refs, const SolveOptions& options);

// e = wrap(ψ − φ − p) for one reference under a calibration: the residual the
// solver minimises, for checks outside it (sanity check, tests).
double heading_residual_deg(const fit::Reference& r, const domain::FieldCalibration& cal,
                            double facing_offset_deg);

}  // namespace earmag::offset_fit
