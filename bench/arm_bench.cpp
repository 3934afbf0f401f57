// Costs of the arm model: forward and inverse kinematics, the capsules, and the true clearance
// of the chair scene (datasets/scenes/chair.json) at random configurations.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "kernels/arm_geometry.h"
#include "kernels/ur_kinematics.h"
#include "pipeline/sim/clearance.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

std::vector<JointVector> random_configurations(int n) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-kPi, kPi);
  std::vector<JointVector> qs(n);
  for (auto& q : qs) {
    for (double& v : q) v = u(rng);
  }
  return qs;
}

RobotConfig ur10e() {
  RobotConfig robot;
  robot_preset("ur10e", &robot);
  return robot;
}

void BM_ForwardKinematics(benchmark::State& state) {
  const RobotConfig robot = ur10e();
  const auto qs = random_configurations(1024);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(forward_kinematics(robot, qs[i++ & 1023]));
}
BENCHMARK(BM_ForwardKinematics);

void BM_InverseKinematics(benchmark::State& state) {
  const RobotConfig robot = ur10e();
  std::vector<Pose> poses;
  for (const auto& q : random_configurations(1024)) poses.push_back(forward_kinematics(robot, q));
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(inverse_kinematics(robot, poses[i++ & 1023]));
}
BENCHMARK(BM_InverseKinematics);

void BM_ArmCapsules(benchmark::State& state) {
  const RobotConfig robot = ur10e();
  const auto qs = random_configurations(1024);
  Capsule out[kNumArmCapsules];
  std::size_t i = 0;
  for (auto _ : state) {
    arm_capsules(robot, Pose::Identity(), qs[i++ & 1023], out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_ArmCapsules);

void BM_ChairClearance(benchmark::State& state) {
  const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
  const TrueClearance clearance(scene);
  const auto qs = random_configurations(1024);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(clearance.min_distance_m(qs[i++ & 1023]));
}
BENCHMARK(BM_ChairClearance);

void BM_ChairInCollision(benchmark::State& state) {
  const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
  const TrueClearance clearance(scene);
  const auto qs = random_configurations(1024);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(clearance.in_collision(qs[i++ & 1023]));
}
BENCHMARK(BM_ChairInCollision);

}  // namespace
}  // namespace insitu

BENCHMARK_MAIN();
