// Fusing one 256 x 256 scan into the fused surface's field (kernels/tsdf.h: 1.5 mm voxels, 4 mm
// band, the object box) and extracting the surface, against Open3D's ScalableTSDFVolume
// (Debian's python3-open3d 0.16, bench/tsdf_open3d_peer.py) integrating the same view of the
// same object at the same voxel size and band, in the same run. Open3D takes a pinhole depth
// image: the peer's is rendered from the same pose with the focal length that gives the same
// field of view, its returns outside the object box removed as insitu's are ignored. Goal
// (issue 21): fusing one scan in at most 50 ms on two threads.
//
// The peer runs only if /usr/bin/python3 can import open3d (`apt-get install python3-open3d`);
// otherwise BM_Open3dIntegrate reports an error and the table keeps its old row.

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "kernels/tsdf.h"
#include "schemas/scanner_config.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

const Aabb kChairBox{Eigen::Vector3d(-0.3, -0.3, 0.005), Eigen::Vector3d(0.3, 0.3, 1.0)};

// The analytic chair on its floor from 1.1 m, as map_update_bench sees it: insitu's scan (the
// contract's rays) and the peer's pinhole depth image of the same view.
struct Fixture {
  ScannerConfig scanner;
  Pose X_WS = analytic::look_at({1.1, 0.3, 1.0}, {0.0, 0.0, 0.45});
  RangeImage image;
  PixelRayTable rays;
  std::size_t in_box = 0;

  Fixture()
      : image(scanner.width, scanner.height), rays(scanner.width, scanner.height, scanner.fov_rad) {
    const analytic::Object chair = analytic::chair_object();
    const Eigen::Vector3d o = X_WS.translation();
    for (int row = 0; row < scanner.height; ++row)
      for (int col = 0; col < scanner.width; ++col) {
        const Eigen::Vector3d d_W = X_WS.linear() * pixel_ray_S(scanner, row, col);
        const analytic::Hit hit = analytic::cast(chair, o, d_W);
        if (hit.t_m < scanner.max_range_m) image.at(row, col) = static_cast<float>(hit.t_m);
        in_box += hit.t_m < scanner.max_range_m && kChairBox.contains(o + hit.t_m * d_W);
      }
  }

  // The peer's input, written as tsdf_open3d_peer.py reads it.
  void write_pinhole(const std::filesystem::path& file, const TsdfConfig& config, int runs) const {
    const int w = scanner.width, h = scanner.height;
    const double f = 0.5 * w / std::tan(0.5 * scanner.fov_rad);
    const double cx = 0.5 * (w - 1), cy = 0.5 * (h - 1);
    const analytic::Object chair = analytic::chair_object();
    const Eigen::Vector3d o = X_WS.translation();
    nlohmann::json depth = nlohmann::json::array();
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        const Eigen::Vector3d ray_S = Eigen::Vector3d((u - cx) / f, (v - cy) / f, 1.0).normalized();
        const Eigen::Vector3d d_W = X_WS.linear() * ray_S;
        const analytic::Hit hit = analytic::cast(chair, o, d_W);
        const bool keep = hit.t_m < scanner.max_range_m && kChairBox.contains(o + hit.t_m * d_W);
        depth.push_back(keep ? hit.t_m * ray_S.z() : 0.0);
      }
    const Eigen::Matrix4d extrinsic = X_WS.inverse().matrix();
    nlohmann::json e = nlohmann::json::array();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) e.push_back(extrinsic(r, c));
    const nlohmann::json scan = {{"width", w},
                                 {"height", h},
                                 {"fx", f},
                                 {"fy", f},
                                 {"cx", cx},
                                 {"cy", cy},
                                 {"depth", depth},
                                 {"extrinsic", e},
                                 {"voxel_m", config.voxel_m},
                                 {"truncation_m", config.truncation_m},
                                 {"runs", runs}};
    std::ofstream(file) << scan.dump();
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

// One scan into a new field: the whole of what the surface stage does per scan.
void BM_TsdfFuse(benchmark::State& state) {
  const Fixture& f = fixture();
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  std::size_t blocks = 0;
  for (auto _ : state) {
    TsdfVolume volume(kChairBox);
    volume.fuse(f.image, f.rays, f.X_WS, parallelism);
    blocks = volume.num_blocks();
    benchmark::DoNotOptimize(blocks);
  }
  state.counters["blocks"] = static_cast<double>(blocks);
  state.counters["returns_in_box"] = static_cast<double>(f.in_box);
}
BENCHMARK(BM_TsdfFuse)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same view again into the field it made: no block to allocate, as for most of a run's
// scans, whose returns fall where earlier scans' did.
void BM_TsdfFuseAgain(benchmark::State& state) {
  const Fixture& f = fixture();
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  TsdfVolume volume(kChairBox);
  volume.fuse(f.image, f.rays, f.X_WS, parallelism);
  for (auto _ : state) volume.fuse(f.image, f.rays, f.X_WS, parallelism);
}
BENCHMARK(BM_TsdfFuseAgain)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The surface of that one scan's field.
void BM_TsdfExtract(benchmark::State& state) {
  const Fixture& f = fixture();
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  TsdfVolume volume(kChairBox);
  volume.fuse(f.image, f.rays, f.X_WS, parallelism);
  int triangles = 0;
  for (auto _ : state) {
    const FusedSurface surface = volume.extract(parallelism);
    triangles = surface.mesh.num_triangles();
    benchmark::DoNotOptimize(triangles);
  }
  state.counters["triangles"] = triangles;
}
BENCHMARK(BM_TsdfExtract)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Open3D's integrate of the same view, timed by the peer script (median of its runs) on
// state.range(0) OpenMP threads.
void BM_Open3dIntegrate(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() /
      std::string("insitu_tsdf_peer_").append(std::to_string(::getpid())).append(".json");
  fixture().write_pinhole(file, TsdfConfig{}, 20);
  const std::string command = std::string("OMP_NUM_THREADS=")
                                  .append(std::to_string(threads))
                                  .append(" /usr/bin/python3 " INSITU_SOURCE_DIR
                                          "/bench/tsdf_open3d_peer.py ")
                                  .append(file.string())
                                  .append(" 2>/dev/null");
  std::string output;
  if (FILE* pipe = ::popen(command.c_str(), "r")) {
    char buffer[512];
    while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
    ::pclose(pipe);
  }
  std::filesystem::remove(file);
  const nlohmann::json result = nlohmann::json::parse(output, nullptr, false);
  if (result.is_discarded() || !result.contains("ms")) {
    state.SkipWithError("the Open3D peer did not run (apt-get install python3-open3d)");
    for (auto _ : state) {
    }
    return;
  }
  for (auto _ : state) state.SetIterationTime(result["ms"].get<double>() / 1e3);
  state.counters["voxels"] = result["voxels"].get<double>();
  state.counters["again_ms"] = result["again_ms"].get<double>();
}
BENCHMARK(BM_Open3dIntegrate)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
