// SBIC-PRM (stages/sbic_prm.h): roadmap build, incremental update after a scan, and the
// rebuild from scratch that the update replaces, with a synthetic status oracle that costs what
// the real map checker costs per configuration (~3 us: kernels/arm_map_check.h is 2-5 us).
//
// The C-space: the UR5e's sampling box [-pi, pi]^6 with 24 random slabs (each bounded along two
// joints, half-width 0.35-0.9 rad, unbounded along the others; 30 % truly occupied). All start
// unknown, as the map before the first scans; a "scan" reveals 3 of them (a part of the space).
// The oracle spins until 3 us have passed since the call began, so the times are those of a real
// checker of that cost, and oracle calls are counted.
//
//  - BM_Build/threads/check_ns: build() of the paper's 6000-sample roadmap (issue 5 budget:
//    2 s); check_ns 0 shows the roadmap's own overhead.
//  - BM_UpdateVsRebuild/threads: per iteration, a fresh build (untimed), the reveal, then
//    update() and, on the same revealed map, a build from scratch; both timed in the same
//    iteration (same machine load). Counters: update_ms (budget 200 ms), rebuild_ms and
//    rebuild_over_update = rebuild_ms / update_ms, with the oracle calls of each.
//  - BM_PathSearchThenSimplify: on the built roadmap with every slab revealed, 16 paths
//    between nodes of the largest component as the path_search stage makes one (Dijkstra, then
//    the path checked again against the map at 1 degree steps), and then shortened as the
//    simplify stage does (stages/path_simplify.h), each timed in the same iteration. Counters:
//    search_ms and simplify_ms per path, simplify_over_search, and length_ratio (the
//    simplified paths' length over the roadmap's).

#include <atomic>
#include <chrono>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "stages/path_search.h"
#include "stages/path_simplify.h"
#include "stages/sbic_prm.h"

namespace insitu {
namespace {

struct CBox {
  JointVector lo{};
  JointVector hi{};
  bool true_occupied = false;
};

class CostlyBoxOracle : public ConfigOracle {
 public:
  CostlyBoxOracle(std::vector<CBox> boxes, std::chrono::nanoseconds cost)
      : boxes_(std::move(boxes)), revealed_(boxes_.size(), 0), cost_(cost) {}

  ConfigCheck check(const JointVector& q) const override {
    const auto start = std::chrono::steady_clock::now();
    calls_.fetch_add(1, std::memory_order_relaxed);
    ConfigCheck result;
    std::int64_t unknown = ConfigCheck::kNone;
    for (std::size_t i = 0; i < boxes_.size(); ++i) {
      bool inside = true;
      for (int j = 0; j < 6 && inside; ++j) inside = q[j] >= boxes_[i].lo[j] && q[j] <= boxes_[i].hi[j];
      if (!inside) continue;
      if (revealed_[i] && boxes_[i].true_occupied) {
        result = {ConfigStatus::kCollision, static_cast<std::int64_t>(i)};
        unknown = ConfigCheck::kNone;
        break;
      }
      if (!revealed_[i] && unknown == ConfigCheck::kNone) unknown = static_cast<std::int64_t>(i);
    }
    if (unknown != ConfigCheck::kNone) result = {ConfigStatus::kUnknown, unknown};
    while (std::chrono::steady_clock::now() - start < cost_) {
    }
    return result;
  }

  bool witness_changed(const ConfigCheck& check) const override {
    return check.status == ConfigStatus::kUnknown && check.witness >= 0 &&
           revealed_[static_cast<std::size_t>(check.witness)] != 0;
  }

  void reveal(std::size_t i) { revealed_[i] = 1; }
  std::size_t calls() const { return calls_.load(); }

 private:
  std::vector<CBox> boxes_;
  std::vector<std::uint8_t> revealed_;
  std::chrono::nanoseconds cost_;
  mutable std::atomic<std::size_t> calls_{0};
};

std::vector<CBox> slabs(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> centre(-kPi, kPi);
  std::uniform_real_distribution<double> half_width(0.35, 0.9);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_int_distribution<int> joint(0, 5);
  std::vector<CBox> boxes(24);
  for (CBox& box : boxes) {
    box.lo.fill(-10.0);
    box.hi.fill(10.0);
    const int j0 = joint(rng);
    int j1 = joint(rng);
    while (j1 == j0) j1 = joint(rng);
    for (int j : {j0, j1}) {
      const double c = centre(rng), w = half_width(rng);
      box.lo[j] = c - w;
      box.hi[j] = c + w;
    }
    box.true_occupied = unit(rng) < 0.3;
  }
  return boxes;
}

RobotConfig ur5e() {
  RobotConfig robot;
  robot_preset("ur5e", &robot);
  return robot;
}

constexpr std::chrono::nanoseconds kCheckCost{3000};
constexpr std::size_t kRevealed[] = {0, 1, 2};

double ms_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

void BM_Build(benchmark::State& state) {
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  const CostlyBoxOracle oracle(slabs(1), std::chrono::nanoseconds(state.range(1)));
  const SbicPrmConfig config;  // the paper's 6000 samples, k = 10, 1 degree
  RoadmapStats stats;
  int nodes = 0;
  std::size_t edges = 0, unknown_samples = 0, unknown_edges = 0;
  for (auto _ : state) {
    SbicPrm prm(ur5e(), config);
    stats = prm.build(oracle, parallelism);
    nodes = prm.num_nodes();
    edges = prm.num_free_edges();
    unknown_samples = prm.num_unknown_samples();
    unknown_edges = prm.num_unknown_edges();
  }
  state.counters["nodes"] = nodes;
  state.counters["free_edges"] = static_cast<double>(edges);
  state.counters["unknown_samples"] = static_cast<double>(unknown_samples);
  state.counters["unknown_edges"] = static_cast<double>(unknown_edges);
  state.counters["pairs_checked"] = static_cast<double>(stats.edges_new);
  state.counters["oracle_calls"] = static_cast<double>(stats.config_checks);
}
BENCHMARK(BM_Build)
    ->ArgNames({"threads", "check_ns"})
    ->Args({1, kCheckCost.count()})
    ->Args({2, kCheckCost.count()})
    ->Args({1, 0})  // the roadmap's own work: sampling, GNAT, interpolation, bookkeeping
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

void BM_UpdateVsRebuild(benchmark::State& state) {
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  const SbicPrmConfig config;
  double update_ms = 0.0, rebuild_ms = 0.0;
  RoadmapStats update_stats, rebuild_stats;
  int nodes_before = 0, nodes_after = 0;
  for (auto _ : state) {
    state.PauseTiming();
    CostlyBoxOracle oracle(slabs(1), kCheckCost);
    SbicPrm prm(ur5e(), config);
    prm.build(oracle, parallelism);
    nodes_before = prm.num_nodes();
    for (std::size_t i : kRevealed) oracle.reveal(i);
    state.ResumeTiming();

    auto start = std::chrono::steady_clock::now();
    update_stats = prm.update(oracle, parallelism);
    update_ms += ms_since(start);
    nodes_after = prm.num_nodes();

    start = std::chrono::steady_clock::now();
    SbicPrm scratch(ur5e(), config);
    rebuild_stats = scratch.build(oracle, parallelism);
    rebuild_ms += ms_since(start);
    benchmark::DoNotOptimize(scratch.num_nodes());
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["update_ms"] = update_ms / n;
  state.counters["rebuild_ms"] = rebuild_ms / n;
  state.counters["rebuild_over_update"] = rebuild_ms / update_ms;
  state.counters["nodes_before"] = nodes_before;
  state.counters["nodes_after"] = nodes_after;
  state.counters["update_rechecked_samples"] = static_cast<double>(update_stats.samples_checked);
  state.counters["update_rechecked_edges"] = static_cast<double>(update_stats.edges_rechecked);
  state.counters["update_new_pairs"] = static_cast<double>(update_stats.edges_new);
  state.counters["update_oracle_calls"] = static_cast<double>(update_stats.config_checks);
  state.counters["rebuild_oracle_calls"] = static_cast<double>(rebuild_stats.config_checks);
}
BENCHMARK(BM_UpdateVsRebuild)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_PathSearchThenSimplify(benchmark::State& state) {
  CostlyBoxOracle oracle(slabs(1), kCheckCost);
  for (std::size_t i = 0; i < 24; ++i) oracle.reveal(i);
  const SbicPrmConfig config;
  SbicPrm prm(ur5e(), config);
  prm.build(oracle, Parallelism{2});
  // The largest component's nodes, 16 pairs of them spread over it.
  std::vector<int> largest;
  for (int n = 0; n < prm.num_nodes(); n += 97) {
    std::vector<int> c = prm.component(n);
    if (c.size() > largest.size()) largest = std::move(c);
  }
  std::vector<std::pair<int, int>> pairs;
  for (std::size_t k = 0; k < 16 && largest.size() > 1; ++k)
    pairs.emplace_back(largest[(k * 7919) % largest.size()], largest[(k * 104729 + 13) % largest.size()]);
  double search_ms = 0, simplify_ms = 0, before = 0, after = 0;
  for (auto _ : state) {
    for (const auto& [a, b] : pairs) {
      auto start = std::chrono::steady_clock::now();
      const PathResult found = prm.shortest_path(a, b);
      const bool free = path_is_free(found.waypoints_rad, oracle, config.max_step_rad);
      search_ms += ms_since(start);
      benchmark::DoNotOptimize(free);
      start = std::chrono::steady_clock::now();
      const SimplifyResult r = simplify_path(found.waypoints_rad, ur5e(), oracle, config.max_step_rad, 1);
      simplify_ms += ms_since(start);
      before += r.length_before_rad;
      after += r.length_after_rad;
    }
  }
  const double n = static_cast<double>(state.iterations() * pairs.size());
  state.counters["search_ms"] = search_ms / n;
  state.counters["simplify_ms"] = simplify_ms / n;
  state.counters["simplify_over_search"] = simplify_ms / search_ms;
  state.counters["length_ratio"] = after / before;
  state.counters["paths"] = static_cast<double>(pairs.size());
}
BENCHMARK(BM_PathSearchThenSimplify)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
