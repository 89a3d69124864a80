// What `earmag import broad` can be asked to do: the protocol's knobs, their
// defaults, and the checks that refuse values the protocol cannot use.
//
// Every option is one the evaluation protocol names (offset and scale
// injection, --gt-tilt, unlock spacing, phone noise, bad-phone share, seed),
// plus the ids and the start time the recording needs. None has a value
// tuned to the shared trials: evaluation runs other offsets, scales and seeds.
#pragma once

#include "util/result.h"

#include <Eigen/Core>

#include <cstdint>
#include <string>

namespace earmag::broad {

// 2026-01-01T00:00:00Z in UNIX ns: inside WMM2025's validity (2025.0-2030.0),
// so the data checks' World Magnetic Model needs no extrapolation.
inline constexpr int64_t kDefaultStartNs = 1'767'225'600'000'000'000LL;

struct ImportOptions {
  // Earbud magnetometer = diag(scale) · mag + offset (µT, sensor/body frame).
  Eigen::Vector3d offset_ut = Eigen::Vector3d(18.0, -25.0, 12.0);
  Eigen::Vector3d scale = Eigen::Vector3d(1.0, 1.0, 1.0);
  bool gt_tilt = false;           // accelerometer := ground-truth up x 9.81 where truth exists
  double first_s = 5.0;           // first unlock slot, trial time (t_s)
  double every_s = 15.0;          // slot spacing
  double phone_noise_deg = 1.0;   // 1-sigma of the phone heading's error
  double bad_phone = 0.0;         // share of slots that are bad unlocks, 0..1
  uint64_t seed = 1;
  std::string user = "u0";
  std::string side = "left";      // "left" | "right"
  int64_t start_ns = kDefaultStartNs;  // UNIX ns of t_s = 0

  std::string device_id() const { return user + "/" + side; }
  std::string head_id() const { return user + "/head"; }
};

// The protocol's --soft case: S = diag(1.04, 0.97, 1.00).
Eigen::Vector3d soft_scale();

// Everything the importer cannot use, as one message naming the option.
Status validate(const ImportOptions& o);

// "X,Y,Z": three finite numbers, nothing else. `option` names it in errors.
Result<Eigen::Vector3d> parse_vector3(const std::string& text, const std::string& option);

// "YYYY-MM-DDTHH:MM:SS[.fraction]Z" (UTC) -> UNIX ns, years 1970-2200.
Result<int64_t> parse_utc_ns(const std::string& text);
// UNIX ns -> "YYYY-MM-DDTHH:MM:SS[.fffffffff]Z" (fraction only when non-zero).
std::string format_utc(int64_t unix_ns);

}  // namespace earmag::broad
