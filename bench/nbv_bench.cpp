// The modeling-NBV vote kernel (kernels/view_votes.h) on a real map and real targets, beside the
// brute-force reference, in the same program.
//
// Input: the bundled chair scene (datasets/scenes/chair.json) after its initial scan, as `insitu
// scan` perceives it: SimExecutor's scan from the home configuration (seed 1), then Perception
// (register, map update, integrate, targets). That gives the real workspace map (2.3 x 2.2 x
// 1.62 m at 2 cm, ~1M voxels) and ~3000 real targets; subsets of 500 / 1000 / 2000 are seeded
// random draws. The view space is ViewSpace::for_object(object_bbox, scanner): 4 spheres of
// 0.73 .. 1.03 m around the chair's box, the scanner's 45 degree FOV and 70 degree breakdown angle.
//
//  - BM_Votes/threads/targets: ViewVoter::vote() (the whole call: occluder summary of the map,
//    every target's cap, occlusion walks, the votes, the full 16.8 MB tensor written; the
//    orientation pattern table, built on a voter's first call, is built before timing).
//    targets 0 = all. Counters: targets, cap_pairs, visible_pairs, ms (mean per call).
//  - BM_Reference: the direct test of every (viewpoint, target) on 20 targets, once. Counter
//    ms_per_target, and ratio = its time per target / the kernel's at 1 thread with 2000 targets.
//  - BM_Speedup: 1 and 2 threads alternately on 2000 targets, so both see the same machine load;
//    counter speedup = median 1-thread time / median 2-thread time.
//  - BM_Select/percent/cap: select_viewpoints() on 2 threads and the reference's plain partial
//    sort, alternately, on the tensor of all the targets; counters ms, ms_reference (medians),
//    ratio, selected and identical (1 if both gave the same list).
//  - BM_Walks/threads: the two segment walks alternately on 2000 targets, the AVX-512 one
//    (ViewVoter's default where the CPU has it; BM_Votes and BM_Reference use the default) and
//    the portable scalar one; counters ms_vector, ms_scalar (medians), vector_over_scalar
//    (ms_scalar / ms_vector), vector_walk (1 if the CPU has the AVX-512 walk, else both are
//    the scalar one) and identical (1 if both gave the same tensor).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>

#include "kernels/view_selection.h"
#include "kernels/view_votes.h"
#include "tests/support/view_votes_reference.h"
#include "pipeline/perception.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/dataset.h"
#include "schemas/scene.h"
#include "schemas/view_tensor.h"

namespace insitu {
namespace {

struct Fixture {
  Scene scene;
  VoxelGrid map;
  TargetSet all;
  ViewSpace space;
  ViewVoteConfig config;
};

Fixture& fixture() {
  static Fixture f = [] {
    Fixture out;
    out.scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
    SimExecutor executor(out.scene, 1);
    const Scan scan = executor.scan(0);
    Perception perception(out.scene.scanner, out.scene.workspace, out.scene.object_bbox,
                          &out.scene.robot, Parallelism{2});
    perception.add(as_recorded(scan, 0.0001));
    out.map = perception.map();
    out.all = perception.targets();
    out.space = ViewSpace::for_object(out.scene.object_bbox, out.scene.scanner);
    out.config = ViewVoteConfig::for_scanner(out.scene.scanner);
    return out;
  }();
  return f;
}

// A seeded random subset of n targets (all of them for n = 0 or n >= size).
TargetSet subset(const TargetSet& all, std::size_t n) {
  if (n == 0 || n >= all.size()) return all;
  std::vector<std::size_t> order(all.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(7);
  std::shuffle(order.begin(), order.end(), rng);
  order.resize(n);
  std::sort(order.begin(), order.end());  // keep the targets' own (spatially coherent) order
  TargetSet out;
  for (std::size_t i : order) out.push_back_from(all, i);
  return out;
}

double ms_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

void BM_Votes(benchmark::State& state) {
  Fixture& f = fixture();
  const TargetSet targets = subset(f.all, static_cast<std::size_t>(state.range(1)));
  ViewVoter voter(Parallelism{static_cast<int>(state.range(0))});
  ViewTensor tensor(f.space.sphere_count());
  ViewVoteStats stats = voter.vote(targets, f.map, f.space, f.config, &tensor);  // table, buffers
  double total_ms = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    stats = voter.vote(targets, f.map, f.space, f.config, &tensor);
    total_ms += ms_since(start);
    benchmark::DoNotOptimize(tensor.votes().data());
  }
  state.counters["targets"] = static_cast<double>(targets.size());
  state.counters["cap_pairs"] = static_cast<double>(stats.cap_pairs);
  state.counters["visible_pairs"] = static_cast<double>(stats.visible_pairs);
  state.counters["ms"] = total_ms / static_cast<double>(state.iterations());
  state.counters["vector_walk"] = voter.vector_walk() ? 1.0 : 0.0;
}
BENCHMARK(BM_Votes)
    ->ArgNames({"threads", "targets"})
    ->ArgsProduct({{1, 2}, {500, 1000, 2000, 0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);

// The brute-force reference: tests/support/view_votes_reference.h.
using testing::reference_votes;

double kernel_ms(const TargetSet& targets, int threads, int repeats) {
  Fixture& f = fixture();
  ViewVoter voter(Parallelism{threads});
  ViewTensor tensor(f.space.sphere_count());
  std::vector<double> ms;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    voter.vote(targets, f.map, f.space, f.config, &tensor);
    ms.push_back(ms_since(start));
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

void BM_Reference(benchmark::State& state) {
  Fixture& f = fixture();
  const TargetSet targets = subset(f.all, 20);
  std::vector<std::uint32_t> votes;
  double ms = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    votes = reference_votes(targets, f.map, f.space, f.config);
    ms = ms_since(start);
    benchmark::DoNotOptimize(votes.data());
  }
  // The kernel on the same 20 targets must agree exactly.
  ViewVoter voter(Parallelism{2});
  ViewTensor tensor(f.space.sphere_count());
  voter.vote(targets, f.map, f.space, f.config, &tensor);
  std::size_t differ = 0;
  for (std::size_t k = 0; k < votes.size(); ++k) differ += votes[k] != tensor.votes()[k];
  const TargetSet big = subset(f.all, 2000);
  const double kernel_per_target = kernel_ms(big, 1, 5) / static_cast<double>(big.size());
  state.counters["ms_per_target"] = ms / static_cast<double>(targets.size());
  state.counters["kernel_ms_per_target"] = kernel_per_target;
  state.counters["ratio"] = ms / static_cast<double>(targets.size()) / kernel_per_target;
  state.counters["differing_counters"] = static_cast<double>(differ);
}
BENCHMARK(BM_Reference)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

/// Runs a() then b() once per benchmark iteration, so that both see the same machine load;
/// returns their median times, ms.
template <class A, class B>
std::pair<double, double> alternate_medians(benchmark::State& state, A&& a, B&& b) {
  std::vector<double> ms_a, ms_b;
  for (auto _ : state) {
    auto start = std::chrono::steady_clock::now();
    a();
    ms_a.push_back(ms_since(start));
    start = std::chrono::steady_clock::now();
    b();
    ms_b.push_back(ms_since(start));
  }
  const auto median = [](std::vector<double>& ms) {
    std::sort(ms.begin(), ms.end());
    return ms[ms.size() / 2];
  };
  return {median(ms_a), median(ms_b)};
}

void BM_Speedup(benchmark::State& state) {
  Fixture& f = fixture();
  const TargetSet targets = subset(f.all, 2000);
  ViewVoter one(Parallelism{1}), two(Parallelism{2});
  ViewTensor tensor(f.space.sphere_count());
  const auto [ms1, ms2] = alternate_medians(
      state, [&] { one.vote(targets, f.map, f.space, f.config, &tensor); },
      [&] { two.vote(targets, f.map, f.space, f.config, &tensor); });
  state.counters["ms_1_thread"] = ms1;
  state.counters["ms_2_threads"] = ms2;
  state.counters["speedup"] = ms1 / ms2;
}
BENCHMARK(BM_Speedup)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_Walks(benchmark::State& state) {
  Fixture& f = fixture();
  const TargetSet targets = subset(f.all, 2000);
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  ViewVoter vector(parallelism), scalar(parallelism);
  scalar.set_vector_walk(false);
  ViewTensor tensor_vector(f.space.sphere_count()), tensor_scalar(f.space.sphere_count());
  const auto [v, s] = alternate_medians(
      state, [&] { vector.vote(targets, f.map, f.space, f.config, &tensor_vector); },
      [&] { scalar.vote(targets, f.map, f.space, f.config, &tensor_scalar); });
  state.counters["ms_vector"] = v;
  state.counters["ms_scalar"] = s;
  state.counters["vector_over_scalar"] = s / v;
  state.counters["vector_walk"] = vector.vector_walk() ? 1.0 : 0.0;
  state.counters["identical"] =
      std::equal(tensor_vector.votes().begin(), tensor_vector.votes().end(),
                 tensor_scalar.votes().begin())
          ? 1.0
          : 0.0;
}
BENCHMARK(BM_Walks)
    ->ArgNames({"threads"})
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

// The ranking of the viewpoints (select_viewpoints, 2 threads) beside the plain partial sort of
// the reference, alternately, on the tensor of all the chair's targets: the first tier of the 15%
// rule (NbvConfig's cap of 65,536) and the second (3% of the targets, cap 262,144).
void BM_Select(benchmark::State& state) {
  Fixture& f = fixture();
  ViewVoter voter(Parallelism{2});
  ViewTensor tensor(f.space.sphere_count());
  voter.vote(f.all, f.map, f.space, f.config, &tensor);
  const ViewSelectConfig config{.min_fraction = static_cast<double>(state.range(0)) / 100.0,
                                .max_count = static_cast<std::size_t>(state.range(1))};
  std::vector<Viewpoint> got, want;
  const auto [ms, ms_reference] = alternate_medians(
      state,
      [&] { got = select_viewpoints(tensor, f.space, f.all.size(), config, Parallelism{2}); },
      [&] { want = testing::reference_select_viewpoints(tensor, f.space, f.all.size(), config); });
  state.counters["ms"] = ms;
  state.counters["ms_reference"] = ms_reference;
  state.counters["ratio"] = ms_reference / ms;
  state.counters["selected"] = static_cast<double>(got.size());
  state.counters["identical"] =
      got.size() == want.size() &&
              std::equal(got.begin(), got.end(), want.begin(),
                         [](const Viewpoint& a, const Viewpoint& b) {
                           return a.flat_index == b.flat_index && a.votes == b.votes;
                         })
          ? 1.0
          : 0.0;
}
BENCHMARK(BM_Select)
    ->ArgNames({"percent", "cap"})
    ->Args({15, 65536})
    ->Args({3, 262144})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
