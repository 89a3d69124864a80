// earmag::sim::Simulator — the message sequence of `earmag sim`.
//
// Why: the calibration chain and its evaluation need realistic input with a
// known answer. The simulator turns a Scenario (scenario.h) into the same
// topics a deployment carries — raw/mag and raw/imu packets per earbud as a
// radio delivers them, phone/state and phone/event per user — plus the
// ground truth (truth) for every bud and head, including each bud's current
// true offset and scales, so an evaluation can compute the oracle heading.
//
// How: each user is assembled once (user_world.h); one stream per
// (device, topic) then samples it at the sensor's own clock and the streams
// are merged by publication time. next() hands out one message at a time as
// CDR bytes (the encoding recordings and the plugin ABI use), in
// non-decreasing log_time_ns; ties go in a fixed stream order.
//
// Determinism: the output is a function of (scenario, options) only. Time
// starts at options.start_time_ns (default 2026-01-01T00:00:00Z), never the
// wall clock; all randomness comes from streams named after their purpose
// under options.seed (rng.h). The same inputs give bit-identical bytes.
//
// Usage:
//   auto scenario = earmag::sim::preset("wild-outdoor");
//   auto sim = earmag::sim::Simulator::create(*scenario, {/*seed=*/7});
//   earmag::sim::OutMessage m;
//   while (sim->next(&m)) writer.write(m.topic, m.type_name, m.log_time_ns, m.cdr);
#pragma once

#include "sim/scenario.h"
#include "sim/unlock_plan.h"
#include "util/result.h"

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace earmag::sim {

// 2026-01-01T00:00:00Z in UNIX nanoseconds.
inline constexpr int64_t kDefaultStartTimeNs = 1767225600LL * 1000000000LL;

struct SimOptions {
  uint64_t seed = 1;
  double duration_s = 600.0;
  int users = 1;                 // ids "u0", "u1", ...
  double latitude_deg = 52.2;    // default: Cambridge, UK (the paper's lab)
  double longitude_deg = 0.12;
  double altitude_km = 0.0;      // above the WGS-84 ellipsoid
  double decimal_year = 2026.0;  // WMM2025 is valid 2025.0-2030.0
  int64_t start_time_ns = kDefaultStartTimeNs;
};

// What an unlock really was: the answer key for reference checks (the
// messages only show what a phone would report).
struct UnlockTruth {
  std::string user_id;
  int64_t time_ns = 0;                 // the PHONE_UNLOCK event's sample time
  UnlockKind kind = UnlockKind::kNormal;
  double facing_heading_deg = 0.0;     // where the held phone points (head heading + alignment error)
};

struct OutMessage {
  std::string topic;      // logical topic: "raw/mag", "raw/imu", "phone/state", "phone/event", "truth"
  std::string type_name;  // "earmag::msg::MagBatch", ...
  int64_t log_time_ns = 0;  // when the message is published (receive time for bridged data)
  std::vector<uint8_t> cdr;  // XCDR1 with encapsulation header (earmag::sdk::cdr_encode)
};

class Simulator {
 public:
  // Errors: an invalid scenario (validate()), options out of range, or a
  // place/date the World Magnetic Model does not cover.
  static Result<Simulator> create(const Scenario& scenario, const SimOptions& options);

  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;
  ~Simulator();

  // The next message in publication order; false when the run is over.
  bool next(OutMessage* out);

  // Every unlock of every user, in user then time order.
  std::vector<UnlockTruth> unlock_truth() const;

  // The Earth's field used, north-west-up, uT (WMM H and Z).
  const Eigen::Vector3d& field_world_ut() const;
  double field_total_ut() const;

 private:
  struct Impl;
  explicit Simulator(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace earmag::sim
