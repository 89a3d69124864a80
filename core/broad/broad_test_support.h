// Shared by the broad_import_test files: where the fixtures are, a recording
// decoded back into typed messages, and synthetic trials made in memory.
#pragma once

#include "broad/import.h"
#include "broad/trial_csv.h"
#include "earmag/messages.hpp"

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace earmag::broad::testing {

// tests/fixtures/broad/<name> in the source tree.
std::string fixture(const std::string& name);
// The 35 s excerpt of trial 14 (every row, values unchanged; README there).
inline const char* kExcerpt = "14_excerpt_100-135s.csv";
// 1 s of trial 14 with two tracking dropouts.
inline const char* kDropoutExcerpt = "14_excerpt_11-12s.csv";

// The parsed fixture (parsed once per test binary).
const Trial& excerpt();
const Trial& dropout_excerpt();

// A fresh path in the test's temporary directory.
std::string temp_path(const std::string& name);
std::vector<uint8_t> file_bytes(const std::string& path);

struct Decoded {
  std::vector<msg::MagBatch> mag;
  std::vector<msg::ImuBatch> imu;
  std::vector<msg::PhoneState> states;
  std::vector<msg::PhoneEvent> events;
  std::vector<msg::GroundTruth> truth;
  std::vector<uint64_t> log_times;   // every message, file order
  std::vector<std::string> topics;   // every message, file order
  std::vector<uint64_t> mag_log, imu_log, state_log, event_log, truth_log;  // per topic
};
// Reads a recording; fails the calling test on anything undecodable.
Decoded decode(const std::string& path);

// Imports `trial` with `o` into a temporary file, decodes it.
struct Imported {
  ImportSummary summary;
  Decoded d;
  std::string path;
};
Imported import_and_decode(const Trial& trial, const ImportOptions& o, const std::string& name);

// A synthetic trial: rows every 3.5 ms for duration_s; level sensor turning
// about z at gyro_z(t) (rad/s, truth integrated from it), field 44 µT dipping
// 69° towards north; ground truth everywhere, moving everywhere.
template <class Rate>
Trial synthetic_trial(double duration_s, Rate gyro_z) {
  Trial t;
  t.name = "synthetic";
  double yaw = 0.0;  // BROAD frame: rotation about up, counter-clockwise
  const double dt = 0.0035;
  const Eigen::Vector3d field_enu(0.0, 44.0 * std::cos(69.0 * M_PI / 180), -44.0 * std::sin(69.0 * M_PI / 180));
  for (int i = 0; i * dt <= duration_s; ++i) {
    TrialRow r;
    r.t_s = i * dt;
    const double w = gyro_z(r.t_s);
    r.gyr_radps = Eigen::Vector3d(0.0, 0.0, w);
    r.acc_mps2 = Eigen::Vector3d(0.0, 0.0, 9.81);
    r.has_truth = true;
    r.q_truth = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    r.mag_ut = r.q_truth.conjugate() * field_enu;
    r.moving = true;
    t.rows.push_back(r);
    yaw += w * dt;
  }
  t.truth_rows = t.rows.size();
  return t;
}

}  // namespace earmag::broad::testing
