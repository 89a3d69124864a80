// The strict reader of one BROAD trial CSV (shared/data/broad/README.md).
//
// Why strict: every accuracy figure the project reports on real data comes
// from these files, through this reader. A value silently skipped, a column
// shifted by a stray comma or a clock that jumps back would not fail anything
// downstream; it would just make the figures wrong. So the reader accepts
// exactly the published layout and names the file and line of the first thing
// that is not (as configuration errors do: "trial.csv:4: ...").
//
// The layout, one row a sample (285.714 Hz in the published trials):
//   t_s                      s      time since the trial's start, >= 0, strictly increasing
//   acc_x, acc_y, acc_z      m/s²   accelerometer (specific force), sensor frame
//   gyr_x, gyr_y, gyr_z      rad/s  gyroscope, sensor frame
//   mag_x, mag_y, mag_z      µT     magnetometer, sensor frame (calibrated by the dataset's authors)
//   gt_qw, gt_qx, gt_qy, gt_qz      optical ground truth: rotates sensor-frame vectors into BROAD's
//                                   global frame (x east, y north, z up); all four cells empty
//                                   where tracking dropped out
//   moving                   0/1    the dataset's motion-phase mask
//
// Checked: the header is exactly those 15 names in that order; every row has
// 15 fields; every number parses completely (locale independent) and is
// finite; the ground-truth cells are all empty or all numbers, and then a unit
// quaternion within kUnitQuaternionTolerance; moving is 0 or 1; t_s is not
// negative and strictly increases; no empty lines; at least one row, and at
// least one row with ground truth (a trial without any cannot be scored).
// Accepted as harmless: Windows line ends (CRLF) and a UTF-8 byte order mark.
#pragma once

#include "util/result.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <istream>
#include <string>
#include <vector>

namespace earmag::broad {

// |‖q‖ − 1| allowed for a ground-truth quaternion. The published files print
// six decimals (norm error below 1e-6); 1e-3 also admits a re-export with
// four decimals, but not a quaternion that is not a rotation.
inline constexpr double kUnitQuaternionTolerance = 1e-3;

// The header, in order.
extern const char* const kTrialColumns[15];

struct TrialRow {
  double t_s = 0.0;
  Eigen::Vector3d acc_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyr_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d mag_ut = Eigen::Vector3d::Zero();
  bool has_truth = false;  // false: optical tracking dropped out on this row
  // Sensor -> BROAD global frame (x east, y north, z up), normalised.
  // Identity where has_truth is false.
  Eigen::Quaterniond q_truth = Eigen::Quaterniond::Identity();
  bool moving = false;
};

struct Trial {
  std::string name;  // as given to the reader (a path): the prefix of every message about it
  std::vector<TrialRow> rows;
  size_t truth_rows = 0;  // rows with has_truth
};

// Reads and validates the whole file. Errors: "<path>: cannot open: <why>",
// "<path>:<line>: <what is wrong>".
Result<Trial> read_trial_csv(const std::string& path);
// The same from a stream; `name` stands in for the path in messages.
Result<Trial> parse_trial_csv(std::istream& in, const std::string& name);

}  // namespace earmag::broad
