// Target patches of one 256x256 scan against PCL, on the same data in the same run.
//
// The scan: the bundled chair scene (datasets/scenes/chair.json), ray-cast by the simulator
// (1 mm noise) from 1 m at 40 degrees elevation, facing the chair from the robot's side; the
// object model is that scan integrated (IntegrateStage, 2 mm).
//
//  - BM_InsituTargets: TargetStage::extract(), i.e. all of Algorithm 1 for the scan: range
//    discontinuities, occlusion lines, target sampling, box test, merge of near-duplicates, the
//    occlusion-surface points, both kd-tree builds and the PCA normals at 4 cm.
//  - BM_PclNormalEstimationOMP: only the normals of the same targets, by
//    pcl::NormalEstimationOMP (2 threads, pcl::search::KdTree) at the same radius over the same
//    clouds: far targets over the model, near targets over the occlusion-surface points that
//    insitu used (both trees built inside compute(); insitu builds its own structures too).
//    Counter: the mean angle between the two normals (up to sign).
//  - BM_SpeedupInterleaved: the two alternately, one of each per iteration, so that both see the
//    same machine load; speedup = median PCL time / median insitu time (the figure the issue
//    asks for: >= 10).
//  - BM_InsituPart*: pieces of BM_InsituTargets alone (lines; near-target normals).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <unistd.h>
#include <string>

#include <benchmark/benchmark.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"
#include "stages/integrate.h"
#include "stages/targets.h"

namespace insitu {
namespace {

constexpr double kRadiusM = 0.04;

struct Fixture {
  Scene scene;
  Pose X_WS;
  RangeImage image;
  PointSet model;
  TargetSet targets;          // insitu's, for the comparison
  Eigen::Matrix3Xf occlusion;  // the near targets' cloud insitu used
};

Pose look_at(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W) {
  const Eigen::Vector3d z = (target_W - eye_W).normalized();
  const Eigen::Vector3d x = (-Eigen::Vector3d::UnitZ()).cross(z).normalized();
  Pose X = Pose::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = z.cross(x);
  X.linear().col(2) = z;
  X.translation() = eye_W;
  return X;
}

Fixture& fixture() {
  static Fixture f = [] {
    Fixture out;
    out.scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
    const World world(out.scene);
    const SimScanner scanner(out.scene.scanner, world);
    const Eigen::Vector3d c = out.scene.object_bbox.center();
    const double az = std::atan2(-c.y(), -c.x());  // from the robot's side
    const double el = deg_to_rad(40.0);
    out.X_WS = look_at(c + 1.0 * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                 std::cos(el) * std::sin(az), std::sin(el)),
                       c);
    scanner.scan(out.X_WS, 1, &out.image);
    out.model = PointSet(0, true, true);
    IntegrateStage integrate(out.scene.scanner, out.scene.object_bbox);
    integrate.integrate(out.image, out.X_WS, out.model);
    TargetStage stage(out.scene.scanner, out.scene.object_bbox, TargetConfig{}, Parallelism{2});
    stage.extract(out.image, out.X_WS, 0, out.model, &out.targets);
    stage.occlusion_points(&out.occlusion);
    return out;
  }();
  return f;
}

void BM_InsituTargets(benchmark::State& state) {
  Fixture& f = fixture();
  TargetStage stage(f.scene.scanner, f.scene.object_bbox, TargetConfig{}, Parallelism{2});
  TargetSet out;
  for (auto _ : state) {
    stage.extract(f.image, f.X_WS, 0, f.model, &out);
    benchmark::DoNotOptimize(out.normal_W().data());
  }
  state.counters["lines"] = static_cast<double>(stage.last_stats().lines);
  state.counters["samples"] = static_cast<double>(stage.last_stats().samples);
  state.counters["in_bbox"] = static_cast<double>(stage.last_stats().in_bbox);
  state.counters["targets_near"] = static_cast<double>(out.count(TargetKind::kNear));
  state.counters["targets_far"] = static_cast<double>(out.count(TargetKind::kFar));
  state.counters["model_points"] = static_cast<double>(f.model.size());
  state.counters["occlusion_points"] = static_cast<double>(f.occlusion.cols());
}
BENCHMARK(BM_InsituTargets)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// Breakdown: the parts of BM_InsituTargets alone, on the same scan.
void BM_InsituPartLines(benchmark::State& state) {
  Fixture& f = fixture();
  const PixelRayTable rays(f.scene.scanner.width, f.scene.scanner.height, f.scene.scanner.fov_rad);
  const DiscontinuityRule rule = DiscontinuityRule::for_scanner(f.scene.scanner);
  std::vector<std::uint32_t> rows(static_cast<std::size_t>(f.scene.scanner.height) + 1);
  std::vector<OcclusionLine> lines;
  for (auto _ : state) {
    lines.resize(count_occlusion_lines(f.image, rays, rule, Parallelism{2}, rows.data()));
    extract_occlusion_lines(f.image, rays, f.X_WS, rule, rows.data(), Parallelism{2}, lines.data());
    benchmark::DoNotOptimize(lines.data());
  }
}
BENCHMARK(BM_InsituPartLines)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

void BM_InsituPartNearNormals(benchmark::State& state) {
  Fixture& f = fixture();
  TargetStage stage(f.scene.scanner, f.scene.object_bbox, TargetConfig{}, Parallelism{2});
  TargetSet out;
  stage.extract(f.image, f.X_WS, 0, f.model, &out);
  const PixelRayTable rays(f.scene.scanner.width, f.scene.scanner.height, f.scene.scanner.fov_rad);
  const TargetConfig config;
  const LineSampling sampling{static_cast<float>(config.spacing_m),
                              static_cast<float>(config.d_res_m + config.pca_radius_m)};
  const std::vector<OcclusionLine>& lines = stage.last_lines();
  Eigen::Matrix3Xf queries(3, 0);
  for (std::size_t i = 0; i < out.size(); ++i)
    if (out.kind()[i] == TargetKind::kNear) {
      queries.conservativeResize(3, queries.cols() + 1);
      queries.col(queries.cols() - 1) = out.position_W().col(static_cast<Eigen::Index>(i));
    }
  const auto m = static_cast<std::size_t>(queries.cols());
  std::vector<std::uint32_t> offsets(static_cast<std::size_t>(f.scene.scanner.width) * f.scene.scanner.height + 1);
  std::vector<std::uint32_t> neighbours(m);
  std::vector<OcclusionEnd> ends(2 * lines.size());
  Eigen::Matrix3Xf normals(3, queries.cols());
  for (auto _ : state) {
    ends.resize(2 * lines.size());
    ends.resize(index_occlusion_ends(lines.size(), lines.data(), sampling,
                                     f.X_WS.translation().cast<float>(), f.scene.scanner.width,
                                     f.scene.scanner.height, &f.scene.object_bbox,
                                     static_cast<float>(kRadiusM), offsets.data(), ends.data()));
    occlusion_surface_normals(ends.data(), offsets.data(), rays, f.X_WS, sampling.spacing_m, m,
                              queries.data(), static_cast<float>(kRadiusM), config.min_neighbours,
                              Parallelism{static_cast<int>(state.range(0))}, normals.data(), neighbours.data());
    benchmark::DoNotOptimize(normals.data());
  }
  double total = 0;
  for (std::uint32_t n : neighbours) total += n;
  state.counters["queries"] = static_cast<double>(m);
  state.counters["mean_neighbours"] = m ? total / static_cast<double>(m) : 0.0;
}
BENCHMARK(BM_InsituPartNearNormals)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const Eigen::Matrix3Xf& xyz) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(static_cast<std::size_t>(xyz.cols()));
  for (Eigen::Index i = 0; i < xyz.cols(); ++i)
    (*cloud)[static_cast<std::size_t>(i)] = pcl::PointXYZ(xyz(0, i), xyz(1, i), xyz(2, i));
  return cloud;
}

// PCL's normals of the fixture's targets: far ones over the model, near ones over the occlusion
// surface, at the same radius, 2 threads, the trees built inside compute().
struct PclNormals {
  Eigen::Matrix3Xf near, far;
  std::vector<std::size_t> near_index, far_index;
  pcl::PointCloud<pcl::PointXYZ>::Ptr near_queries, far_queries, occlusion_cloud, model_cloud;
  Eigen::Vector3f eye;
  pcl::PointCloud<pcl::Normal> near_normals, far_normals;

  explicit PclNormals(const Fixture& f) : near(3, 0), far(3, 0), eye(f.X_WS.translation().cast<float>()) {
    for (std::size_t i = 0; i < f.targets.size(); ++i) {
      const bool is_far = f.targets.kind()[i] == TargetKind::kFar;
      Eigen::Matrix3Xf& q = is_far ? far : near;
      q.conservativeResize(3, q.cols() + 1);
      q.col(q.cols() - 1) = f.targets.position_W().col(static_cast<Eigen::Index>(i));
      (is_far ? far_index : near_index).push_back(i);
    }
    near_queries = to_pcl(near);
    far_queries = to_pcl(far);
    occlusion_cloud = to_pcl(f.occlusion);
    model_cloud = to_pcl(f.model.xyz());
  }

  void estimate(const pcl::PointCloud<pcl::PointXYZ>::Ptr& queries,
                const pcl::PointCloud<pcl::PointXYZ>::Ptr& surface, pcl::PointCloud<pcl::Normal>& normals) {
    if (queries->empty()) return;
    pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne(2);
    ne.setInputCloud(queries);
    ne.setSearchSurface(surface);
    ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
    ne.setRadiusSearch(kRadiusM);
    ne.setViewPoint(eye.x(), eye.y(), eye.z());
    ne.compute(normals);
  }
  void run() {
    estimate(near_queries, occlusion_cloud, near_normals);
    estimate(far_queries, model_cloud, far_normals);
  }

  // Mean angle (degrees, up to sign: the orientation rules differ) to insitu's normals, over the
  // targets both fitted.
  double mean_angle_deg(const TargetSet& targets, std::size_t* count) const {
    double sum_deg = 0.0;
    *count = 0;
    auto compare = [&](const pcl::PointCloud<pcl::Normal>& normals, const std::vector<std::size_t>& index) {
      for (std::size_t q = 0; q < index.size() && q < normals.size(); ++q) {
        const Eigen::Vector3f a(normals[q].normal_x, normals[q].normal_y, normals[q].normal_z);
        if (!a.allFinite() || !targets.pca_normal()[index[q]]) continue;
        const float c = std::abs(a.normalized().dot(targets.normal_W().col(static_cast<Eigen::Index>(index[q]))));
        sum_deg += rad_to_deg(std::acos(std::min(1.0f, c)));
        ++*count;
      }
    };
    compare(near_normals, near_index);
    compare(far_normals, far_index);
    return *count ? sum_deg / static_cast<double>(*count) : -1.0;
  }
};

void BM_PclNormalEstimationOMP(benchmark::State& state) {
  PclNormals pcl_normals(fixture());
  for (auto _ : state) {
    pcl_normals.run();
    benchmark::DoNotOptimize(pcl_normals.near_normals.data());
  }
  std::size_t count = 0;
  state.counters["mean_angle_to_insitu_deg"] = pcl_normals.mean_angle_deg(fixture().targets, &count);
  state.counters["compared"] = static_cast<double>(count);
}
BENCHMARK(BM_PclNormalEstimationOMP)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The headline: insitu's extraction + normals and PCL's normals alternately, each iteration
// timing one of each, so that both see the same load (the machine may be shared); speedup is the
// ratio of the medians.
void BM_SpeedupInterleaved(benchmark::State& state) {
  Fixture& f = fixture();
  TargetStage stage(f.scene.scanner, f.scene.object_bbox, TargetConfig{}, Parallelism{2});
  TargetSet out;
  PclNormals pcl_normals(f);
  std::vector<double> insitu_ms, pcl_ms;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    stage.extract(f.image, f.X_WS, 0, f.model, &out);
    const auto t1 = Clock::now();
    pcl_normals.run();
    const auto t2 = Clock::now();
    insitu_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    pcl_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    benchmark::DoNotOptimize(out.normal_W().data());
    benchmark::DoNotOptimize(pcl_normals.near_normals.data());
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  state.counters["insitu_ms"] = median(insitu_ms);
  state.counters["pcl_ms"] = median(pcl_ms);
  state.counters["speedup"] = median(insitu_ms) > 0.0 ? median(pcl_ms) / median(insitu_ms) : 0.0;
}
BENCHMARK(BM_SpeedupInterleaved)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(4.0);

}  // namespace
}  // namespace insitu

// OpenMP's idle threads spin for a while after each parallel region by default (libgomp), and in
// the interleaved benchmark they would steal the cores from the insitu run that follows PCL's.
// The wait policy is read when libgomp loads, before main(), so the program re-executes itself
// once with OMP_WAIT_POLICY=PASSIVE unless the caller chose a policy.
int main(int argc, char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);  // returns only on failure: then run as we are
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
