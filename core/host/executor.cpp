#include "host/executor.h"

#include "host/strand.h"

#include <algorithm>

namespace earmag::host {

Executor::Executor(size_t threads) {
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

void Executor::schedule(Strand* strand) {
  bool wake = false;
  {
    std::lock_guard<std::mutex> lock(s_->mutex);
    s_->ready.push_back(strand);
    wake = s_->idle > 0;
  }
  if (wake) s_->cv.notify_one();
}

void Executor::loop(const std::shared_ptr<Shared>& s) {
  for (;;) {
    Strand* strand = nullptr;
    {
      std::unique_lock<std::mutex> lock(s->mutex);
      while (s->ready.empty() && !s->stopping) {
        ++s->idle;
        s->cv.wait(lock);
        --s->idle;
      }
      if (s->ready.empty()) return;  // stopping, nothing left
      strand = s->ready.front();
      s->ready.pop_front();
    }
    // Runs a budget of the strand's tasks; it re-schedules itself if more are left.
    strand->run_scheduled();
  }
}

}  // namespace earmag::host
