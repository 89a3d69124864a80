// Timers driven by sample time, for lockstep replay.
//
// A replay driver calls advance_to(t) before it delivers a sample stamped t:
// every timer whose deadline is at or before t fires first, in deadline order
// (equal deadlines in the order the timers were added), with the host clock
// set to its deadline — exactly the firings a live host would have seen had
// the recording played in real time, and the same ones on every replay.
// Nothing here has a thread; firings run on the caller's thread.
#pragma once

#include "host/clock.h"
#include "host/timer_service.h"

#include <cstdint>
#include <functional>
#include <vector>

namespace earmag::host {

class SampleTimeTimers final : public TimerService {
 public:
  // after_fire runs after every firing (the driver drains what it published).
  SampleTimeTimers(ManualClock& clock, std::function<void()> after_fire)
      : clock_(clock), after_fire_(std::move(after_fire)) {}
  SampleTimeTimers(const SampleTimeTimers&) = delete;
  SampleTimeTimers& operator=(const SampleTimeTimers&) = delete;

  // A timer added now first fires one period after the clock's current time.
  void add(const void* owner, int64_t period_ns, Fire fire) override;
  void remove_owner(const void* owner) override;
  void stop() override { stopped_ = true; }

  // Fires every timer due at or before t_ns, then leaves the clock at t_ns.
  // A gap in the recording longer than kMaxCatchUp periods of a timer fires
  // it kMaxCatchUp times and skips the rest (counted in skipped()).
  void advance_to(int64_t t_ns);
  uint64_t fired() const { return fired_; }
  uint64_t skipped() const { return skipped_; }

  static constexpr int64_t kMaxCatchUp = 10000;

 private:
  struct Timer {
    const void* owner;
    int64_t period_ns;
    int64_t next_ns;
    uint64_t order;  // tie-break: the order of add()
    Fire fire;
    int64_t catch_up = 0;  // firings since the last advance_to
  };
  ManualClock& clock_;
  std::function<void()> after_fire_;
  std::vector<Timer> timers_;
  uint64_t next_order_ = 0;
  uint64_t fired_ = 0;
  uint64_t skipped_ = 0;
  bool stopped_ = false;
};

}  // namespace earmag::host
