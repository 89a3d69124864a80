// Pooled strands on a shared executor keep the strand contract: each strand's
// tasks run one at a time and in order, however many workers there are; a
// full strand refuses; stop() waits for the running task and lets the strand
// go; a busy strand does not starve the others; run_sync returns after its task.
#include "host/executor.h"
#include "host/strand.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

namespace earmag::host {
namespace {

using namespace std::chrono_literals;

bool wait_until(const std::function<bool()>& cond, std::chrono::milliseconds timeout = 5000ms) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (cond()) return true;
    std::this_thread::sleep_for(1ms);
  }
  return cond();
}

class PooledStrandOrder : public ::testing::TestWithParam<int> {};

// With and without wake-up coalescing (a worker dozing 1 ms between looks).
TEST_P(PooledStrandOrder, EachStrandRunsInOrderAndNeverConcurrentlyOnManyWorkers) {
  Executor executor(4, std::chrono::microseconds(GetParam()));
  constexpr int kStrands = 6, kTasks = 2000;
  std::vector<std::unique_ptr<Strand>> strands;
  std::vector<std::vector<int>> seen(kStrands);
  std::vector<std::atomic<int>> inside(kStrands);
  std::atomic<bool> overlapped{false};
  for (int s = 0; s < kStrands; ++s)
    strands.push_back(std::make_unique<Strand>(kTasks, Strand::Mode::kPooled, &executor));
  // Two producer threads per strand would break order; one producer per strand
  // posting from several threads at once is what DDS and timers do.
  std::vector<std::thread> producers;
  for (int s = 0; s < kStrands; ++s)
    producers.emplace_back([&, s] {
      for (int i = 0; i < kTasks; ++i)
        ASSERT_TRUE(strands[s]->post([&, s, i] {
          if (inside[s].fetch_add(1) != 0) overlapped = true;
          seen[s].push_back(i);
          inside[s].fetch_sub(1);
        }));
    });
  for (auto& t : producers) t.join();
  ASSERT_TRUE(wait_until([&] {
    for (auto& s : strands)
      if (s->pending() > 0) return false;
    return true;
  }));
  for (auto& s : strands) s->stop();
  EXPECT_FALSE(overlapped);
  for (int s = 0; s < kStrands; ++s) {
    ASSERT_EQ(seen[s].size(), static_cast<size_t>(kTasks)) << s;
    for (int i = 0; i < kTasks; ++i) ASSERT_EQ(seen[s][i], i) << "strand " << s;
  }
}

INSTANTIATE_TEST_SUITE_P(Coalescing, PooledStrandOrder, ::testing::Values(0, 1000),
                         [](const ::testing::TestParamInfo<int>& p) { return "coalesce_" + std::to_string(p.param) + "us"; });

TEST(PooledStrand, AFullStrandRefusesAndStopDiscardsWhatIsLeft) {
  Executor executor(1);
  Strand strand(3, Strand::Mode::kPooled, &executor);
  std::atomic<bool> release{false};
  std::atomic<int> ran{0};
  ASSERT_TRUE(strand.post([&] {
    while (!release) std::this_thread::sleep_for(1ms);
    ++ran;
  }));
  ASSERT_TRUE(wait_until([&] { return strand.pending() == 0; }));  // the first is running
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(strand.post([&] { ++ran; }));
  EXPECT_FALSE(strand.post([&] { ++ran; }));  // bound reached
  std::thread releaser([&] {
    std::this_thread::sleep_for(50ms);
    release = true;
  });
  // stop() waits for the running task, discards the three queued ones.
  EXPECT_EQ(strand.stop(), 3u);
  EXPECT_EQ(ran.load(), 1);
  releaser.join();
  EXPECT_FALSE(strand.post([&] { ++ran; }));
}

TEST(PooledStrand, ABusyStrandDoesNotStarveTheOthers) {
  Executor executor(1);
  Strand busy(100000, Strand::Mode::kPooled, &executor), quiet(16, Strand::Mode::kPooled, &executor);
  std::atomic<int> busy_done{0};
  std::atomic<int> busy_done_when_quiet_ran{-1};
  for (int i = 0; i < 20000; ++i)
    ASSERT_TRUE(busy.post([&] {
      std::this_thread::sleep_for(std::chrono::microseconds(5));
      ++busy_done;
    }));
  ASSERT_TRUE(quiet.post([&] { busy_done_when_quiet_ran = busy_done.load(); }));
  ASSERT_TRUE(wait_until([&] { return busy_done_when_quiet_ran.load() >= 0; }, 20000ms));
  // The quiet strand waited for at most a budget or two of the busy one's tasks.
  EXPECT_LT(busy_done_when_quiet_ran.load(), 1000);
  busy.stop();
  quiet.stop();
}

TEST(PooledStrand, RunSyncRunsOnTheStrandAndReturnsAfterIt) {
  Executor executor(2);
  Strand strand(8, Strand::Mode::kPooled, &executor);
  std::atomic<int> order{0};
  int first = 0, synced = 0;
  ASSERT_TRUE(strand.post([&] {
    std::this_thread::sleep_for(20ms);
    first = ++order;
  }));
  strand.run_sync([&] { synced = ++order; });
  EXPECT_EQ(first, 1);
  EXPECT_EQ(synced, 2);
  strand.stop();
  int after = 0;
  strand.run_sync([&] { after = 1; });  // a stopped strand runs it on the caller
  EXPECT_EQ(after, 1);
}

// Posts `n` tasks `gap` apart after a first one has run; returns the wake-ups
// they cost the executor. Every task must run.
uint64_t wakeups_for_a_stream(Executor& executor, int n, std::chrono::microseconds gap) {
  Strand strand(1024, Strand::Mode::kPooled, &executor);
  std::atomic<int> ran{0};
  EXPECT_TRUE(strand.post([&] { ++ran; }));
  EXPECT_TRUE(wait_until([&] { return ran.load() == 1; }));
  const uint64_t before = executor.wakeups();
  for (int i = 0; i < n; ++i) {
    EXPECT_TRUE(strand.post([&] { ++ran; }));
    std::this_thread::sleep_for(gap);
  }
  EXPECT_TRUE(wait_until([&] { return ran.load() == n + 1; })) << ran.load() << " of " << n + 1 << " ran";
  const uint64_t cost = executor.wakeups() - before;
  strand.stop();
  return cost;
}

TEST(Coalescing, TasksArrivingWhileAWorkerDozesCostNoWakeUp) {
  // A stream 2 ms apart: without coalescing the worker sleeps between tasks
  // and every one wakes it; dozing 50 ms, it finds them when it looks again.
  Executor woken(1), dozing(1, std::chrono::milliseconds(50));
  EXPECT_GE(wakeups_for_a_stream(woken, 20, 2ms), 15u);
  // One wake-up at most per 50 ms doze that found nothing (a stalled test thread).
  EXPECT_LE(wakeups_for_a_stream(dozing, 20, 2ms), 2u);
}

TEST(Coalescing, AfterAQuietDozeTheNextTaskWakesAWorkerAtOnce) {
  // The doze (20 ms) ends with nothing found: the worker waits to be woken, so
  // the next task does not wait for a look that is not coming.
  Executor executor(1, std::chrono::milliseconds(20));
  Strand strand(16, Strand::Mode::kPooled, &executor);
  std::atomic<int> ran{0};
  ASSERT_TRUE(strand.post([&] { ++ran; }));
  ASSERT_TRUE(wait_until([&] { return ran.load() == 1; }));
  std::this_thread::sleep_for(200ms);
  const uint64_t before = executor.wakeups();
  ASSERT_TRUE(strand.post([&] { ++ran; }));
  ASSERT_TRUE(wait_until([&] { return ran.load() == 2; }));
  EXPECT_EQ(executor.wakeups() - before, 1u);
  strand.stop();
}

TEST(Coalescing, ABlockedStageDoesNotHoldUpTheOthers) {
  // Two workers: one is held inside a task that blocks; work for other strands
  // still runs on the second, whether it finds it dozing or is woken for it.
  Executor executor(2, std::chrono::milliseconds(5));
  Strand blocked(16, Strand::Mode::kPooled, &executor), other(1024, Strand::Mode::kPooled, &executor);
  std::atomic<bool> release{false};
  std::atomic<int> ran{0};
  ASSERT_TRUE(blocked.post([&] {
    while (!release) std::this_thread::sleep_for(1ms);
  }));
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(other.post([&] { ++ran; }));
    std::this_thread::sleep_for(std::chrono::microseconds(i % 2 == 0 ? 100 : 8000));
  }
  EXPECT_TRUE(wait_until([&] { return ran.load() == 50; })) << ran.load() << " of 50 ran";
  release = true;
  blocked.stop();
  other.stop();
}

}  // namespace
}  // namespace earmag::host
