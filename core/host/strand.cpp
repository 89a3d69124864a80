#include "host/strand.h"

#include "host/executor.h"

#include <cstdio>
#include <future>
#include <memory>

namespace earmag::host {

namespace {
// Tasks a pooled strand runs before it goes to the back of the executor's
// queue: large enough that a burst costs one hand-off, small enough that one
// busy stage does not hold a worker from the others for long.
constexpr int kBudget = 64;
}  // namespace

Strand::Strand(size_t capacity, Mode mode, Executor* executor)
    : capacity_(capacity), mode_(mode == Mode::kPooled && executor == nullptr ? Mode::kThreaded : mode),
      executor_(executor) {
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
  bool schedule = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || queue_.size() >= capacity_) return false;
    schedule = enqueue_locked(std::move(task));
  }
  wake(schedule);
  return true;
}

bool Strand::enqueue_locked(Task task) {
  queue_.push_back(std::move(task));
  if (mode_ != Mode::kPooled || scheduled_) return false;
  scheduled_ = true;
  return true;
}

// A pooled strand newly scheduled goes to the executor; a threaded one's
// thread is woken.
void Strand::wake(bool schedule) {
  if (mode_ == Mode::kPooled) {
    if (schedule) executor_->schedule(this);
  } else {
    cv_.notify_one();
  }
}

void Strand::run_scheduled() {
  for (int n = 0; n < kBudget; ++n) {
    Task task;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_ || queue_.empty()) {
        // The executor lets go of this strand here; stop() may be waiting for it.
        scheduled_ = false;
        cv_.notify_all();
        return;
      }
      task = std::move(queue_.front());
      queue_.pop_front();
      running_ = true;
      running_on_ = std::this_thread::get_id();
    }
    run_task(task);
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
    if (stopping_) cv_.notify_all();
  }
  // Budget spent with tasks left: to the back of the queue, still scheduled.
  executor_->schedule(this);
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
  bool schedule = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) {
      fn();  // strand gone: the caller is the only thread left touching the plugin
      return;
    }
    schedule = enqueue_locked(std::move(task));
  }
  wake(schedule);
  future.wait();
}

size_t Strand::stop() {
  size_t discarded = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (abandoned_) return 0;  // nothing to wait for: its task does not return
  }
  if (mode_ == Mode::kPooled) {
    std::unique_lock<std::mutex> lock(mutex_);
    stopping_ = true;
    discarded = queue_.size();
    queue_.clear();
    // The running task finishes, and the executor must let go of this strand
    // before it may be destroyed (unless stop() comes from that very task).
    if (!(running_ && running_on_ == std::this_thread::get_id()))
      cv_.wait(lock, [this] { return !running_ && !scheduled_; });
    return discarded;
  }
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

size_t Strand::abandon() {
  std::lock_guard<std::mutex> lock(mutex_);
  stopping_ = true;
  abandoned_ = true;
  const size_t discarded = queue_.size();
  queue_.clear();
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.detach();
  return discarded;
}

std::thread::id Strand::running_thread() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (mode_ == Mode::kPooled) return running_ ? running_on_ : std::thread::id();
  return mode_ == Mode::kThreaded ? thread_.get_id() : std::thread::id();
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
