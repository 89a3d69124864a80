// The simulator's rotation and heading conventions (and gravity), in one place.
//
// World frame: x magnetic north, y west, z up. Body frames: FLU (x forward,
// y left, z up). An orientation given as heading (clockwise from north),
// pitch (nose up) and roll (right ear down), all in degrees, is the rotation
// Rz(-heading) Ry(-pitch) Rx(roll), which maps body vectors into the world
// frame (the demo world's convention, docs/conventions.md). The same form
// gives a bud's mounting on the head and the phone's attitude.
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace earmag::sim {

inline constexpr double kDegToRad = M_PI / 180.0;
inline constexpr double kRadToDeg = 180.0 / M_PI;

// Standard gravity, m/s^2 (the conventional value, CGPM 1901): what an
// accelerometer at rest reads on its up axis.
inline constexpr double kStandardGravityMps2 = 9.80665;

inline double wrap360(double deg) {
  const double w = std::fmod(deg, 360.0);
  return w < 0.0 ? w + 360.0 : w;
}

// Wrapped to (-180, 180].
inline double wrap180(double deg) {
  const double w = wrap360(deg);
  return w > 180.0 ? w - 360.0 : w;
}

inline Eigen::Matrix3d rotation_hpr(double heading_deg, double pitch_deg, double roll_deg) {
  const double a = -heading_deg * kDegToRad, b = -pitch_deg * kDegToRad, c = roll_deg * kDegToRad;
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
  const double cc = std::cos(c), sc = std::sin(c);
  Eigen::Matrix3d r;
  r << ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc,  //
      sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc,   //
      -sb, cb * sc, cb * cc;
  return r;
}

// The phone held in front of the face, in the face's level frame (x forward,
// y left, z up): screen towards the user, tilted back by tilt_rad from
// vertical. Columns are the phone's x (right), y (up the screen) and z (out
// of the screen, towards the user). The BROAD import's phone mirrors the
// simulator's with this too. Radians, so that each caller keeps its own
// degree conversion and with it its outputs' last bits.
inline Eigen::Matrix3d phone_held_in_front(double tilt_rad) {
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0.0, -1.0, 0.0);
  m.col(1) = Eigen::Vector3d(std::sin(tilt_rad), 0.0, std::cos(tilt_rad));
  m.col(2) = Eigen::Vector3d(-std::cos(tilt_rad), 0.0, std::sin(tilt_rad));
  return m;
}

// Rotation about the phone's own z axis (the screen normal) by angle_rad.
inline Eigen::Matrix3d about_screen_normal(double angle_rad) {
  Eigen::Matrix3d m;
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  m << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return m;
}

// Heading of a body's x axis (clockwise from north; east is -y), [0, 360).
inline double heading_of(const Eigen::Matrix3d& body_to_world) {
  return wrap360(std::atan2(-body_to_world(1, 0), body_to_world(0, 0)) * kRadToDeg);
}

}  // namespace earmag::sim
