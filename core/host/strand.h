// A strand: runs tasks one at a time, in order.
//
// Each plugin instance has one, which is how the host guarantees a plugin
// author never needs a mutex: DDS callbacks from any thread, timers and
// lifecycle calls all become tasks on the instance's strand. The queue is
// bounded; a full queue refuses the task and the caller counts the drop.
//
// A threaded strand (Mode::kThreaded) has a thread of its own. A pooled one
// (Mode::kPooled) runs on the host's Executor (executor.h): same order, same
// one-at-a-time guarantee, without a thread hand-off per task per strand.
//
// Lockstep replay needs the opposite: every task run at once, on the caller's
// thread, so a replay is one deterministic sequence of calls. An inline
// strand (Mode::kInline) has no thread: post() runs the task before it
// returns (a task posted from inside a running task waits until that one is
// done, so a plugin is still never re-entered) and never refuses one.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace earmag::host {

class Executor;

class Strand {
 public:
  using Task = std::function<void()>;

  enum class Mode { kThreaded, kInline, kPooled };
  // executor: required for kPooled, ignored otherwise; must outlive the strand.
  explicit Strand(size_t capacity, Mode mode = Mode::kThreaded, Executor* executor = nullptr);
  ~Strand();  // stops and joins; pending tasks are discarded
  Strand(const Strand&) = delete;
  Strand& operator=(const Strand&) = delete;

  // Queues a task; false if the queue is full or the strand is stopped.
  bool post(Task task);
  // Runs fn on the strand and waits for it (never call from the strand itself).
  void run_sync(const Task& fn);
  // Stops accepting tasks, finishes the running one, discards the rest; returns
  // how many were discarded.
  size_t stop();
  // For a task that will not return (a hung plugin call, found by the host's
  // watchdog): stops accepting and discards the queue like stop(), but waits
  // for nothing; a threaded strand's thread is detached. The strand must then
  // outlive that task, so its owner leaks it. Returns how many were discarded.
  size_t abandon();
  size_t pending() const;
  // The thread running a task now (default id when none, or inline).
  std::thread::id running_thread() const;

  // Executor side (kPooled): runs up to a budget of tasks, then schedules the
  // strand again if tasks are left.
  void run_scheduled();

 private:
  // Queues a task (the lock held); true when the caller must schedule the strand.
  bool enqueue_locked(Task task);
  void wake(bool schedule);
  void loop();
  void drain_inline();
  static void run_task(const Task& task);

  const size_t capacity_;
  const Mode mode_;
  bool draining_ = false;  // inline mode: a task is running on the caller's thread
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Task> queue_;
  bool stopping_ = false;
  std::thread thread_;
  // kPooled: queued on the executor, or running a task there (and on which thread).
  Executor* executor_ = nullptr;
  bool scheduled_ = false;
  bool running_ = false;
  std::thread::id running_on_;
  bool abandoned_ = false;
};

}  // namespace earmag::host
