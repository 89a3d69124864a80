// A strand: runs tasks one at a time, in order, on its own thread.
//
// Each plugin instance has one, which is how the host guarantees a plugin
// author never needs a mutex: DDS callbacks from any thread, timers and
// lifecycle calls all become tasks on the instance's strand. The queue is
// bounded; a full queue refuses the task and the caller counts the drop.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace earmag::host {

class Strand {
 public:
  using Task = std::function<void()>;

  explicit Strand(size_t capacity);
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
  size_t pending() const;

 private:
  void loop();

  const size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Task> queue_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace earmag::host
