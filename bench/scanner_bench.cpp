// One 256 x 256 scan of a realistic scene: a floor, a chair of boxes, a sphere, a cylinder and a
// 5120-triangle mesh (an icosphere subdivided four times), seen from 1.3 m. The target is
// <= 5 ms per scan on one core (BM_ScanSerial); BM_ScanParallel uses every core.

#include <unistd.h>

#include <array>
#include <filesystem>
#include <map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/mesh_io.h"

namespace insitu {
namespace {

// An icosphere of unit radius: the icosahedron with each triangle split into four, `levels`
// times (20 * 4^levels triangles), counter-clockwise from outside.
TriangleMesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                       {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                       {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> midpoint;
    const auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return midpoint[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& [a, b, c] : f) {
      const int ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
      next.push_back({a, ab, ca});
      next.push_back({b, bc, ab});
      next.push_back({c, ca, bc});
      next.push_back({ab, bc, ca});
    }
    f = std::move(next);
  }
  TriangleMesh mesh;
  mesh.vertices.resize(3, static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) mesh.vertices.col(static_cast<Eigen::Index>(i)) = v[i].cast<float>();
  mesh.triangles.resize(3, static_cast<Eigen::Index>(f.size()));
  for (std::size_t i = 0; i < f.size(); ++i) {
    mesh.triangles.col(static_cast<Eigen::Index>(i)) = Eigen::Vector3i(f[i][0], f[i][1], f[i][2]);
  }
  return mesh;
}

Shape box(const Eigen::Vector3d& size, const Eigen::Vector3d& centre) {
  Shape s;
  s.kind = Shape::Kind::kBox;
  s.box_size_m = size;
  s.X_WO.translation() = centre;
  return s;
}

Scene realistic_scene(const std::filesystem::path& mesh_file) {
  Scene scene;
  scene.obstacles.push_back(box({4, 4, 0.05}, {0, 0, -0.025}));  // floor
  // Chair: seat, four legs, back.
  scene.objects.push_back(box({0.45, 0.45, 0.04}, {0, 0, 0.45}));
  for (double x : {-0.2, 0.2}) {
    for (double y : {-0.2, 0.2}) scene.objects.push_back(box({0.04, 0.04, 0.43}, {x, y, 0.215}));
  }
  scene.objects.push_back(box({0.04, 0.45, 0.5}, {-0.205, 0, 0.72}));
  Shape ball;
  ball.kind = Shape::Kind::kSphere;
  ball.radius_m = 0.12;
  ball.X_WO.translation() << 0.45, 0.35, 0.12;
  scene.obstacles.push_back(ball);
  Shape can;
  can.kind = Shape::Kind::kCylinder;
  can.radius_m = 0.08;
  can.height_m = 0.35;
  can.X_WO.translation() << 0.4, -0.4, 0.175;
  scene.obstacles.push_back(can);
  Shape mesh = mesh_shape(mesh_file, 0.15);
  mesh.X_WO.translation() << 0.05, 0.0, 0.62;  // on the seat
  scene.objects.push_back(mesh);
  return scene;
}

// The scanner 1.3 m away at shoulder height, looking at the chair.
Pose scanner_pose() {
  const Eigen::Vector3d eye(1.1, 0.5, 1.1), target(0.0, 0.0, 0.4);
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  Pose X_WS = Pose::Identity();
  X_WS.linear().col(0) = x;
  X_WS.linear().col(1) = z.cross(x);
  X_WS.linear().col(2) = z;
  X_WS.translation() = eye;
  return X_WS;
}

struct Fixture {
  Fixture() {
    dir = std::filesystem::temp_directory_path() / ("insitu_scanner_bench_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    write_ply_mesh(dir / "icosphere.ply", icosphere(4));
    world = std::make_unique<World>(realistic_scene(dir / "icosphere.ply"));
    std::filesystem::remove_all(dir);
    scanner = std::make_unique<SimScanner>(ScannerConfig{}, *world);
  }
  std::filesystem::path dir;
  std::unique_ptr<World> world;
  std::unique_ptr<SimScanner> scanner;
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void report(benchmark::State& state, const RangeImage& image, const World& world) {
  int hits = 0, no_return = 0;
  for (float r : image.range_m) {
    hits += RangeImage::is_hit(r);
    no_return += r == RangeImage::kNoReturn;
  }
  state.counters["hit_frac"] = static_cast<double>(hits) / static_cast<double>(image.size());
  state.counters["noreturn_frac"] = static_cast<double>(no_return) / static_cast<double>(image.size());
  state.counters["triangles"] = static_cast<double>(world.num_triangles());
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(image.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_ScanSerial(benchmark::State& state) {
  const Fixture& f = fixture();
  RangeImage image;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    f.scanner->scan_serial(scanner_pose(), ++seed, &image);
    benchmark::DoNotOptimize(image.range_m.data());
  }
  report(state, image, *f.world);
}
BENCHMARK(BM_ScanSerial)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ScanParallel(benchmark::State& state) {
  const Fixture& f = fixture();
  RangeImage image;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    f.scanner->scan(scanner_pose(), ++seed, &image);
    benchmark::DoNotOptimize(image.range_m.data());
  }
  report(state, image, *f.world);
}
BENCHMARK(BM_ScanParallel)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();

void BM_BuildWorld(benchmark::State& state) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("insitu_scanner_bench_build_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  write_ply_mesh(dir / "icosphere.ply", icosphere(4));
  const Scene scene = realistic_scene(dir / "icosphere.ply");
  for (auto _ : state) {
    World world(scene);
    benchmark::DoNotOptimize(&world);
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_BuildWorld)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
