// Viewpoints to arm configurations, checked by forward kinematics (independent of the inverse):
// every configuration puts the scanner where the viewpoint says, with the stated roll.

#include "kernels/view_configs.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/ur_kinematics.h"

namespace insitu {
namespace {

constexpr double kPoseTolerance = 1e-9;  // metres, and unit-vector components

RobotConfig ur10e() {
  RobotConfig robot;
  EXPECT_TRUE(robot_preset("ur10e", &robot));
  return robot;
}

Pose mount() {
  return pose_from_xyz_rpy_deg(Eigen::Vector3d(0.01, -0.02, 0.05), Eigen::Vector3d(0.0, 0.0, 90.0));
}

void expect_rotation_near(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b, const char* what) {
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), kPoseTolerance) << what << "\n" << a << "\n" << b;
}

TEST(ViewpointPose, AxisOriginAndUprightRollReference) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 1000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Pose X0 = viewpoint_pose(p, axis, 0.0);
    const Eigen::Matrix3d R0 = X0.linear();
    EXPECT_LT((X0.translation() - p).norm(), kPoseTolerance);
    EXPECT_LT((R0.col(2) - axis).norm(), kPoseTolerance);
    EXPECT_LT((R0.transpose() * R0 - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R0.determinant(), 1.0, 1e-12);
    // Roll 0: +y_S is world down projected onto the image plane.
    const Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d expected_y = (down - down.dot(axis) * axis).normalized();
    EXPECT_LT((R0.col(1) - expected_y).norm(), kPoseTolerance);
    // A roll turns x_S toward y_S about the axis.
    const double roll = 3.0 * u(rng);
    const Pose X = viewpoint_pose(p, axis, roll);
    EXPECT_LT((X.linear().col(2) - axis).norm(), kPoseTolerance);
    EXPECT_LT(
        (X.linear().col(0) - (std::cos(roll) * R0.col(0) + std::sin(roll) * R0.col(1))).norm(),
        kPoseTolerance);
  }
}

TEST(ViewpointPose, VerticalAxisFallsBackToWorldX) {
  for (const double sign : {-1.0, 1.0}) {
    const Eigen::Vector3d axis(0.0, 0.0, sign);
    const Pose X = viewpoint_pose(Eigen::Vector3d(1, 2, 3), axis, 0.0);
    EXPECT_TRUE(X.linear().allFinite());
    EXPECT_LT((X.linear().col(2) - axis).norm(), kPoseTolerance);
    EXPECT_LT((X.linear().col(1) - Eigen::Vector3d::UnitX()).norm(), kPoseTolerance);
    EXPECT_NEAR(X.linear().determinant(), 1.0, 1e-12);
  }
}

// Each configuration's forward kinematics gives the viewpoint pose of its roll.
void expect_configurations_realise(const RobotConfig& robot, const Pose& X_FS,
                                   const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis_W,
                                   int num_rolls, const std::vector<JointVector>& qs,
                                   const std::vector<int>& rolls) {
  for (std::size_t n = 0; n < qs.size(); ++n) {
    ASSERT_GE(rolls[n], 0);
    ASSERT_LT(rolls[n], num_rolls);
    for (int j = 0; j < 6; ++j) {
      EXPECT_GE(qs[n][j], robot.joint_limits[j].lo_rad);
      EXPECT_LE(qs[n][j], robot.joint_limits[j].hi_rad);
    }
    const Pose X_WS = robot.X_WB * forward_kinematics(robot, qs[n]) * X_FS;
    EXPECT_LT((X_WS.translation() - p_W).norm(), kPoseTolerance) << n;
    EXPECT_LT((X_WS.linear().col(2) - axis_W).norm(), kPoseTolerance) << n;
    const double roll = 2.0 * kPi * rolls[n] / num_rolls;
    expect_rotation_near(X_WS.linear(), viewpoint_pose(p_W, axis_W, roll).linear(), "roll");
  }
}

TEST(ViewConfigurations, ReachableViewpointGivesUpToEightPerRoll) {
  RobotConfig robot = ur10e();
  robot.X_WB = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.2, -0.1, 0.05), Eigen::Vector3d(0, 0, 30));
  const Pose X_FS = mount();
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int full_rolls = 0, rolls_total = 0;
  for (int trial = 0; trial < 30; ++trial) {
    // A point in front of the arm, looking down-ish at something.
    const Eigen::Vector3d p_W =
        robot.X_WB * Eigen::Vector3d(0.6 + 0.2 * u(rng), 0.3 * u(rng), 0.4 + 0.2 * u(rng));
    const Eigen::Vector3d axis_W = Eigen::Vector3d(u(rng), u(rng), -1.0).normalized();
    const int num_rolls = 6;
    std::vector<JointVector> qs(8 * num_rolls);
    std::vector<int> rolls(8 * num_rolls, -1);
    const std::size_t count = view_configurations(robot, X_FS, p_W, axis_W, num_rolls, qs.size(),
                                                  qs.data(), rolls.data());
    ASSERT_GT(count, 0u);
    ASSERT_LE(count, qs.size());
    qs.resize(count);
    rolls.resize(count);
    expect_configurations_realise(robot, X_FS, p_W, axis_W, num_rolls, qs, rolls);
    // Roll order, and per roll exactly what the inverse kinematics gives.
    for (std::size_t n = 1; n < count; ++n) EXPECT_LE(rolls[n - 1], rolls[n]);
    for (int k = 0; k < num_rolls; ++k) {
      int per_roll = 0;
      for (int r : rolls) per_roll += r == k;
      const Pose X_BF = robot.X_WB.inverse() *
                        viewpoint_pose(p_W, axis_W, 2.0 * kPi * k / num_rolls) * X_FS.inverse();
      EXPECT_EQ(per_roll, inverse_kinematics(robot, X_BF).count);
      EXPECT_LE(per_roll, 8);
      full_rolls += per_roll == 8;
      ++rolls_total;
    }
  }
  // A generic reachable pose has all eight branches inside the UR limits most of the time.
  EXPECT_GT(full_rolls, rolls_total / 2);
}

TEST(ViewConfigurations, UnreachableViewpointGivesNone) {
  const RobotConfig robot = ur10e();
  JointVector q[8];
  const std::size_t count = view_configurations(robot, mount(), Eigen::Vector3d(3.0, 0.0, 0.5),
                                                Eigen::Vector3d(-1.0, 0.0, 0.0), 8, 8, q, nullptr);
  EXPECT_EQ(count, 0u);
  EXPECT_EQ(view_configurations(robot, mount(), Eigen::Vector3d(0.7, 0.0, 0.4),
                                Eigen::Vector3d(0.0, 0.0, -1.0), 0, 8, q, nullptr),
            0u);
}

TEST(ViewConfigurations, CountsFirstWithASmallBuffer) {
  const RobotConfig robot = ur10e();
  const Eigen::Vector3d p_W(0.7, 0.1, 0.45), axis_W = Eigen::Vector3d(1.0, 0.2, -1.0).normalized();
  std::vector<JointVector> all(64);
  std::vector<int> all_rolls(64);
  const std::size_t total =
      view_configurations(robot, mount(), p_W, axis_W, 8, all.size(), all.data(), all_rolls.data());
  ASSERT_GT(total, 5u);
  ASSERT_LE(total, all.size());
  JointVector few[3];
  int few_rolls[3] = {-1, -1, -1};
  EXPECT_EQ(view_configurations(robot, mount(), p_W, axis_W, 8, 3, few, few_rolls), total);
  for (int n = 0; n < 3; ++n) {
    EXPECT_EQ(few[n], all[n]);
    EXPECT_EQ(few_rolls[n], all_rolls[n]);
  }
  EXPECT_EQ(view_configurations(robot, mount(), p_W, axis_W, 8, 0, nullptr, nullptr), total);
  // Without roll indices the configurations are the same.
  std::vector<JointVector> no_rolls(64);
  EXPECT_EQ(view_configurations(robot, mount(), p_W, axis_W, 8, no_rolls.size(), no_rolls.data(),
                                nullptr),
            total);
  for (std::size_t n = 0; n < total; ++n) EXPECT_EQ(no_rolls[n], all[n]);
}

}  // namespace
}  // namespace insitu
