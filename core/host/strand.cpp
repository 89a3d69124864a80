#include "host/strand.h"

#include <cstdio>
#include <future>
#include <memory>

namespace earmag::host {

Strand::Strand(size_t capacity, Mode mode) : capacity_(capacity), mode_(mode) {
  if (mode_ == Mode::kThreaded) thread_ = std::thread([this] { loop(); });
}

Strand::~Strand() { stop(); }

bool Strand::post(Task task) {
  if (mode_ == Mode::kInline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) return false;
      queue_.push_back(std::move(task));
    }
    drain_inline();
    return true;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || queue_.size() >= capacity_) return false;
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  return true;
}

void Strand::run_sync(const Task& fn) {
  if (mode_ == Mode::kInline) {
    // Lifecycle calls come from the driver between tasks, never from inside one.
    fn();
    return;
  }
  // A packaged task always completes its future: with fn's result, with fn's
  // exception, or with broken_promise if stop() discards it unrun.
  auto job = std::make_shared<std::packaged_task<void()>>(fn);
  std::future<void> future = job->get_future();
  Task task = [job] { (*job)(); };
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

void Strand::run_task(const Task& task) {
  // Tasks catch plugin failures themselves; this is the last line that keeps
  // one escaping exception from terminating the whole host.
  try {
    task();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "earmag: strand task threw: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "earmag: strand task threw a non-standard exception\n");
  }
}

void Strand::drain_inline() {
  if (draining_) return;  // the running task's caller will pick this one up
  draining_ = true;
  for (;;) {
    Task task;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_ || queue_.empty()) break;
      task = std::move(queue_.front());
      queue_.pop_front();
    }
    run_task(task);
  }
  draining_ = false;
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
    run_task(task);
  }
}

}  // namespace earmag::host
