// The clock plugins read (earmag_host_api.now_ns).
//
// Live, it is the system clock. In lockstep replay it is the time of the
// sample being delivered, so a plugin that reads only this clock produces the
// same output on every replay of a recording.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>

namespace earmag::host {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t now_ns() const = 0;  // UNIX ns
};

class SystemClock final : public Clock {
 public:
  int64_t now_ns() const override {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
  }
};

// The host's own monotonic time (steady clock, ns since an arbitrary start):
// for intervals the host measures itself (timers, idle ids, the watchdog),
// never for what plugins see.
inline int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Set by a replay driver before each delivery; never goes backwards.
class ManualClock final : public Clock {
 public:
  int64_t now_ns() const override { return now_.load(std::memory_order_relaxed); }
  void advance_to(int64_t t_ns) {
    if (t_ns > now_.load(std::memory_order_relaxed)) now_.store(t_ns, std::memory_order_relaxed);
  }

 private:
  std::atomic<int64_t> now_{0};
};

}  // namespace earmag::host
