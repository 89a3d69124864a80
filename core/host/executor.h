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
//
// Wake-up coalescing (host.wake_coalesce_us, default 1 ms): even one wake-up
// per sample was still the largest cost a null_sink host added to DDS's own —
// at 20,000 samples/s a worker drained its strand in a few microseconds, went
// back to sleep, and the next sample's futex wake and context switch cost
// more than the sample (perf, 100 users: pthread_cond_signal and the
// scheduler ~25 % of the host). A worker that has just run work now dozes: it
// waits `coalesce` and looks again, and what is scheduled meanwhile costs no
// wake-up at all, only up to `coalesce` of latency. One worker dozes at a
// time; a doze that finds nothing ends in a plain wait, so an idle host wakes
// for nothing and the first sample after a quiet spell is not delayed. Work
// scheduled while the dozer is busy wakes a waiting worker as before, and a
// worker that takes a strand while more are ready passes a wake-up on, so a
// slow stage still does not hold up the others. Measured: docs/performance.md
// ("Wake-up coalescing").
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace earmag::host {

class Strand;

class Executor {
 public:
  // coalesce: how long a sample may wait for a worker that is dozing (see
  // loop()); zero wakes a worker for every strand scheduled.
  explicit Executor(size_t threads, std::chrono::microseconds coalesce = std::chrono::microseconds(0));
  ~Executor();  // joins; every strand must have stopped first
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  // Queues a strand that has tasks and is not queued yet (Strand calls this).
  void schedule(Strand* strand);
  size_t threads() const;
  // Wake-ups sent to waiting workers so far (the cost coalescing saves).
  uint64_t wakeups() const;
  // Gives up the worker running on thread `stuck` (it is inside a plugin call
  // that does not return) and starts another. false when no worker runs there.
  bool replace_worker(std::thread::id stuck);

 private:
  struct Shared {
    std::mutex mutex;
    std::condition_variable cv;
    std::deque<Strand*> ready;
    size_t idle = 0;       // workers waiting for a notify
    size_t signalled = 0;  // notifies sent that no worker has woken for yet
    bool dozing = false;   // one worker waits with a timeout and will look again
    bool stopping = false;
    std::chrono::microseconds coalesce{0};
    uint64_t wakeups = 0;
  };
  static void loop(const std::shared_ptr<Shared>& s);
  // Under s.mutex: wakes one waiting worker unless one is already on its way.
  static bool wake_one_locked(Shared& s);
  std::shared_ptr<Shared> s_ = std::make_shared<Shared>();
  mutable std::mutex threads_mutex_;  // guards threads_
  std::vector<std::thread> threads_;
};

}  // namespace earmag::host
