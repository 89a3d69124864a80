// Periodic timers on the host clock, for plugins (earmag_host_api.add_timer).
//
// Live timers run on one thread and only post the firing to the owning
// instance's strand, so a timer callback is serialized with the instance's
// data callbacks like everything else.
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
  explicit TimerService(const Clock& clock);
  ~TimerService();
  TimerService(const TimerService&) = delete;
  TimerService& operator=(const TimerService&) = delete;

  static constexpr int64_t kMinPeriodNs = 1'000'000;               // 1 ms
  static constexpr int64_t kMaxPeriodNs = 86'400'000'000'000LL;    // 1 day
  // owner identifies the instance for remove_owner; period_ns within
  // [kMinPeriodNs, kMaxPeriodNs] (the caller checks). fire receives the host
  // clock's time; scheduling itself runs on the monotonic clock, so a step of
  // the wall clock neither stalls nor bursts timers.
  void add(const void* owner, int64_t period_ns, Fire fire);
  void remove_owner(const void* owner);
  void stop();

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
