#include "kernels/arm_geometry.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "kernels/ur_kinematics.h"

namespace insitu {
namespace {

constexpr double kTolerance_m = 1e-12;

RobotConfig preset(const char* name) {
  RobotConfig robot;
  EXPECT_TRUE(robot_preset(name, &robot));
  return robot;
}

void expect_segment(const Capsule& c, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                    double radius_m, const char* what) {
  EXPECT_LT((c.a_W - a).norm(), kTolerance_m) << what << " a = " << c.a_W.transpose();
  EXPECT_LT((c.b_W - b).norm(), kTolerance_m) << what << " b = " << c.b_W.transpose();
  EXPECT_DOUBLE_EQ(c.radius_m, radius_m) << what;
}

double point_segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                              const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0)
                                        : 0.0;
  return (a + t * ab - p).norm();
}

// The UR5e upright: upper arm and forearm straight up (q2 = -90 deg), the wrist-1 link pointing
// up (q4 = -90 deg), q5 = 0. By hand from the DH table: O1 = (0, 0, d1), z1 = z3 = (0, -1, 0),
// O2 = O1 - a2 z_B, O3 = O2 - a3 z_B, O4 = O3 + d4 z1, z4 = +z_B, O5 = O4 + d5 z_B,
// z5 = z1, O6 = O5 + d6 z5.
TEST(ArmGeometry, UrUprightByHand) {
  RobotConfig robot = preset("ur5e");
  robot.X_WB = Pose::Identity();
  robot.X_WB.translation() = Eigen::Vector3d(1.0, 2.0, 0.5);  // a shifted base
  const Eigen::Vector3d t = robot.X_WB.translation();
  const double d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333, d5 = 0.0997, d6 = 0.0996;
  const auto& r = robot.link_radii_m;
  const JointVector q{0.0, -kPi / 2, 0.0, -kPi / 2, 0.0, 0.0};
  Pose X_FS = Pose::Identity();
  X_FS.translation() = Eigen::Vector3d(0.0, 0.0, 0.15);

  Capsule c[kNumArmCapsules];
  arm_capsules(robot, X_FS, q, c);
  const Eigen::Vector3d up(0, 0, 1), side(0, -1, 0);
  const Eigen::Vector3d O1 = t + d1 * up, O2 = O1 - a2 * up, O3 = O2 - a3 * up;
  const Eigen::Vector3d O4 = O3 + d4 * side, O5 = O4 + d5 * up, O6 = O5 + d6 * side;
  expect_segment(c[kCapsuleShoulderColumn], t + r[0] * up, O1, r[0], "column");
  expect_segment(c[kCapsuleShoulderHousing], O1, O1 + d4 * side, r[0], "shoulder");
  expect_segment(c[kCapsuleUpperArm], O1 + d4 * side, O2 + d4 * side, r[1], "upper arm");
  expect_segment(c[kCapsuleForearm], O2 + d4 * side, O4, r[2], "forearm");
  expect_segment(c[kCapsuleWrist1], O4, O5, r[3], "wrist 1");
  expect_segment(c[kCapsuleWrist2], O5, O5 + 0.5 * d6 * side, r[4], "wrist 2");
  expect_segment(c[kCapsuleWrist3], O5 + 0.5 * d6 * side, O6 - r[5] * side, r[5], "wrist 3");
  // Scanner frame 0.15 m out along the flange's z (= side here); housing behind it.
  const Eigen::Vector3d S = O6 + 0.15 * side;
  expect_segment(c[kCapsuleScanner], S - (kScannerBodyLength_m - kScannerBodyRadius_m) * side,
                 S - kScannerBodyRadius_m * side, kScannerBodyRadius_m, "scanner");
}

TEST(ArmGeometry, ColumnNeverMovesAndLengthsAreRigid) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-kPi, kPi);
  for (const char* name : {"ur5e", "ur10e"}) {
    const RobotConfig robot = preset(name);
    Capsule ref[kNumArmCapsules];
    arm_capsules(robot, Pose::Identity(), robot.home_rad, ref);
    for (int trial = 0; trial < 100; ++trial) {
      JointVector q;
      for (double& v : q) v = u(rng);
      Capsule c[kNumArmCapsules];
      arm_capsules(robot, Pose::Identity(), q, c);
      EXPECT_LT((c[kCapsuleShoulderColumn].a_W - ref[kCapsuleShoulderColumn].a_W).norm(), 1e-12);
      EXPECT_LT((c[kCapsuleShoulderColumn].b_W - ref[kCapsuleShoulderColumn].b_W).norm(), 1e-12);
      for (int k = 0; k < kNumArmCapsules; ++k) {
        EXPECT_NEAR((c[k].b_W - c[k].a_W).norm(), (ref[k].b_W - ref[k].a_W).norm(), 1e-12);
      }
      // The chain is connected: each capsule starts where the previous one ends.
      for (int k = kCapsuleShoulderHousing; k <= kCapsuleWrist3; ++k) {
        EXPECT_LT((c[k].a_W - c[k - 1].b_W).norm(), 1e-12) << k;
      }
      // The flange centre is inside the wrist-3 capsule, the wrist centre inside wrist 1 and 2.
      Pose X_BL[kNumLinkFrames];
      forward_kinematics_frames(robot, q, X_BL);
      EXPECT_LE(point_segment_distance(X_BL[6].translation(), c[kCapsuleWrist3].a_W,
                                       c[kCapsuleWrist3].b_W),
                c[kCapsuleWrist3].radius_m + 1e-12);
      EXPECT_LE(point_segment_distance(X_BL[5].translation(), c[kCapsuleWrist2].a_W,
                                       c[kCapsuleWrist2].b_W),
                1e-12);
    }
  }
}

TEST(ArmGeometry, GenericTableEnclosesItsStickFigure) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RobotConfig robot;  // not a UR: every row bends (a and d both non-zero)
  for (auto& row : robot.dh) row = DhRow{0.3 * u(rng), 0.3 * u(rng), 2.0 * u(rng), u(rng)};
  robot.link_radii_m = {0.05, 0.05, 0.04, 0.04, 0.03, 0.03};
  ASSERT_FALSE(has_ur_geometry(robot.dh));
  for (int trial = 0; trial < 50; ++trial) {
    JointVector q;
    for (double& v : q) v = 3.0 * u(rng);
    Capsule c[kNumArmCapsules];
    arm_capsules(robot, Pose::Identity(), q, c);
    Pose X_BL[kNumLinkFrames];
    forward_kinematics_frames(robot, q, X_BL);
    // Every point of link i's L-shaped path O_{i-1} -> P_i -> O_i, fattened by r_{i-1}, is
    // inside link i's capsule.
    for (int i = 2; i <= 6; ++i) {
      const Eigen::Vector3d O0 = X_BL[i - 1].translation(), O1 = X_BL[i].translation();
      const Eigen::Vector3d P = O0 + robot.dh[i - 1].d_m * X_BL[i - 1].linear().col(2);
      const Capsule& cap = c[kCapsuleShoulderHousing + i - 1];
      for (int s = 0; s <= 100; ++s) {
        const double f = s / 100.0;
        for (const Eigen::Vector3d& p : {Eigen::Vector3d(O0 + f * (P - O0)),
                                         Eigen::Vector3d(P + f * (O1 - P))}) {
          EXPECT_LE(point_segment_distance(p, cap.a_W, cap.b_W) + robot.link_radii_m[i - 1],
                    cap.radius_m + 1e-12);
        }
      }
    }
  }
}

}  // namespace
}  // namespace insitu
