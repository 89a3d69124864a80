// The worker threads a host's strands run on.
//
// Why: a thread per plugin instance cost a thread hand-off per instance per
// sample — the DDS thread woke raw/mag's three readers, each woke for
// microseconds, and the futex wake-ups were most of a busy host's CPU time
// (perf on 100 simulated users: ~40 % in the scheduler). Strands now share a
// small pool: a sample fanned out to three stages wakes one worker at most, and
// what the stages publish to each other is picked up by a worker already
// awake. Each strand still runs one task at a time, in order, so a plugin is
// never re-entered (strand.h); a strand with more work goes to the back of
// the queue after a budget of tasks, so a busy stage cannot starve the rest.
//
// host.workers sets the pool's size (docs/configuration.md, default 2): one
// worker is the cheapest; two let the rest of the host go on while one stage
// is slow or blocked. A worker stuck in a plugin that never returns is given
// up (replace_worker: the host's watchdog, host.watchdog_s): detached, and a
// new one takes its place, so the pool keeps its size. The workers share the
// executor's state by shared_ptr, so a given-up worker that does return later
// finds it still there, sees it stopping or carries on.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace earmag::host {

class Strand;

class Executor {
 public:
  explicit Executor(size_t threads);
  ~Executor();  // joins; every strand must have stopped first
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  // Queues a strand that has tasks and is not queued yet (Strand calls this).
  void schedule(Strand* strand);
  size_t threads() const;
  // Gives up the worker running on thread `stuck` (it is inside a plugin call
  // that does not return) and starts another. false when no worker runs there.
  bool replace_worker(std::thread::id stuck);

 private:
  struct Shared {
    std::mutex mutex;
    std::condition_variable cv;
    std::deque<Strand*> ready;
    size_t idle = 0;
    bool stopping = false;
  };
  static void loop(const std::shared_ptr<Shared>& s);
  std::shared_ptr<Shared> s_ = std::make_shared<Shared>();
  mutable std::mutex threads_mutex_;  // guards threads_
  std::vector<std::thread> threads_;
};

}  // namespace earmag::host
