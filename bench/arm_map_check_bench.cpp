// The SBIC-PRM status check (kernels/arm_map_check.h) on a realistic map: the chair scene's
// workspace (datasets/scenes/chair.json, 2.3 x 2.2 x 1.6 m at 2 cm, ~1 M voxels) with the
// scene's shapes as occupied shells (unknown inside), an occupied floor, and unknown beyond
// 1.05 m of a point in front of the arm (about half the map), at random UR10e configurations.
//
// Compared in the same run: ArmMapChecker::check (summary), capsules_status (no set-up),
// capsules_status_reference (brute force over the bounding boxes), and FCL 0.7 against two
// OctoMap trees as a planner like MoveIt would hold them (fcl::OcTree of the occupied voxels,
// and of the unknown ones; the outside of the grid by the same box test as ours): one
// fcl::collide per counted capsule and tree. The summary prints microseconds per check and
// the speed-ups, per status of the configurations.

#include <algorithm>
#include <array>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <fcl/fcl.h>
#include <octomap/OcTree.h>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

constexpr int kNumConfigs = 2048;
const Eigen::Vector3d kKnownCentre_W(0.3, 0.0, 0.8);
constexpr double kKnownRadius_m = 1.05;

bool inside_shape(const Shape& shape, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p = shape.X_WO.inverse() * p_W;
  switch (shape.kind) {
    case Shape::Kind::kBox:
      return (p.cwiseAbs().array() <= 0.5 * shape.box_size_m.array()).all();
    case Shape::Kind::kCylinder:
      return p.head<2>().norm() <= shape.radius_m && std::abs(p.z()) <= 0.5 * shape.height_m;
    case Shape::Kind::kSphere:
      return p.norm() <= shape.radius_m;
    case Shape::Kind::kMesh:
      return false;
  }
  return false;
}

// FCL's view of one state of the map: an OctoMap tree with those voxels occupied.
std::shared_ptr<fcl::OcTreed> fcl_tree(const VoxelGrid& g, std::uint8_t state) {
  auto tree = std::make_shared<octomap::OcTree>(g.resolution_m());
  for (std::size_t i = 0; i < g.size(); ++i) {
    if (g.states()[i] != state) continue;
    const Eigen::Vector3d c = g.center_W(g.voxel_of_index(i));
    tree->updateNode(octomap::point3d(static_cast<float>(c.x()), static_cast<float>(c.y()),
                                      static_cast<float>(c.z())),
                     true, true);
  }
  tree->updateInnerOccupancy();
  tree->prune();
  return std::make_shared<fcl::OcTreed>(std::shared_ptr<const octomap::OcTree>(tree));
}

struct Fixture {
  RobotConfig robot;
  Pose X_FS = Pose::Identity();
  VoxelGrid map;
  ArmMapCheckConfig config;
  std::unique_ptr<ArmMapChecker> checker;
  // Configurations by the reference's status: [0] all, [1] free, [2] unknown, [3] collision.
  std::array<std::vector<std::array<Capsule, kNumArmCapsules>>, 4> sets;
  std::shared_ptr<fcl::OcTreed> occupied_tree, unknown_tree;
  std::array<std::shared_ptr<fcl::CollisionGeometryd>, kNumArmCapsules> capsule_geometry;
  double unknown_fraction = 0.0, occupied_fraction = 0.0;

  Fixture() {
    const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
    robot = scene.robot;
    X_FS = scene.scanner.X_FS;
    map = VoxelGrid(scene.workspace.box, scene.workspace.resolution_m);
    std::vector<Shape> shapes = scene.objects;
    shapes.insert(shapes.end(), scene.obstacles.begin(), scene.obstacles.end());
    const Eigen::Vector3i& n = map.dims();
    std::vector<std::uint8_t> solid(map.size(), 0);
    for (std::size_t i = 0; i < map.size(); ++i) {
      const Eigen::Vector3d c = map.center_W(map.voxel_of_index(i));
      for (const Shape& s : shapes) solid[i] = solid[i] || inside_shape(s, c);
    }
    for (std::size_t i = 0; i < map.size(); ++i) {
      const Eigen::Vector3i v = map.voxel_of_index(i);
      std::uint8_t state = (map.center_W(v) - kKnownCentre_W).norm() > kKnownRadius_m
                               ? VoxelGrid::kUnknown
                               : VoxelGrid::kFree;
      if (solid[i]) {
        // Seen surface (a solid voxel with a non-solid face neighbour, or on the floor layer)
        // is occupied; the inside of a solid was never seen.
        bool shell = v.z() == 0;
        for (int a = 0; a < 3 && !shell; ++a)
          for (int s : {-1, 1}) {
            Eigen::Vector3i w = v;
            w[a] += s;
            if (w[a] >= 0 && w[a] < n[a] && !solid[map.index(w)]) shell = true;
          }
        state = shell ? VoxelGrid::kOccupied : VoxelGrid::kUnknown;
      }
      map.mutable_states()[i] = state;
    }
    unknown_fraction = static_cast<double>(map.count(VoxelGrid::kUnknown)) / map.size();
    occupied_fraction = static_cast<double>(map.count(VoxelGrid::kOccupied)) / map.size();
    checker = std::make_unique<ArmMapChecker>(map, config, Parallelism{1});

    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(-kPi, kPi);
    for (int k = 0; k < kNumConfigs; ++k) {
      JointVector q;
      for (double& v : q) v = u(rng);
      std::array<Capsule, kNumArmCapsules> caps;
      arm_capsules(robot, X_FS, q, caps.data());
      const ConfigCheck r = capsules_status_reference(map, caps.data(), config);
      sets[0].push_back(caps);
      sets[1 + static_cast<int>(r.status)].push_back(caps);
    }

    occupied_tree = fcl_tree(map, VoxelGrid::kOccupied);
    unknown_tree = fcl_tree(map, VoxelGrid::kUnknown);
    const auto& at = sets[0].front();
    for (int c = 0; c < kNumArmCapsules; ++c) {
      const double length = (at[c].b_W - at[c].a_W).norm();
      capsule_geometry[c] =
          std::make_shared<fcl::Capsuled>(at[c].radius_m + config.margin_m, length);
    }
  }

  bool fcl_collides(const fcl::OcTreed& tree,
                    const std::array<Capsule, kNumArmCapsules>& caps) const {
    fcl::CollisionRequestd request;
    for (int c = 0; c < kNumArmCapsules; ++c) {
      if (c == kCapsuleShoulderColumn) continue;
      fcl::Transform3d X = fcl::Transform3d::Identity();
      X.translation() = 0.5 * (caps[c].a_W + caps[c].b_W);
      const Eigen::Vector3d axis = caps[c].b_W - caps[c].a_W;
      X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis.normalized())
                       .toRotationMatrix();
      fcl::CollisionResultd result;
      fcl::collide(capsule_geometry[c].get(), X, &tree, fcl::Transform3d::Identity(), request,
                   result);
      if (result.isCollision()) return true;
    }
    return false;
  }

  ConfigStatus fcl_status(const std::array<Capsule, kNumArmCapsules>& caps) const {
    if (fcl_collides(*occupied_tree, caps)) return ConfigStatus::kCollision;
    for (int c = 0; c < kNumArmCapsules; ++c)
      if (c != kCapsuleShoulderColumn && capsule_leaves_grid(map, caps[c], config.margin_m))
        return ConfigStatus::kUnknown;
    return fcl_collides(*unknown_tree, caps) ? ConfigStatus::kUnknown : ConfigStatus::kFree;
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

const char* kSetNames[4] = {"all", "free", "unknown", "collision"};

template <class Check>
void run(benchmark::State& state, Check&& check) {
  const auto& set = fixture().sets[state.range(0)];
  if (set.empty()) {
    state.SkipWithError("no configurations of this status");
    return;
  }
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(check(set[i].data(), set[i]));
    if (++i == set.size()) i = 0;
  }
  state.SetLabel(kSetNames[state.range(0)]);
  state.counters["checks"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Checker(benchmark::State& state) {
  run(state, [](const Capsule* c, const auto&) { return fixture().checker->check(c); });
}
BENCHMARK(BM_Checker)->DenseRange(0, 3);

void BM_CheckerWithKinematics(benchmark::State& state) {
  // Forward kinematics and capsules included (what SBIC-PRM pays per sample).
  const Fixture& f = fixture();
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-kPi, kPi);
  std::vector<JointVector> qs(kNumConfigs);
  for (auto& q : qs)
    for (double& v : q) v = u(rng);
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(f.checker->check(f.robot, f.X_FS, qs[i++ % qs.size()]));
  state.counters["checks"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CheckerWithKinematics);

void BM_CapsulesStatus(benchmark::State& state) {
  run(state, [](const Capsule* c, const auto&) {
    return capsules_status(fixture().map, c, fixture().config);
  });
}
BENCHMARK(BM_CapsulesStatus)->DenseRange(0, 3);

void BM_Reference(benchmark::State& state) {
  run(state, [](const Capsule* c, const auto&) {
    return capsules_status_reference(fixture().map, c, fixture().config);
  });
}
BENCHMARK(BM_Reference)->DenseRange(0, 3);

void BM_FclOcTree(benchmark::State& state) {
  run(state, [](const Capsule*, const auto& caps) { return fixture().fcl_status(caps); });
}
BENCHMARK(BM_FclOcTree)->DenseRange(0, 3);

void BM_MetUnknownVoxels(benchmark::State& state) {
  // The exploration planner's query: the unknown voxels a configuration's body meets.
  const Fixture& f = fixture();
  const auto& set = f.sets[state.range(0)];
  std::vector<std::uint32_t> out(f.map.size());
  std::size_t i = 0, total = 0;
  for (auto _ : state) {
    total += met_voxels(f.map, set[i].data(), f.config.margin_m, VoxelGrid::kUnknown, out.size(),
                        out.data());
    if (++i == set.size()) i = 0;
  }
  state.SetLabel(kSetNames[state.range(0)]);
  state.counters["voxels_per_call"] =
      static_cast<double>(total) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_MetUnknownVoxels)->Arg(0)->Arg(2);

void BM_CheckerRefresh(benchmark::State& state) {
  const Fixture& f = fixture();
  ArmMapChecker checker(f.map, f.config);
  const Parallelism parallelism{static_cast<int>(state.range(0))};
  for (auto _ : state) checker.refresh(parallelism);
}
BENCHMARK(BM_CheckerRefresh)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration || run.error_occurred) continue;
      const std::string name = run.benchmark_name();
      const double ns =
          run.GetAdjustedCPUTime();  // CPU time: the comparable figure on a busy machine
      auto it = best_ns_.find(name);
      if (it == best_ns_.end() || ns < it->second) best_ns_[name] = ns;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::optional<double> ns(const std::string& name) const {
    auto it = best_ns_.find(name);
    if (it == best_ns_.end()) return std::nullopt;
    return it->second;
  }

 private:
  std::map<std::string, double> best_ns_;
};

}  // namespace
}  // namespace insitu

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const insitu::Fixture& f = insitu::fixture();
  int disagree = 0;
  for (const auto& caps : f.sets[0]) {
    disagree += f.fcl_status(caps) != f.checker->check(caps.data()).status;
  }
  std::printf(
      "map: %d x %d x %d voxels at %.0f cm, %.1f%% unknown, %.2f%% occupied; margin %.0f cm\n",
      f.map.dims().x(), f.map.dims().y(), f.map.dims().z(), 100 * f.map.resolution_m(),
      100 * f.unknown_fraction, 100 * f.occupied_fraction, 100 * f.config.margin_m);
  std::printf(
      "%d random configurations: %zu free, %zu unknown, %zu collision; FCL disagrees on %d "
      "(its GJK/MPR tangency tolerance)\n",
      insitu::kNumConfigs, f.sets[1].size(), f.sets[2].size(), f.sets[3].size(), disagree);
  insitu::SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  std::printf(
      "\nmicroseconds per check (CPU time, best run) and speed-up of ArmMapChecker::check\n");
  std::printf("%-10s %10s %10s %10s %10s %12s %12s\n", "configs", "checker", "free-fn", "reference",
              "FCL", "x reference", "x FCL");
  for (int s = 0; s < 4; ++s) {
    const std::string arg = std::string("/").append(std::to_string(s));
    const auto checker = reporter.ns("BM_Checker" + arg);
    const auto free_fn = reporter.ns("BM_CapsulesStatus" + arg);
    const auto reference = reporter.ns("BM_Reference" + arg);
    const auto fcl = reporter.ns("BM_FclOcTree" + arg);
    if (!checker) continue;
    auto us = [](const std::optional<double>& ns) { return ns ? *ns * 1e-3 : 0.0; };
    std::printf("%-10s %10.2f %10.2f %10.1f %10.1f %12.1f %12.1f\n", insitu::kSetNames[s],
                us(checker), us(free_fn), us(reference), us(fcl),
                reference ? *reference / *checker : 0.0, fcl ? *fcl / *checker : 0.0);
  }
  return 0;
}
