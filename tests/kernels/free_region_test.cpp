// The assumed initial free region: the grid of configurations around home, and the base
// region's capsule sets, checked against their definitions (limits, half-widths, the raised
// upper arm, its length) on the UR10e; and that the region's configurations come out free at
// any map resolution (home_region_margin()), by the exact status check of kernels/arm_map_check.h.

#include "kernels/free_region.h"

#include <cmath>
#include <random>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/arm_map_check.h"
#include "schemas/scanner_config.h"
#include "schemas/voxel_grid.h"

namespace insitu {
namespace {

TEST(HomeRegion, GridAroundHomeInsideTheLimits) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  JointVector home = {0, -1.5, 3.1, 0, 0, 0};  // the elbow near its +180 degree limit
  const auto configs = home_region_configs(robot, home, deg_to_rad(15.0), deg_to_rad(90.0));
  EXPECT_EQ(configs.size(), 5u * 5 * 5 * 7 * 7 * 3);
  bool has_home = false;
  std::set<double> elbow;
  for (const JointVector& q : configs) {
    has_home = has_home || q == home;
    elbow.insert(q[2]);
    for (int j = 0; j < 6; ++j) {
      EXPECT_GE(q[j], robot.joint_limits[j].lo_rad);
      EXPECT_LE(q[j], robot.joint_limits[j].hi_rad);
      const double half = (j == 3 || j == 4) ? deg_to_rad(90.0) : deg_to_rad(15.0);
      EXPECT_LE(std::abs(q[j] - home[j]), half + 1e-12);
    }
  }
  EXPECT_TRUE(has_home);
  // The elbow's five values: 3.1 - 15 and - 7.5 degrees, 3.1, and twice the limit (clamped).
  EXPECT_EQ(elbow.size(), 4u);
  EXPECT_EQ(*elbow.rbegin(), robot.joint_limits[2].hi_rad);
  EXPECT_EQ(home_region_configs(robot, home, 0.0, 0.0).size(), 1u);
  EXPECT_EQ(home_region_configs(robot, home, 0.0, 0.0).front(), home);
}

// The share of configurations drawn uniformly from the home box that are free once the grid's
// bodies are freed, in a map that is otherwise unknown (the mug's workspace, the UR5e).
double free_share_of_the_box(double resolution_m, double margin_m, double dense_cell_m) {
  RobotConfig robot;
  EXPECT_TRUE(robot_preset("ur5e", &robot));
  const ScannerConfig scanner;
  const double arm = deg_to_rad(15.0), wrist = deg_to_rad(90.0);
  VoxelGrid map(Aabb{Eigen::Vector3d(-0.5, -0.9, -0.02), Eigen::Vector3d(1.1, 0.9, 1.2)},
                resolution_m);
  const double freeing = home_region_margin(margin_m, resolution_m, dense_cell_m);
  std::array<Capsule, kNumArmCapsules> body;
  for (const JointVector& q : home_region_configs(robot, robot.home_rad, arm, wrist)) {
    arm_capsules(robot, scanner.X_FS, q, body.data());
    free_body_region(&map, body.data(), freeing);
  }
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ArmMapCheckConfig check{.margin_m = margin_m};
  int free = 0;
  constexpr int kDraws = 300;
  for (int i = 0; i < kDraws; ++i) {
    JointVector q = robot.home_rad;
    for (int j = 0; j < 6; ++j) q[j] += u(rng) * ((j == 3 || j == 4) ? wrist : arm);
    free += config_status(map, robot, scanner.X_FS, q, check).status == ConfigStatus::kFree;
  }
  return static_cast<double>(free) / kDraws;
}

TEST(HomeRegion, FreedMarginBridgesTheGridOnlyBelowTheDenseCell) {
  EXPECT_DOUBLE_EQ(home_region_margin(0.03, 0.02, 0.02), 0.03);
  EXPECT_DOUBLE_EQ(home_region_margin(0.03, 0.05, 0.02), 0.03);
  EXPECT_DOUBLE_EQ(home_region_margin(0.03, 0.01, 0.02), 0.035);
  EXPECT_DOUBLE_EQ(home_region_margin(0.03, 0.005, 0.02), 0.0375);
}

TEST(HomeRegion, ItsConfigurationsAreFreeAtAFinerMapAsAtTheDenseCell) {
  const double coarse = free_share_of_the_box(0.02, 0.03, 0.02);
  const double fine = free_share_of_the_box(0.01, 0.03, 0.02);
  EXPECT_GE(coarse, 0.9);
  EXPECT_GE(fine, coarse - 0.03);
}

TEST(BaseRegion, RaisedUpperArmsOfTheGivenLengthOnAMovedBase) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  robot.X_WB = Pose::Identity();
  robot.X_WB.translation() = Eigen::Vector3d(0.4, -0.2, 0.7);
  robot.X_WB.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Pose X_FS = Pose::Identity();
  const double upper_arm_m = 0.2;
  const auto bodies = base_region_bodies(robot, X_FS, upper_arm_m);
  // Joint 1 at 72 angles, each with the same raised joint-2 angles (a turn about the base axis
  // does not change how far an upper arm rises): the 17 of (-180, 0) degrees, and of the three
  // horizontal ones (-180, 0, 180), where the rise is zero but for rounding, any.
  EXPECT_GE(bodies.size(), 72u * 17);
  EXPECT_LE(bodies.size(), 72u * 20);
  const Eigen::Vector3d up_W = robot.X_WB.linear().col(2);
  for (const auto& body : bodies) {
    std::array<Capsule, kNumArmCapsules> full;
    const Capsule& upper = body[kCapsuleUpperArm];
    const Eigen::Vector3d along = upper.b_W - upper.a_W;
    EXPECT_GE(along.dot(up_W), -1e-9);
    EXPECT_LE(along.norm(), upper_arm_m + 1e-12);
    EXPECT_GT(along.norm(), upper_arm_m - 1e-9);  // the UR10e's upper arm is longer than that
    // The shoulder capsules are the arm's own at some configuration: same as at home, turned
    // about the base axis (their distance from the base axis does not change).
    const Eigen::Vector3d centre_B = robot.X_WB.inverse() * upper.a_W;
    arm_capsules(robot, X_FS, robot.home_rad, full.data());
    const Eigen::Vector3d home_B = robot.X_WB.inverse() * full[kCapsuleUpperArm].a_W;
    EXPECT_NEAR(centre_B.head<2>().norm(), home_B.head<2>().norm(), 1e-9);
    EXPECT_NEAR(centre_B.z(), home_B.z(), 1e-9);
    for (int c = kCapsuleForearm; c < kNumArmCapsules; ++c) EXPECT_LT(body[c].radius_m, -100.0);
  }
}

}  // namespace
}  // namespace insitu
