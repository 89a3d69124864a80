#include "host/strand.h"

#include <future>

namespace earmag::host {

Strand::Strand(size_t capacity) : capacity_(capacity), thread_([this] { loop(); }) {}

Strand::~Strand() { stop(); }

bool Strand::post(Task task) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || queue_.size() >= capacity_) return false;
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  return true;
}

void Strand::run_sync(const Task& fn) {
  std::promise<void> done;
  auto future = done.get_future();
  Task task = [&] {
    fn();
    done.set_value();
  };
  // Lifecycle calls must not be lost to a full data queue: bypass the bound.
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) {
      fn();  // strand gone: the caller is the only thread left touching the plugin
      return;
    }
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  future.wait();
}

size_t Strand::stop() {
  size_t discarded = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && !thread_.joinable()) return 0;
    stopping_ = true;
    discarded = queue_.size();
    queue_.clear();
  }
  cv_.notify_all();
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
  return discarded;
}

size_t Strand::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size();
}

void Strand::loop() {
  for (;;) {
    Task task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      task = std::move(queue_.front());
      queue_.pop_front();
    }
    task();
  }
}

}  // namespace earmag::host
