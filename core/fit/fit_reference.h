// The checked, fitter-ready view of a calibration reference, and the geometry
// every phone-referenced fitter shares.
//
// Why: offset_fit, paper_fit and fixed_heading_fit all consume
// calibration/reference and must refuse the same bad inputs for the same
// reasons (counted on diagnostics under one name each), so the checks live here
// once. A Reference is what a fitter may trust: finite numbers, a heading in
// [0, 360), a field a magnetometer can report, a specific force close enough
// to g to be gravity (the head was at rest during the window) and a body x
// axis far enough from vertical for a heading to exist.
//
// How the geometry works: the level frame of a reference is the body x axis
// projected on the plane normal to gravity (forward), up, and left = up ×
// forward (docs/conventions.md, FLU). A calibrated field m seen by a body
// facing heading ψ satisfies m·forward = |h| cos ψ and m·left = |h| sin ψ,
// exactly what domain::tilt_compensated_heading computes, so the fitters'
// model and the heading stage's output can never disagree on a convention.
#pragma once

#include "earmag/messages.hpp"
#include "earmag/domain/units.h"
#include "earmag/domain/heading_math.h"

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace earmag::fit {

using domain::kDegToRad;
using domain::kRadToDeg;

struct Reference {
  std::string device_id;
  uint64_t candidate_id = 0;
  int64_t sample_time_ns = 0;
  double phone_heading_deg = 0;                        // [0, 360)
  Eigen::Vector3d field_ut = Eigen::Vector3d::Zero();  // raw mean field, body frame
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();       // unit, body frame (from the mean specific force)
  uint32_t sample_count = 0;
  bool radio_active = false;
  double phone_field_ut = 0;  // the phone's |B| at the reference (local field), 0 when unknown
  double phone_heading_sigma_deg = -1;  // the phone's reported 1-sigma heading accuracy, negative when unknown
};

// Limits of a plausible reference. Defaults match the heading stage's.
struct ReferenceLimits {
  double max_field_ut = 1000.0;     // a component beyond this is not a reading
  double min_gravity_mps2 = 4.9;    // |mean specific force| outside [min, max]: not at rest
  double max_gravity_mps2 = 14.7;
  double max_tilt_deg = 75.0;       // body x axis beyond this from level: no heading
  // A reference taken while the radio streamed carries the streaming offset
  // (paper §III-B, ~10 µT): a calibration from it is wrong once the radio
  // stops, and mixing both kinds fits neither ("a one-off calibration during
  // audio playback is to be avoided"). Off by default: such references are
  // counted (reference_radio_active) and ignored.
  bool accept_radio_active = false;
};

// A checked reference, or the reject counter name explaining why not.
struct CheckedReference {
  std::optional<Reference> reference;
  const char* reject = nullptr;
};

// Checks one message. Not-accepted references are "reference_not_accepted"
// (ignored by design, counted so the operator sees the data checks working).
CheckedReference check_reference(const msg::CalibrationReference& r, const ReferenceLimits& limits);

// Level frame of a body whose up direction (body frame) is `up`.
struct LevelFrame {
  Eigen::Vector3d forward;
  Eigen::Vector3d left;
  Eigen::Vector3d up;
};
// nullopt when up is not usable or x is within min_forward_level of vertical.
std::optional<LevelFrame> level_frame(const Eigen::Vector3d& up, double min_forward_level = 1e-3);

// Smallest arc (degrees, [0, 360)) that contains every heading: 360 minus the
// largest gap between neighbouring headings on the circle. 0 for < 2 headings.
double heading_span_deg(std::vector<double> headings_deg);

// Largest angle (degrees) between any two of the unit vectors.
double max_pairwise_angle_deg(const std::vector<Eigen::Vector3d>& units);

// Sets a bounded IDL string, cutting to its bound (fixed_string cuts silently
// too, but at a byte that may split a UTF-8 sequence; our texts are ASCII).
template <size_t N>
void set_text(eprosima::fastrtps::fixed_string<N>& out, const std::string& text) {
  out = text.size() <= N ? text : text.substr(0, N);
}

// printf-style formatting into a std::string, for reasons and log lines.
std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace earmag::fit
