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

TEST(PooledStrand, EachStrandRunsInOrderAndNeverConcurrentlyOnManyWorkers) {
  Executor executor(4);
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

}  // namespace
}  // namespace earmag::host
