// Does std::execution::par really run on several cores here (libstdc++ on oneTBB)? A CPU-bound
// transform_reduce over 10^7 doubles, sequential against parallel, with the speed-up and the
// number of distinct threads that took part; plus the Scheduler's own overhead per run.
//
// Run: build/bin/parallel_bench   (wall-clock times: every benchmark uses real time)

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ctime>
#include <execution>
#include <functional>
#include <mutex>
#include <numeric>
#include <set>
#include <thread>
#include <vector>

#include <time.h>  // clock_gettime(CLOCK_THREAD_CPUTIME_ID): POSIX

#include <benchmark/benchmark.h>

#include "pipeline/dag.h"
#include "pipeline/scheduler.h"

namespace {

constexpr std::size_t kElements = 10'000'000;

const std::vector<double>& input() {
  static const std::vector<double> x = [] {
    std::vector<double> v(kElements);
    for (std::size_t i = 0; i < kElements; ++i) v[i] = static_cast<double>(i % 1000) * 1e-3;
    return v;
  }();
  return x;
}

// Transcendental calls make each element cost ~20 ns of arithmetic against 8 bytes of memory
// traffic, so the loop measures cores, not memory bandwidth.
inline double work(double v) { return std::sqrt(v + 1.0) * std::sin(v) + std::cos(0.5 * v); }

template <class Policy>
double reduce(Policy&& policy, const std::vector<double>& x) {
  return std::transform_reduce(policy, x.begin(), x.end(), 0.0, std::plus<>{}, work);
}

// One untimed parallel pass that records each thread the first time it transforms an element
// in this pass (the per-element cost is one thread_local compare; the lock is taken once per
// thread).
struct ParPass {
  double sum = 0.0;
  int threads = 0;
};
ParPass par_pass_recording_threads(const std::vector<double>& x) {
  static std::atomic<int> passes{0};
  static thread_local int seen_in_pass = -1;
  const int pass = ++passes;
  std::mutex mutex;
  std::set<std::thread::id> ids;
  ParPass result;
  result.sum = std::transform_reduce(std::execution::par, x.begin(), x.end(), 0.0, std::plus<>{},
                                     [&](double v) {
                                       if (seen_in_pass != pass) {
                                         seen_in_pass = pass;
                                         std::lock_guard lock(mutex);
                                         ids.insert(std::this_thread::get_id());
                                       }
                                       return work(v);
                                     });
  result.threads = static_cast<int>(ids.size());
  return result;
}

// CPU time of the calling thread alone.
double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

std::uint64_t bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

void BM_transform_reduce_seq(benchmark::State& state) {
  const auto& x = input();
  for (auto _ : state) benchmark::DoNotOptimize(reduce(std::execution::seq, x));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kElements));
}
BENCHMARK(BM_transform_reduce_seq)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_transform_reduce_par(benchmark::State& state) {
  const auto& x = input();
  for (auto _ : state) benchmark::DoNotOptimize(reduce(std::execution::par, x));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kElements));

  // Outside the timed loop: how many threads took part, and is the parallel sum the same
  // bit for bit from pass to pass (oneTBB splits the range dynamically)?
  int threads_seen = 0;
  std::set<std::uint64_t> sums;
  for (int pass = 0; pass < 5; ++pass) {
    const ParPass p = par_pass_recording_threads(x);
    threads_seen = std::max(threads_seen, p.threads);
    sums.insert(bits(p.sum));
  }
  const double seq = reduce(std::execution::seq, x);
  const double par = reduce(std::execution::par, x);
  state.counters["threads_seen"] = threads_seen;
  state.counters["hw_concurrency"] = std::thread::hardware_concurrency();
  state.counters["distinct_par_sums_of_5"] = static_cast<double>(sums.size());
  state.counters["par_vs_seq_rel_diff"] = std::abs(par - seq) / std::abs(seq);
}
BENCHMARK(BM_transform_reduce_par)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

// seq and par back to back in every iteration, so both see the same load from whatever else
// runs on the machine; speedup = total seq time / total par time. par_cpu_per_wall is the
// process CPU time of the par runs over their wall time: above 1 only if more than one core
// worked at once (it measures the cores actually granted, even on a loaded machine).
// caller_share_of_par_cpu is the calling thread's CPU time over the process's in the par runs:
// ~1/threads when the work is split evenly, 1 if par ran serially; unlike the speed-up it does
// not depend on what else the machine is running.
void BM_par_speedup_over_seq(benchmark::State& state) {
  using Clock = std::chrono::steady_clock;
  const auto& x = input();
  Clock::duration seq_time{}, par_time{};
  std::clock_t par_cpu = 0;
  double par_caller_cpu_ms = 0.0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    benchmark::DoNotOptimize(reduce(std::execution::seq, x));
    const auto t1 = Clock::now();
    const std::clock_t c1 = std::clock();  // process CPU time, all threads
    const double caller1 = thread_cpu_ms();
    benchmark::DoNotOptimize(reduce(std::execution::par, x));
    par_caller_cpu_ms += thread_cpu_ms() - caller1;
    const std::clock_t c2 = std::clock();
    const auto t2 = Clock::now();
    seq_time += t1 - t0;
    par_time += t2 - t1;
    par_cpu += c2 - c1;
  }
  const auto ms = [](Clock::duration d) {
    return std::chrono::duration<double, std::milli>(d).count();
  };
  const double n = static_cast<double>(state.iterations());
  state.counters["seq_ms"] = ms(seq_time) / n;
  state.counters["par_ms"] = ms(par_time) / n;
  state.counters["speedup"] = ms(seq_time) / ms(par_time);
  const double par_cpu_ms = 1e3 * static_cast<double>(par_cpu) / CLOCKS_PER_SEC;
  state.counters["par_cpu_per_wall"] = par_cpu_ms / ms(par_time);
  state.counters["caller_share_of_par_cpu"] = par_caller_cpu_ms / par_cpu_ms;
}
BENCHMARK(BM_par_speedup_over_seq)->Unit(benchmark::kMillisecond)->UseRealTime();

// The Scheduler's cost per run: a diamond of four empty stages, argument = worker threads.
class EmptyStage final : public insitu::Stage {
 public:
  EmptyStage(std::string name, std::vector<std::string> reads, std::vector<std::string> writes)
      : name_(std::move(name)), reads_(std::move(reads)), writes_(std::move(writes)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override { return reads_; }
  std::vector<std::string> writes() const override { return writes_; }
  void run(insitu::BufferStore&) override {}

 private:
  std::string name_;
  std::vector<std::string> reads_, writes_;
};

void BM_scheduler_diamond_overhead(benchmark::State& state) {
  EmptyStage a("a", {}, {"x"}), b("b", {"x"}, {"y"}), c("c", {"x"}, {"z"}),
      d("d", {"y", "z"}, {});
  const insitu::StageGraph graph({&a, &b, &c, &d});
  insitu::BufferStore store;
  for (const char* name : {"x", "y", "z"}) store.emplace(insitu::BufferKey<int>{name}, 0);
  insitu::Scheduler scheduler(insitu::Parallelism{static_cast<int>(state.range(0))});
  for (auto _ : state) benchmark::DoNotOptimize(scheduler.run(graph, store));
}
BENCHMARK(BM_scheduler_diamond_overhead)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
