// One 256 x 256 scan at 2 cm into an empty map: the map-update kernel and stage against stock
// OctoMap (octomap::OcTree::insertPointCloud, default settings) on the same rays, in the same
// run. The summary at the end gives the speed-ups (target: >= 10x over OctoMap).

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <octomap/OcTree.h>
#include <unistd.h>

#include "kernels/arm_geometry.h"
#include "kernels/voxel_raycast.h"
#include "stages/map_update.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

constexpr double kResolution_m = 0.02;
const Aabb kWorkspace{Eigen::Vector3d(-1.5, -1.5, -0.1), Eigen::Vector3d(1.5, 1.5, 2.0)};

// The scan: a chair on a floor seen from 1.1 m, 256 x 256 px, 45 deg, 3 m (contract defaults),
// with the rays that miss the floor beyond range.
struct Fixture {
  ScannerConfig scanner;
  Scan scan;
  RobotConfig robot;
  std::array<Capsule, kNumArmCapsules> body_W{};
  // The same rays for the kernel and for OctoMap.
  std::vector<Eigen::Vector3d> end_W;
  std::vector<std::uint8_t> end_is_hit;
  octomap::Pointcloud cloud;  // beyond-range rays as points at twice max range
  std::size_t hits = 0, beyond = 0;

  Fixture() {
    scan.X_WS = analytic::look_at({1.1, 0.3, 1.0}, {0.0, 0.0, 0.45});
    scan.image = RangeImage(scanner.width, scanner.height);
    const analytic::Object chair = analytic::chair_object();
    const Eigen::Vector3d o = scan.X_WS.translation();
    for (int row = 0; row < scanner.height; ++row)
      for (int col = 0; col < scanner.width; ++col) {
        const Eigen::Vector3d d_W = scan.X_WS.linear() * pixel_ray_S(scanner, row, col);
        const analytic::Hit hit = analytic::cast(chair, o, d_W);
        const bool is_hit = hit.t_m < scanner.max_range_m;
        scan.image.at(row, col) = is_hit ? static_cast<float>(hit.t_m) : RangeImage::kBeyondRange;
        end_W.push_back(o + (is_hit ? hit.t_m : scanner.max_range_m) * d_W);
        end_is_hit.push_back(is_hit);
        const Eigen::Vector3d p = o + (is_hit ? hit.t_m : 2.0 * scanner.max_range_m) * d_W;
        cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
        (is_hit ? hits : beyond) += 1;
      }
    robot_preset("ur10e", &robot);
    robot.X_WB.translation() = Eigen::Vector3d(1.2, 1.0, 0.0);  // beside the chair
    scan.joint_rad = robot.home_rad;
    arm_capsules(robot, scanner.X_FS, scan.joint_rad, body_W.data());
  }
  octomap::point3d origin() const {
    const Eigen::Vector3d o = scan.X_WS.translation();
    return {static_cast<float>(o.x()), static_cast<float>(o.y()), static_cast<float>(o.z())};
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_OctomapInsertPointCloud(benchmark::State& state) {
  const Fixture& f = fixture();
  std::unique_ptr<octomap::OcTree> tree;
  for (auto _ : state) {
    state.PauseTiming();
    tree.reset();
    tree = std::make_unique<octomap::OcTree>(kResolution_m);
    state.ResumeTiming();
    tree->insertPointCloud(f.cloud, f.origin(), f.scanner.max_range_m);
  }
  state.counters["leaves"] = static_cast<double>(tree->getNumLeafNodes());
}
BENCHMARK(BM_OctomapInsertPointCloud)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_IntegrateRays(benchmark::State& state) {
  const Fixture& f = fixture();
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  VoxelGrid grid(kWorkspace, kResolution_m);
  for (auto _ : state) {
    state.PauseTiming();
    grid.fill(VoxelGrid::kUnknown);
    state.ResumeTiming();
    integrate_rays(f.end_W.size(), f.scan.X_WS.translation(), f.end_W.data(), f.end_is_hit.data(),
                   OccupiedPolicy::kLatestScanWins, parallelism, grid);
  }
  state.counters["free"] = static_cast<double>(grid.count(VoxelGrid::kFree));
  state.counters["occupied"] = static_cast<double>(grid.count(VoxelGrid::kOccupied));
}
BENCHMARK(BM_IntegrateRays)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_IntegrateRaysReference(benchmark::State& state) {
  const Fixture& f = fixture();
  VoxelGrid grid(kWorkspace, kResolution_m);
  for (auto _ : state) {
    state.PauseTiming();
    grid.fill(VoxelGrid::kUnknown);
    state.ResumeTiming();
    integrate_rays_reference(f.end_W.size(), f.scan.X_WS.translation(), f.end_W.data(),
                             f.end_is_hit.data(), OccupiedPolicy::kLatestScanWins, grid);
  }
}
BENCHMARK(BM_IntegrateRaysReference)->Unit(benchmark::kMillisecond)->UseRealTime();

// The whole stage: pixel rays to world end points, the robot-body filter (the arm's eight
// capsules at home), and the kernel.
void BM_MapUpdateStage(benchmark::State& state) {
  const Fixture& f = fixture();
  MapUpdateStage stage(f.scanner, f.robot, MapUpdateConfig{},
                       Parallelism{static_cast<int>(state.range(0))});
  VoxelGrid grid(kWorkspace, kResolution_m);
  for (auto _ : state) {
    state.PauseTiming();
    grid.fill(VoxelGrid::kUnknown);
    state.ResumeTiming();
    stage.update(f.scan, f.body_W, grid);
  }
  state.counters["body_hits"] = static_cast<double>(stage.last_stats().body_hits);
}
BENCHMARK(BM_MapUpdateStage)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WriteOctomapBt(benchmark::State& state) {
  const Fixture& f = fixture();
  VoxelGrid grid(kWorkspace, kResolution_m);
  integrate_rays(f.end_W.size(), f.scan.X_WS.translation(), f.end_W.data(), f.end_is_hit.data(),
                 OccupiedPolicy::kLatestScanWins, Parallelism{2}, grid);
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("insitu_map_update_bench_" + std::to_string(::getpid()) + ".bt");
  for (auto _ : state) write_octomap_bt(grid, file);
  state.counters["bytes"] = static_cast<double>(std::filesystem::file_size(file));
  std::filesystem::remove(file);
}
BENCHMARK(BM_WriteOctomapBt)->Unit(benchmark::kMillisecond)->UseRealTime();

// Console output as usual, plus the fastest time per benchmark for the summary.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration || run.error_occurred) continue;
      const std::string name = run.benchmark_name();
      const double ms = run.GetAdjustedRealTime();
      auto it = best_ms_.find(name);
      if (it == best_ms_.end() || ms < it->second) best_ms_[name] = ms;
      const double cpu_ms = run.GetAdjustedCPUTime();
      auto jt = best_cpu_ms_.find(name);
      if (jt == best_cpu_ms_.end() || cpu_ms < jt->second) best_cpu_ms_[name] = cpu_ms;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::optional<double> ms(const std::string& name) const { return find(best_ms_, name); }
  /// CPU time of the benchmark's main thread: the comparable figure on a busy machine, for the
  /// single-threaded runs.
  std::optional<double> cpu_ms(const std::string& name) const { return find(best_cpu_ms_, name); }

 private:
  static std::optional<double> find(const std::map<std::string, double>& m, const std::string& name) {
    auto it = m.find(name);
    if (it == m.end()) return std::nullopt;
    return it->second;
  }
  std::map<std::string, double> best_ms_, best_cpu_ms_;
};

}  // namespace
}  // namespace insitu

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const insitu::Fixture& f = insitu::fixture();
  std::printf("scan: %d x %d px, %zu hits, %zu beyond range; map %.1f cm over %.1f x %.1f x %.1f m\n",
              f.scanner.width, f.scanner.height, f.hits, f.beyond, 100 * insitu::kResolution_m,
              insitu::kWorkspace.size().x(), insitu::kWorkspace.size().y(),
              insitu::kWorkspace.size().z());
  insitu::SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  const std::string stock = "BM_OctomapInsertPointCloud/real_time";
  const auto octomap = reporter.ms(stock);
  if (!octomap) return 0;
  const double octomap_cpu = *reporter.cpu_ms(stock);
  std::printf("\nstock OctoMap insertPointCloud: %.2f ms wall, %.2f ms CPU\n", *octomap, octomap_cpu);
  for (const char* name : {"BM_IntegrateRays/1/real_time", "BM_IntegrateRays/2/real_time",
                           "BM_MapUpdateStage/1/real_time", "BM_MapUpdateStage/2/real_time",
                           "BM_IntegrateRaysReference/real_time"}) {
    const auto ms = reporter.ms(name);
    if (!ms) continue;
    std::printf("%-38s %8.2f ms wall  %6.1fx faster than OctoMap%s", name, *ms, *octomap / *ms,
                *octomap / *ms >= 10.0 ? "" : " (below 10x)");
    if (std::string(name).find("/2/") == std::string::npos) {
      const double cpu = *reporter.cpu_ms(name);
      std::printf("; %.2f ms CPU, %.1fx", cpu, octomap_cpu / cpu);
    }
    std::printf("\n");
  }
  const auto one = reporter.ms("BM_IntegrateRays/1/real_time");
  const auto two = reporter.ms("BM_IntegrateRays/2/real_time");
  if (one && two) std::printf("integrate_rays, 2 threads over 1 (wall): %.2fx\n", *one / *two);
  return 0;
}
