#include "host/executor.h"

#include "host/strand.h"

#include <algorithm>

namespace earmag::host {

Executor::Executor(size_t threads, std::chrono::microseconds coalesce) {
  s_->coalesce = coalesce;
  std::lock_guard<std::mutex> lock(threads_mutex_);
  for (size_t i = 0; i < (threads == 0 ? 1 : threads); ++i)
    threads_.emplace_back([s = s_] { loop(s); });
}

Executor::~Executor() {
  {
    std::lock_guard<std::mutex> lock(s_->mutex);
    s_->stopping = true;
  }
  s_->cv.notify_all();
  std::lock_guard<std::mutex> lock(threads_mutex_);
  for (auto& t : threads_) t.join();
}

size_t Executor::threads() const {
  std::lock_guard<std::mutex> lock(threads_mutex_);
  return threads_.size();
}

bool Executor::replace_worker(std::thread::id stuck) {
  std::lock_guard<std::mutex> lock(threads_mutex_);
  auto it = std::find_if(threads_.begin(), threads_.end(), [&](const std::thread& t) { return t.get_id() == stuck; });
  if (it == threads_.end()) return false;
  it->detach();
  *it = std::thread([s = s_] { loop(s); });
  return true;
}

bool Executor::wake_one_locked(Shared& s) {
  if (s.idle <= s.signalled) return false;
  ++s.signalled;
  ++s.wakeups;
  return true;
}

uint64_t Executor::wakeups() const {
  std::lock_guard<std::mutex> lock(s_->mutex);
  return s_->wakeups;
}

void Executor::schedule(Strand* strand) {
  bool wake = false;
  {
    std::lock_guard<std::mutex> lock(s_->mutex);
    s_->ready.push_back(strand);
    // A dozing worker looks again within `coalesce`: no wake-up needed.
    wake = !s_->dozing && wake_one_locked(*s_);
  }
  if (wake) s_->cv.notify_one();
}

void Executor::loop(const std::shared_ptr<Shared>& s) {
  bool worked = false;  // this worker ran a strand since it last waited
  for (;;) {
    Strand* strand = nullptr;
    bool cascade = false;
    {
      std::unique_lock<std::mutex> lock(s->mutex);
      while (s->ready.empty() && !s->stopping) {
        // A worker that just had work dozes (one at a time): it waits
        // `coalesce` and looks again, and what is scheduled meanwhile costs no
        // wake-up. After a doze that found nothing it waits to be woken.
        const bool doze = worked && !s->dozing && s->coalesce.count() > 0;
        worked = false;
        if (doze) {
          s->dozing = true;
          s->cv.wait_for(lock, s->coalesce);
          s->dozing = false;
        } else {
          ++s->idle;
          s->cv.wait(lock);
          --s->idle;
        }
        // Woken by a notify or not, one sent is spent: the ready queue is
        // looked at again either way (a notify that found the dozer instead
        // leaves `signalled` low, which costs at most a spare wake-up later).
        if (s->signalled > 0) --s->signalled;
      }
      if (s->ready.empty()) return;  // stopping, nothing left
      strand = s->ready.front();
      s->ready.pop_front();
      worked = true;
      // More ready than this worker takes: pass a wake-up on to a waiting one.
      cascade = !s->ready.empty() && wake_one_locked(*s);
    }
    if (cascade) s->cv.notify_one();
    // Runs a budget of the strand's tasks; it re-schedules itself if more are left.
    strand->run_scheduled();
  }
}

}  // namespace earmag::host
