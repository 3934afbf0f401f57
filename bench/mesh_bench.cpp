// Mesh reconstruction (thinning + CGAL advancing front + orientation) of a 120k-point model:
// a sphere of radius 0.1 m sampled uniformly with outward normals, with 1 mm Gaussian noise
// along the normal (what an integrated model looks like), at several thinning spacings.
// Counters: used_points (after thinning), triangles, boundary_edges, area_error_pct (mesh area
// against 4 pi r^2; noise roughens the surface, so it is positive), and the same with
// max_points capping a 2 mm spacing.
// BM_MeshSceneObject: the same on the observable true surface of a bundled scene's object
// (100k points with their true normals and 1 mm Gaussian noise): chair, mug, table's can.

#include <cmath>
#include <random>

#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

#include "pipeline/sim/surface_sampler.h"
#include "schemas/pose.h"
#include "schemas/scene.h"
#include "stages/mesh_reconstruction.h"

namespace insitu {
namespace {

constexpr double kRadiusM = 0.1;

const PointSet& noisy_sphere() {
  static const PointSet points = [] {
    constexpr int kPoints = 120000;
    std::mt19937_64 rng(11);
    std::normal_distribution<double> gauss;
    PointSet p(kPoints, true);
    for (int i = 0; i < kPoints; ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
      p.mutable_xyz().col(i) = ((kRadiusM + 0.001 * gauss(rng)) * d).cast<float>();
      p.mutable_normals().col(i) = d.cast<float>();
    }
    return p;
  }();
  return points;
}

double area_m2(const TriangleMesh& m) {
  double area = 0.0;
  for (int t = 0; t < m.num_triangles(); ++t) {
    const Eigen::Vector3d a = m.vertices.col(m.triangles(0, t)).cast<double>();
    const Eigen::Vector3d b = m.vertices.col(m.triangles(1, t)).cast<double>();
    const Eigen::Vector3d c = m.vertices.col(m.triangles(2, t)).cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

void BM_MeshNoisySphere(benchmark::State& state) {
  const PointSet& points = noisy_sphere();
  MeshConfig config;
  config.spacing_m = 1e-3 * static_cast<double>(state.range(0));
  if (state.range(1) > 0) config.max_points = static_cast<int>(state.range(1));
  MeshResult r;
  for (auto _ : state) {
    r = reconstruct_mesh(points, config);
    benchmark::DoNotOptimize(r.mesh.triangles.data());
  }
  state.counters["used_points"] = static_cast<double>(r.used_points);
  state.counters["triangles"] = r.mesh.num_triangles();
  state.counters["boundary_edges"] = r.boundary_edges;
  state.counters["components"] = r.components;
  state.counters["spacing_mm"] = 1e3 * r.spacing_m;
  state.counters["area_error_pct"] = 100.0 * (area_m2(r.mesh) / (4 * kPi * kRadiusM * kRadiusM) - 1.0);
}
// Arguments: spacing in mm, max_points (0: the default).
BENCHMARK(BM_MeshNoisySphere)->Args({3, 0})->Args({4, 0})->Args({6, 0})->Args({2, 10000})
    ->Unit(benchmark::kMillisecond);

void BM_MeshSceneObject(benchmark::State& state) {
  const char* const names[] = {"chair", "mug", "table"};
  const Scene scene = load_scene(std::filesystem::path(INSITU_DATASETS_DIR) / "scenes" /
                                 (std::string(names[state.range(0)]) + ".json"));
  const World world(scene);
  SurfaceSamplingConfig sampling;
  sampling.samples_per_m2 = 100000 / object_surface_area_m2(scene);
  const SurfaceSamples truth = sample_object_surfaces(scene, world, sampling);
  std::mt19937_64 rng(12);
  std::normal_distribution<float> noise(0.0f, 0.001f);
  PointSet model(truth.num_observable, true);
  Eigen::Index k = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!truth.observable[i]) continue;
    const Eigen::Vector3f n = truth.normal_W.col(static_cast<Eigen::Index>(i)).cast<float>();
    model.mutable_xyz().col(k) = truth.p_W.col(static_cast<Eigen::Index>(i)).cast<float>() + noise(rng) * n;
    model.mutable_normals().col(k++) = n;
  }
  MeshResult r;
  for (auto _ : state) {
    r = reconstruct_mesh(model);
    benchmark::DoNotOptimize(r.mesh.triangles.data());
  }
  state.SetLabel(names[state.range(0)]);
  state.counters["input_points"] = static_cast<double>(r.input_points);
  state.counters["used_points"] = static_cast<double>(r.used_points);
  state.counters["triangles"] = r.mesh.num_triangles();
  state.counters["boundary_edges"] = r.boundary_edges;
  state.counters["components"] = r.components;
  state.counters["area_ratio"] = area_m2(r.mesh) / truth.observable_area_m2();
}
BENCHMARK(BM_MeshSceneObject)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
