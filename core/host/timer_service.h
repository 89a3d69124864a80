// Periodic timers for plugins (earmag_host_api.add_timer).
//
// A timer only ever posts its firing to the owning instance's strand, so a
// timer callback is serialized with the instance's data callbacks like
// everything else. Two schedulers implement the interface: LiveTimerService
// runs on its own thread against the monotonic clock (a live host), and
// SampleTimeTimers (sample_time_timers.h) fires when a replay driver moves
// the host clock past a deadline (lockstep replay: same recording, same
// firings).
#pragma once

#include "host/clock.h"

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace earmag::host {

class TimerService {
 public:
  using Fire = std::function<void(int64_t now_ns)>;
  virtual ~TimerService() = default;

  static constexpr int64_t kMinPeriodNs = 1'000'000;               // 1 ms
  static constexpr int64_t kMaxPeriodNs = 86'400'000'000'000LL;    // 1 day
  // owner identifies the instance for remove_owner; period_ns within
  // [kMinPeriodNs, kMaxPeriodNs] (the caller checks). fire receives the host
  // clock's time.
  virtual void add(const void* owner, int64_t period_ns, Fire fire) = 0;
  virtual void remove_owner(const void* owner) = 0;
  virtual void stop() = 0;
};

// Scheduling runs on the monotonic clock, so a step of the wall clock neither
// stalls nor bursts timers; missed periods after a stall are skipped.
class LiveTimerService final : public TimerService {
 public:
  explicit LiveTimerService(const Clock& clock);
  ~LiveTimerService() override;
  LiveTimerService(const LiveTimerService&) = delete;
  LiveTimerService& operator=(const LiveTimerService&) = delete;

  void add(const void* owner, int64_t period_ns, Fire fire) override;
  void remove_owner(const void* owner) override;
  void stop() override;

 private:
  struct Timer {
    const void* owner;
    int64_t period_ns;
    int64_t next_ns;
    Fire fire;
  };
  void loop();

  const Clock& clock_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Timer> timers_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace earmag::host
