// The assumed initial free region: the grid of configurations around home, and the base
// region's capsule sets, checked against their definitions (limits, half-widths, the raised
// upper arm, its length) on the UR10e.

#include "kernels/free_region.h"

#include <cmath>
#include <set>
#include <vector>

#include <gtest/gtest.h>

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
