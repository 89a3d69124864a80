#include "host/timer_service.h"

#include <algorithm>
#include <chrono>

namespace earmag::host {
LiveTimerService::LiveTimerService(const Clock& clock) : clock_(clock), thread_([this] { loop(); }) {}

LiveTimerService::~LiveTimerService() { stop(); }

void LiveTimerService::add(const void* owner, int64_t period_ns, Fire fire) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    timers_.push_back(Timer{owner, period_ns, monotonic_ns() + period_ns, std::move(fire)});
  }
  cv_.notify_all();
}

void LiveTimerService::remove_owner(const void* owner) {
  std::lock_guard<std::mutex> lock(mutex_);
  timers_.erase(std::remove_if(timers_.begin(), timers_.end(),
                               [owner](const Timer& t) { return t.owner == owner; }),
                timers_.end());
}

void LiveTimerService::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void LiveTimerService::loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    const int64_t now = monotonic_ns();
    int64_t next = now + 1000000000LL;  // re-check at least every second
    for (auto& t : timers_) {
      if (t.next_ns <= now) {
        t.fire(clock_.now_ns());  // only posts to a strand: cheap, safe under the lock
        // Skip missed periods instead of bursting after a stall.
        const int64_t missed = (now - t.next_ns) / t.period_ns;
        t.next_ns += (missed + 1) * t.period_ns;
      }
      next = std::min(next, t.next_ns);
    }
    cv_.wait_for(lock, std::chrono::nanoseconds(std::max<int64_t>(next - monotonic_ns(), 0)));
  }
}

}  // namespace earmag::host
