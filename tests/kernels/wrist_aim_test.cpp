// aim_wrist() against the forward kinematics: after aiming, the scanner's +z axis, computed
// from the flange pose and the mount directly, passes through the point; only joints 4 and 5
// moved.

#include "kernels/wrist_aim.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "kernels/ur_kinematics.h"
#include "schemas/robot_config.h"

namespace insitu {
namespace {

TEST(WristAim, TheScannerLooksAtThePointAndOnlyTheWristMoved) {
  for (const char* preset : {"ur5e", "ur10e"}) {
    RobotConfig robot;
    ASSERT_TRUE(robot_preset(preset, &robot));
    Pose X_FS = Pose::Identity();
    X_FS.translation() = Eigen::Vector3d(0.0, 0.0, 0.05);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> angle(-M_PI, M_PI);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    std::uniform_real_distribution<double> range(0.3, 1.0);
    int aimed = 0, tried = 0;
    for (int trial = 0; trial < 200; ++trial) {
      JointVector q;
      for (double& v : q) v = angle(rng);
      const Pose X_WS0 = robot.X_WB * forward_kinematics(robot, q) * X_FS;
      Eigen::Vector3d dir(unit(rng), unit(rng), unit(rng));
      if (dir.norm() < 0.1) continue;
      const Eigen::Vector3d p_W = X_WS0.translation() + range(rng) * dir.normalized();
      ++tried;
      JointVector aimed_q = q;
      if (!aim_wrist(robot, X_FS, p_W, &aimed_q)) continue;
      ++aimed;
      for (int j : {0, 1, 2, 5}) EXPECT_EQ(aimed_q[j], q[j]);
      const Pose X_WS = robot.X_WB * forward_kinematics(robot, aimed_q) * X_FS;
      const Eigen::Vector3d to = (p_W - X_WS.translation()).normalized();
      const double cosine = X_WS.linear().col(2).dot(to);
      EXPECT_GT(cosine, std::cos(0.02) - 1e-9) << preset << " trial " << trial;
      EXPECT_NEAR(aim_error_rad(robot, X_FS, p_W, aimed_q), std::acos(std::min(1.0, cosine)),
                  1e-6);
    }
    // The wrist reaches most directions: only points too near the wrist's own axes fail.
    EXPECT_GT(aimed, tried * 8 / 10) << preset;
  }
}

TEST(WristAim, APointAtTheScannerCannotBeAimedAt) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur5e", &robot));
  const Pose X_FS = Pose::Identity();
  JointVector q = {0.1, -1.2, 1.0, -1.4, -1.5, 0.0};
  const Eigen::Vector3d o = (robot.X_WB * forward_kinematics(robot, q) * X_FS).translation();
  EXPECT_DOUBLE_EQ(aim_error_rad(robot, X_FS, o, q), M_PI);
  EXPECT_FALSE(aim_wrist(robot, X_FS, o, &q));
}

}  // namespace
}  // namespace insitu
