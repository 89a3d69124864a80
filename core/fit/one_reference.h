// A whole 3-axis hard-iron calibration from ONE phone reference, with its
// uncertainty — ArduPilot's "fixed yaw" calibration, transplanted to earbuds.
//
// Why: a person who unlocks their phone once should have a heading from that
// moment on (offset_fit's provisional calibration), and fixed_heading_fit is
// nothing but this. One reference is enough because the reference's gravity
// gives the bud's tilt and the phone its heading: together the bud's whole
// attitude. The Earth's field in the magnetic frame (horizontal H, vertical Z:
// WMM's inclination, the phone's or WMM's magnitude) is then known in the
// bud's own frame,
//     b = H cos ψ · forward + H sin ψ · left − Z · up
// (forward, left, up the reference's level frame, ψ the bud's heading: the
// phone's plus the bud's facing offset; heading_math's convention
// m·f = |h| cos ψ, m·l = |h| sin ψ run backwards). The bud measured
// raw = b + offset, so offset = raw − b. ArduPilot writes "offsets = expected −
// measured" because it ADDS its offsets; this project subtracts them
// (docs/conventions.md), hence the sign. R stays 1: one reading cannot
// separate a gain from an offset.
//
// The price of one reference: every error of the inputs goes straight into
// the offsets. one_reference_calibration() propagates each input's 1σ
// (heading, tilt about two axes, magnitude, inclination) to the offsets by
// central differences and to the heading the calibration then gives at the
// reference's tilt and every heading, adding an unmodelled scale ratio; the
// worst heading over the circle is the calibration's heading σ. A heading
// error θ in the reference shifts the offsets by about 2H sin(θ/2) across the
// reference's field: the heading is off by θ where the reference faced and by
// θ·cos of the angle away from it elsewhere, so the worst is θ itself.
//
// Units: µT, degrees, vectors in the bud's body frame (x forward, y left, z up).
#pragma once

#include "earmag/domain/expected_field.h"
#include "fit_reference.h"

#include <Eigen/Core>
#include <optional>

namespace earmag::fit {

// The field a bud facing bud_heading_deg with level frame f should measure.
Eigen::Vector3d expected_body_field(const LevelFrame& f, double bud_heading_deg, const domain::ExpectedField& e);

// offset = raw − expected (see above). nullopt when the reference has no level frame.
std::optional<Eigen::Vector3d> fixed_heading_offset(const Reference& r, double bud_heading_deg,
                                                    const domain::ExpectedField& e);

// 1σ of what a one-reference calibration assumes.
struct OneReferenceUncertainty {
  double heading_deg = 3.0;      // of the bud's heading: the phone's and the unknown mounting yaw, combined
  double tilt_deg = 1.0;         // of the reference's up direction, about each level axis
  double magnitude_ut = 2.0;     // of the field's magnitude
  double inclination_deg = 1.0;  // of the field's dip (WMM's error and local anomalies)
  double scale_ratio = 0.03;     // of the bud's R, held at 1
};

struct OneReferenceCalibration {
  Eigen::Vector3d offset_ut = Eigen::Vector3d::Zero();
  Eigen::Vector3d offset_sigma_ut = Eigen::Vector3d::Zero();  // per axis
  double heading_sigma_deg = 0;  // worst over headings at the reference's tilt
};

// nullopt when the reference has no level frame or the field no horizontal part.
std::optional<OneReferenceCalibration> one_reference_calibration(const Reference& r, double bud_heading_deg,
                                                                 const domain::ExpectedField& e,
                                                                 const OneReferenceUncertainty& u);

}  // namespace earmag::fit
