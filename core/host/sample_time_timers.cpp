#include "host/sample_time_timers.h"

#include <algorithm>

namespace earmag::host {

void SampleTimeTimers::add(const void* owner, int64_t period_ns, Fire fire) {
  timers_.push_back(Timer{owner, period_ns, clock_.now_ns() + period_ns, next_order_++, std::move(fire)});
}

void SampleTimeTimers::remove_owner(const void* owner) {
  timers_.erase(std::remove_if(timers_.begin(), timers_.end(),
                               [owner](const Timer& t) { return t.owner == owner; }),
                timers_.end());
}

void SampleTimeTimers::advance_to(int64_t t_ns) {
  for (auto& t : timers_) t.catch_up = 0;
  while (!stopped_) {
    // The earliest due timer; a handful of timers per host, so a scan is enough.
    Timer* due = nullptr;
    for (auto& t : timers_)
      if (t.next_ns <= t_ns && (due == nullptr || t.next_ns < due->next_ns ||
                                (t.next_ns == due->next_ns && t.order < due->order)))
        due = &t;
    if (due == nullptr) break;
    if (due->catch_up >= kMaxCatchUp) {
      const int64_t missed = (t_ns - due->next_ns) / due->period_ns + 1;
      skipped_ += static_cast<uint64_t>(missed);
      due->next_ns += missed * due->period_ns;
      continue;
    }
    const int64_t when = due->next_ns;
    due->next_ns += due->period_ns;
    ++due->catch_up;
    clock_.advance_to(when);
    // Copy: the firing may add or remove timers (an instance isolated on failure).
    const Fire fire = due->fire;
    fire(when);
    ++fired_;
    if (after_fire_) after_fire_();
  }
  clock_.advance_to(t_ns);
}

}  // namespace earmag::host
