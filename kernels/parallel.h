#pragma once
/// @file
/// Bounded, deterministic data parallelism on std::execution (libstdc++ runs it on oneTBB; this
/// code never names TBB). The thread budget is an explicit argument, not a global.

#include <algorithm>
#include <cstddef>
#include <execution>
#include <numeric>
#include <vector>

namespace insitu {

/// How many tasks a kernel may run at once (`--threads`); 1 runs on the calling thread.
struct Parallelism {
  int threads = 2;
};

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
  std::vector<std::size_t> ids(std::min(tasks, wave));
  for (std::size_t first = 0; first < tasks; first += wave) {
    const std::size_t count = std::min(wave, tasks - first);
    ids.resize(count);
    std::iota(ids.begin(), ids.end(), first);
    std::for_each(std::execution::par, ids.begin(), ids.end(), run);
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
