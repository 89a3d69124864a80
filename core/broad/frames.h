// BROAD's frames against earmag's, and the heading both agree on.
//
// BROAD's ground truth rotates sensor-frame vectors into its global frame:
// x east, y north, z up (shared/data/broad/README.md; the protocol: "the
// frame's y axis is north"). earmag's ground truth rotates body vectors into
// x north, y west, z up (idl/truth.idl, docs/conventions.md). The two share
// z; earmag's x is BROAD's y and earmag's y is BROAD's −x, i.e.
//   v_earmag = Rz(−90°) · v_broad,   q_earmag = q_z(−90°) ⊗ q_broad.
// The sensor frame is taken as the earbud body frame unchanged: the single
// BROAD sensor plays one bud (and the head, with mounting yaw 0).
//
// Heading (the protocol, and earmag's Heading/GroundTruth): the azimuth of the
// horizontal projection of the sensor's x axis, degrees clockwise from north,
// [0, 360): atan2(east, north) of x expressed in the global frame. It is
// computed the same from either frame (frames_test checks both against each
// other and against sim::heading_of).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::broad {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegPerRad = 180.0 / kPi;

// [0, 360); a value that would round to 360 as a float becomes 0, so a
// heading written into a float message stays inside [0, 360).
inline double wrap360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0.0) w += 360.0;
  if (w >= 360.0 || static_cast<float>(w) >= 360.0f) w = 0.0;
  return w;
}

// BROAD global (east, north, up) -> earmag world (north, west, up).
inline Eigen::Quaterniond broad_to_world() {
  return Eigen::Quaterniond(Eigen::AngleAxisd(-0.5 * kPi, Eigen::Vector3d::UnitZ()));
}

// The truth quaternion in earmag's convention (sensor -> north-west-up),
// normalised, with w >= 0 (one of the two equal quaternions, as the simulator).
inline Eigen::Quaterniond sensor_to_world(const Eigen::Quaterniond& q_sensor_to_broad) {
  Eigen::Quaterniond q = broad_to_world() * q_sensor_to_broad;
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return q;
}

// Heading of the sensor's x axis from a BROAD quaternion: clockwise from the
// global y axis (north), [0, 360).
inline double heading_deg(const Eigen::Quaterniond& q_sensor_to_broad) {
  const Eigen::Vector3d x = q_sensor_to_broad * Eigen::Vector3d::UnitX();  // east, north, up
  return wrap360(std::atan2(x.x(), x.y()) * kDegPerRad);
}

// Angle of the sensor's x axis above (+) or below (−) the horizontal, degrees.
inline double x_elevation_deg(const Eigen::Quaterniond& q_sensor_to_broad) {
  const Eigen::Vector3d x = q_sensor_to_broad * Eigen::Vector3d::UnitX();
  return std::asin(std::clamp(x.z(), -1.0, 1.0)) * kDegPerRad;
}

// The global "up" direction in the sensor frame (unit): what a perfect,
// unaccelerated accelerometer measures, divided by g.
inline Eigen::Vector3d up_in_sensor(const Eigen::Quaterniond& q_sensor_to_broad) {
  return q_sensor_to_broad.conjugate() * Eigen::Vector3d::UnitZ();
}

}  // namespace earmag::broad
