// Units and angles: the constants and conversions every stage uses, once.
//
// Angles in degrees at every interface (topics, parameters); radians only
// inside math. Headings clockwise from magnetic north in [0, 360). Times are
// int64 UNIX nanoseconds on topics, double seconds in parameters.
#pragma once

#include <cmath>
#include <cstdint>

namespace earmag::domain {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;
inline constexpr double kStandardGravity = 9.80665;  // m/s², CGPM 1901

// Seconds (a parameter) to nanoseconds (a timestamp difference), rounded.
inline int64_t seconds_to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

// Wraps degrees into [0, 360). A value that rounds up to 360 (in double, or
// when a caller stores it as float) becomes 0, so a published float heading
// is never 360.
double wrap_360(double deg);
// Smallest signed difference a − b in degrees, in (−180, 180].
double angle_diff_deg(double a, double b);

// Whether a sample time is within max_skew_s of the host clock, both UNIX ns.
inline bool plausible_time(int64_t t_ns, int64_t now_ns, double max_skew_s) {
  return std::abs(static_cast<double>(t_ns) - static_cast<double>(now_ns)) * 1e-9 <= max_skew_s;
}

}  // namespace earmag::domain
