// kernels/parallel.h: every task runs exactly once, the chunking is the documented one, the
// thread budget bounds the concurrency, and two tasks do run at the same time (with a budget of
// two). Under ThreadSanitizer the same tests run on its std::thread backend.
#include "kernels/parallel.h"

#include <atomic>
#include <chrono>
#include <cstddef>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

TEST(ParallelTasks, RunsEveryTaskOnce) {
  for (std::size_t tasks : {0u, 1u, 2u, 3u, 257u}) {
    std::vector<std::atomic<int>> calls(tasks);
    parallel_tasks(tasks, [&](std::size_t i) { calls[i].fetch_add(1); });
    for (std::size_t i = 0; i < tasks; ++i) EXPECT_EQ(calls[i].load(), 1) << tasks << " tasks, task " << i;
  }
}

TEST(ParallelChunks, ChunksAreTheDocumentedRanges) {
  const std::size_t n = 1000;
  for (int threads : {1, 2, 3}) {
    for (std::size_t tasks : {1u, 7u, 64u}) {
      std::vector<std::size_t> begin(tasks, n + 1), end(tasks, n + 1);
      parallel_chunks(n, tasks, Parallelism{threads}, [&](std::size_t t, std::size_t b, std::size_t e) {
        begin[t] = b;
        end[t] = e;
      });
      for (std::size_t t = 0; t < tasks; ++t) {
        EXPECT_EQ(begin[t], n * t / tasks);
        EXPECT_EQ(end[t], n * (t + 1) / tasks);
      }
    }
  }
}

TEST(ParallelFor, EachIndexOnceAtMostThreadsAtATime) {
  for (int threads : {1, 2, 3}) {
    const std::size_t n = 5000;
    std::vector<int> calls(n, 0);  // each index written by one task only: a race TSan would see
    std::atomic<int> running{0};
    std::atomic<int> most{0};
    parallel_chunks(n, 48, Parallelism{threads}, [&](std::size_t, std::size_t b, std::size_t e) {
      const int now = running.fetch_add(1) + 1;
      for (int seen = most.load(); now > seen && !most.compare_exchange_weak(seen, now);) {
      }
      for (std::size_t i = b; i < e; ++i) ++calls[i];
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      running.fetch_sub(1);
    });
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(calls[i], 1) << threads << " threads, index " << i;
    EXPECT_LE(most.load(), threads);
  }
}

// Two tasks with a budget of two wait for each other: this only finishes if they run at the
// same time, on two threads. The deadline keeps a serial backend from hanging the test.
TEST(ParallelChunks, TwoThreadsRunTogether) {
  std::atomic<int> arrived{0};
  std::atomic<bool> met[2] = {false, false};
  parallel_chunks(2, 2, Parallelism{2}, [&](std::size_t t, std::size_t, std::size_t) {
    arrived.fetch_add(1);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (arrived.load() < 2 && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
    met[t] = arrived.load() == 2;
  });
  EXPECT_TRUE(met[0].load());
  EXPECT_TRUE(met[1].load());
}

}  // namespace
}  // namespace insitu
