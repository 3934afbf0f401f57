// Scoring (`insitu evaluate`) on the bundled scenes at the default settings (2e5 samples/m^2,
// 64 escape directions, 0.1 m escape distance, two threads):
//  - BM_SampleSurfaces: sampling the true object surfaces and deciding which are observable
//    (what ModelEvaluator's constructor does once per run). Counters: samples, observable
//    fraction, surface and observable area.
//  - BM_EvaluateModel: scoring a model of 100k points (the scene's own surface, sampled
//    independently, with 1 mm Gaussian noise): kd-tree build, coverage queries and exact
//    surface distances. Counters: coverage, accuracy_mean_mm.

#include <filesystem>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "pipeline/sim/evaluate.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

const char* const kScenes[] = {"chair", "mug", "table"};

Scene scene_named(int i) {
  return load_scene(std::filesystem::path(INSITU_DATASETS_DIR) / "scenes" / (std::string(kScenes[i]) + ".json"));
}

void BM_SampleSurfaces(benchmark::State& state) {
  const Scene scene = scene_named(static_cast<int>(state.range(0)));
  const World world(scene);
  SurfaceSamples samples;
  for (auto _ : state) {
    samples = sample_object_surfaces(scene, world, {}, Parallelism{2});
    benchmark::DoNotOptimize(samples.observable.data());
  }
  state.SetLabel(kScenes[state.range(0)]);
  state.counters["samples"] = static_cast<double>(samples.size());
  state.counters["observable_fraction"] = static_cast<double>(samples.num_observable) / samples.size();
  state.counters["area_m2"] = samples.area_m2;
  state.counters["observable_area_m2"] = samples.observable_area_m2();
}
BENCHMARK(BM_SampleSurfaces)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

void BM_EvaluateModel(benchmark::State& state) {
  const Scene scene = scene_named(static_cast<int>(state.range(0)));
  const World world(scene);
  SurfaceSamplingConfig model_sampling;
  model_sampling.seed = 77;
  model_sampling.escape_directions = 1;
  model_sampling.samples_per_m2 = 1.0;
  model_sampling.max_samples = 100000;
  const double area = object_surface_area_m2(scene);
  model_sampling.samples_per_m2 = 100000 / area;
  const SurfaceSamples truth = sample_object_surfaces(scene, world, model_sampling);
  std::mt19937_64 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.001f);
  PointSet model(truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i)
    model.mutable_xyz().col(static_cast<Eigen::Index>(i)) =
        truth.p_W.col(static_cast<Eigen::Index>(i)).cast<float>() + Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
  ModelEvaluator evaluator(scene, world, {}, Parallelism{2});
  Evaluation e;
  for (auto _ : state) {
    e = evaluator.evaluate(model);
    // Not DoNotOptimize(e.coverage): with GCC 12 and benchmark 1.7.1 it garbled the double.
    benchmark::DoNotOptimize(e.covered_samples);
  }
  state.SetLabel(kScenes[state.range(0)]);
  state.counters["model_points"] = static_cast<double>(e.model_points);
  state.counters["coverage"] = e.coverage;
  state.counters["accuracy_mean_mm"] = 1e3 * e.accuracy_mean_m;
}
BENCHMARK(BM_EvaluateModel)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
