#include "host/executor.h"

#include "host/strand.h"

namespace earmag::host {

Executor::Executor(size_t threads) {
  for (size_t i = 0; i < (threads == 0 ? 1 : threads); ++i) threads_.emplace_back([this] { loop(); });
}

Executor::~Executor() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

void Executor::schedule(Strand* strand) {
  bool wake = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ready_.push_back(strand);
    wake = idle_ > 0;
  }
  if (wake) cv_.notify_one();
}

void Executor::loop() {
  for (;;) {
    Strand* strand = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      while (ready_.empty() && !stopping_) {
        ++idle_;
        cv_.wait(lock);
        --idle_;
      }
      if (ready_.empty()) return;  // stopping, nothing left
      strand = ready_.front();
      ready_.pop_front();
    }
    // Runs a budget of the strand's tasks; it re-schedules itself if more are left.
    strand->run_scheduled();
  }
}

}  // namespace earmag::host
