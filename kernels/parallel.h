#pragma once
/// @file
/// Bounded, deterministic data parallelism on std::execution (libstdc++ runs it on oneTBB; this
/// code never names TBB). The thread budget is an explicit argument, not a global.

#include <algorithm>
#include <cstddef>
#include <execution>
#include <numeric>
#include <vector>

// GCC defines __SANITIZE_THREAD__ under -fsanitize=thread; clang says so through __has_feature.
#if defined(__SANITIZE_THREAD__)
#define INSITU_THREAD_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define INSITU_THREAD_SANITIZER 1
#endif
#endif

#if defined(INSITU_THREAD_SANITIZER)
#include <atomic>
#include <thread>
#endif

namespace insitu {

/// How many tasks a kernel may run at once (`--threads`); 1 runs on the calling thread.
struct Parallelism {
  int threads = 2;
};

/// Calls fn(i) for every i in [0, tasks), as many at once as the machine runs, and returns when
/// all have returned. Tasks must write disjoint outputs; which thread runs which task is not fixed.
/// This is the one place where work is handed to threads: std::execution::par (oneTBB under
/// libstdc++) in every build but a ThreadSanitizer one. libtbb is not instrumented, so TSan cannot
/// see its joins and would report every task's writes as racing with the caller's later reads;
/// under TSan the tasks run on std::thread workers instead, whose start and join it does see, so
/// the kernels' own data races (which are what the TSan tier is for) remain visible.
template <class Fn>
void parallel_tasks(std::size_t tasks, Fn&& fn) {
  if (tasks == 0) return;
  if (tasks == 1) {
    fn(std::size_t{0});
    return;
  }
#if defined(INSITU_THREAD_SANITIZER)
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t i = next.fetch_add(1); i < tasks; i = next.fetch_add(1)) fn(i);
  };
  const std::size_t workers =
      std::min<std::size_t>(tasks, std::max(2u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
#else
  std::vector<std::size_t> ids(tasks);
  std::iota(ids.begin(), ids.end(), std::size_t{0});
  std::for_each(std::execution::par, ids.begin(), ids.end(), [&](std::size_t i) { fn(i); });
#endif
}

/// Calls fn(task, begin, end) for `tasks` contiguous chunks of [0, n) (chunk t is
/// [n*t/tasks, n*(t+1)/tasks)). The chunking depends only on n and `tasks`, never on timing,
/// so a caller that writes per-task outputs and merges them in task order is deterministic at
/// any thread count. With parallelism.threads <= 1 the chunks run in order on this thread;
/// otherwise at most `parallelism.threads` run at once.
template <class Fn>
void parallel_chunks(std::size_t n, std::size_t tasks, Parallelism parallelism, Fn&& fn) {
  if (tasks == 0) return;
  auto run = [&](std::size_t t) { fn(t, n * t / tasks, n * (t + 1) / tasks); };
  if (parallelism.threads <= 1 || tasks == 1) {
    for (std::size_t t = 0; t < tasks; ++t) run(t);
    return;
  }
  // Waves of `threads` chunks bound the concurrency without any pool API.
  const std::size_t wave = static_cast<std::size_t>(parallelism.threads);
  for (std::size_t first = 0; first < tasks; first += wave) {
    parallel_tasks(std::min(wave, tasks - first), [&](std::size_t i) { run(first + i); });
  }
}

/// Calls fn(i) for every i in [0, n), split into `parallelism.threads` equal chunks.
template <class Fn>
void parallel_for(std::size_t n, Parallelism parallelism, Fn&& fn) {
  const std::size_t tasks = static_cast<std::size_t>(std::max(1, parallelism.threads));
  parallel_chunks(n, std::min(tasks, std::max<std::size_t>(n, 1)), parallelism,
                  [&](std::size_t, std::size_t begin, std::size_t end) {
                    for (std::size_t i = begin; i < end; ++i) fn(i);
                  });
}

}  // namespace insitu
