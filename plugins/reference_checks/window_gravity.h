// The up direction of an earbud at a reference, from the accelerometer over a
// longer span than the reference window, carried into the window's frame by
// the gyro.
//
// Why: the fitter turns each reference into a tilt-compensated heading, and
// at the inclinations people live at (65-70 deg in Europe) a tilt error of ε
// turns the heading by up to ε·tan(inclination), over twice ε. The plain mean
// of the accelerometer over a 0.5 s window of a walking user is off by 1-3
// deg (a step lasts about as long as the window, so its accelerations do not
// average out) and the reference's heading by up to 5 deg: more than the
// offsets' own effect once a few references are in. Over a span of T seconds
// the mean specific force is g plus the change of velocity over T, so with
// T = 4 s a walk's accelerations shrink to a few hundredths of g, provided
// every reading is first rotated into one body frame: the head turns and
// nods while walking, and the gyro says by how much.
//
// How: from the sample nearest `center_ns` outwards in both directions, the
// gyro integrates the rotation between each sample's body frame and the
// centre's (a world-fixed vector seen from a body turning at ω changes as
// v' = −ω × v), each accelerometer reading is rotated into the centre's frame,
// and the mean of them is the estimate. It stops at half_window_s on each
// side, at a gap in the IMU stream longer than max_gap_s (the bud was away,
// the rotation across the gap is unknown), or where the buffer ends; the
// span actually covered is reported. The checks judge a reference when its
// window is covered, so the span is mostly the seconds before it; that is
// where the cancelling comes from, both sides are not needed. A gyro bias b turns the readings at the
// edges by b·T/2 (0.6 deg for 0.3 deg/s over 2 s) and their mean by about half
// that: well under what it removes.
#pragma once

#include "earbud_window.h"

#include <cstdint>

namespace earmag::reference_checks {

struct WindowGravity {
  double up_mps2[3] = {0, 0, 0};  // mean specific force in the body frame at center_ns, m/s²
  uint32_t samples = 0;           // accelerometer readings averaged
  double span_s = 0;              // time from the first to the last of them
};

// imu: one device's samples in time order (gyro vector in rad/s). Returns
// samples = 0 when no sample lies within half_window_s of center_ns.
WindowGravity window_gravity(const SampleRing<ImuPoint>& imu, int64_t center_ns, double half_window_s,
                             double max_gap_s);

}  // namespace earmag::reference_checks
