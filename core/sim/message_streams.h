// The message sources of a simulation run, one per (device or user, topic).
//
// Why: each topic has its own clock and delivery (a bud's magnetometer
// packets every 50 ms after a radio latency, some lost; phone states at 20 Hz;
// phone events when they happen; truth at its rate), but the run must come
// out as one sequence in publication order. Each source therefore keeps its
// next message ready, with that message's publication time, and the
// simulator merges the sources by it (simulator.cpp). Sources sample the
// user's world (user_world.h) at their own sample times and draw noise and
// link randomness from their own named streams.
#pragma once

#include "sim/scenario.h"
#include "sim/simulator.h"
#include "sim/user_world.h"

#include <cmath>
#include <cstdint>
#include <memory>

namespace earmag::sim {

// The run's time base: physics runs in seconds from the start, messages in
// UNIX nanoseconds; a sample's seconds are derived from its nanoseconds, so
// every stream sampling the same instant sees the same physics.
struct Clock {
  int64_t start_ns;
  int64_t end_ns;  // exclusive: nothing is sampled at or after it
  double seconds(int64_t ns) const { return static_cast<double>(ns - start_ns) * 1e-9; }
  int64_t ns(double seconds_from_start) const { return start_ns + std::llround(seconds_from_start * 1e9); }
};

// One message source; it holds its next message ready so the merge can
// order sources by that message's publication time.
class Stream {
 public:
  virtual ~Stream() = default;
  // Prepares the next message; false when the source is exhausted.
  virtual bool advance() = 0;
  // Encodes the prepared message (call before the next advance()).
  virtual void emit(OutMessage* out) = 0;
  int64_t log_time_ns() const { return log_ns_; }

 protected:
  // Publication times of one source never go backwards, whatever the jitter.
  void publish_at(int64_t ns) { log_ns_ = std::max(log_ns_, ns); }
  int64_t log_ns_ = 0;
};

// raw/mag and raw/imu packets of bud 0 (left) or 1 (right).
std::unique_ptr<Stream> make_mag_stream(const UserWorld& u, size_t bud, const Scenario& s, const Clock& clock,
                                        uint64_t seed);
std::unique_ptr<Stream> make_imu_stream(const UserWorld& u, size_t bud, const Scenario& s, const Clock& clock,
                                        uint64_t seed);
// phone/state and phone/event of the user.
std::unique_ptr<Stream> make_phone_state_stream(const UserWorld& u, const Scenario& s, const Clock& clock,
                                                uint64_t seed);
std::unique_ptr<Stream> make_phone_event_stream(const UserWorld& u, const Scenario& s, const Clock& clock,
                                                uint64_t seed);
// truth for the user's head and buds.
std::unique_ptr<Stream> make_truth_stream(const UserWorld& u, const Scenario& s, const Clock& clock);

}  // namespace earmag::sim
