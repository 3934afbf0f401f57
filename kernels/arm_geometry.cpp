#include "kernels/arm_geometry.h"

#include <algorithm>
#include <cmath>

#include "kernels/ur_kinematics.h"

namespace insitu {
namespace {

Capsule capsule_W(const Pose& X_WB, const Eigen::Vector3d& a_B, const Eigen::Vector3d& b_B,
                  double radius_m) {
  return Capsule{X_WB * a_B, X_WB * b_B, radius_m};
}

}  // namespace

void arm_capsules_from_frames(const RobotConfig& robot, const Pose& X_FS, const Pose* X_BL,
                              Capsule* out) {
  const auto& dh = robot.dh;
  const auto& r = robot.link_radii_m;
  const Pose& X_WB = robot.X_WB;
  auto O = [&](int i) -> Eigen::Vector3d { return X_BL[i].translation(); };
  auto z = [&](int i) -> Eigen::Vector3d { return X_BL[i].linear().col(2); };

  const double d1 = dh[0].d_m;
  const Eigen::Vector3d P1 = O(0) + d1 * z(0);
  const Eigen::Vector3d column_start =
      O(0) + std::copysign(std::min(r[0], std::abs(d1)), d1) * z(0);

  if (has_ur_geometry(dh)) {
    const double s = dh[3].d_m;
    const double d6 = dh[5].d_m;
    const Eigen::Vector3d shoulder_out = O(1) + s * z(1);
    const Eigen::Vector3d elbow_out = O(2) + s * z(2);
    const Eigen::Vector3d wrist_split = O(5) + 0.5 * d6 * z(5);
    const Eigen::Vector3d flange_end =
        O(6) - std::copysign(std::min(r[5], 0.5 * std::abs(d6)), d6) * z(6);
    out[kCapsuleShoulderColumn] = capsule_W(X_WB, column_start, O(1), r[0]);
    out[kCapsuleShoulderHousing] = capsule_W(X_WB, O(1), shoulder_out, r[0]);
    out[kCapsuleUpperArm] = capsule_W(X_WB, shoulder_out, elbow_out, r[1]);
    out[kCapsuleForearm] = capsule_W(X_WB, elbow_out, O(4), r[2]);
    out[kCapsuleWrist1] = capsule_W(X_WB, O(4), O(5), r[3]);
    out[kCapsuleWrist2] = capsule_W(X_WB, O(5), wrist_split, r[4]);
    out[kCapsuleWrist3] = capsule_W(X_WB, wrist_split, flange_end, r[5]);
  } else {
    out[kCapsuleShoulderColumn] = capsule_W(X_WB, column_start, P1, r[0]);
    out[kCapsuleShoulderHousing] = capsule_W(X_WB, P1, O(1), r[0]);
    for (int i = 2; i <= 6; ++i) {
      // The L-shaped path O_{i-1} -> P_i -> O_i lies within h of its chord O_{i-1} -> O_i.
      const double a = dh[i - 1].a_m, d = dh[i - 1].d_m;
      const double chord = std::hypot(a, d);
      const double h = chord > 0.0 ? std::abs(a * d) / chord : 0.0;
      out[kCapsuleShoulderHousing + i - 1] = capsule_W(X_WB, O(i - 1), O(i), r[i - 1] + h);
    }
  }

  const Pose X_WS = X_WB * X_BL[6] * X_FS;
  const double rs = kScannerBodyRadius_m;
  out[kCapsuleScanner] = Capsule{X_WS * Eigen::Vector3d(0.0, 0.0, -(kScannerBodyLength_m - rs)),
                                 X_WS * Eigen::Vector3d(0.0, 0.0, -rs), rs};
}

void arm_capsules(const RobotConfig& robot, const Pose& X_FS, const JointVector& q_rad,
                  Capsule* out) {
  Pose X_BL[kNumLinkFrames];
  forward_kinematics_frames(robot, q_rad, X_BL);
  arm_capsules_from_frames(robot, X_FS, X_BL, out);
}

}  // namespace insitu
