#include "kernels/free_region.h"

#include <algorithm>

namespace insitu {

std::vector<JointVector> home_region_configs(const RobotConfig& robot, const JointVector& home_rad,
                                             double arm_rad, double wrist_rad) {
  std::vector<JointVector> out;
  if (arm_rad <= 0 && wrist_rad <= 0) return {home_rad};
  const std::array<int, 6> levels = {5, 5, 5, 7, 7, 3};
  const std::array<double, 6> delta = {arm_rad, arm_rad, arm_rad, wrist_rad, wrist_rad, arm_rad};
  std::array<int, 6> at{};
  while (true) {
    JointVector q;
    for (int j = 0; j < 6; ++j) {
      const double t = 2.0 * at[j] / (levels[j] - 1) - 1.0;  // -1 .. 1
      q[j] = std::clamp(home_rad[j] + t * delta[j], robot.joint_limits[j].lo_rad,
                        robot.joint_limits[j].hi_rad);
    }
    out.push_back(q);
    int j = 0;
    while (j < 6 && ++at[j] == levels[j]) at[j++] = 0;
    if (j == 6) break;
  }
  return out;
}

double home_region_margin(double margin_m, double resolution_m, double dense_cell_m) {
  return margin_m + std::max(0.0, 0.5 * (dense_cell_m - resolution_m));
}

std::vector<std::array<Capsule, kNumArmCapsules>> base_region_bodies(const RobotConfig& robot,
                                                                     const Pose& X_FS,
                                                                     double upper_arm_m) {
  std::vector<std::array<Capsule, kNumArmCapsules>> bodies;
  const JointLimit& j2 = robot.joint_limits[1];
  for (int a = 0; a < 72; ++a) {
    for (int b = 0; b <= 36; ++b) {
      JointVector q = robot.home_rad;
      q[0] = deg_to_rad(5.0 * a);
      q[1] = deg_to_rad(-180.0 + 10.0 * b);
      if (q[1] < j2.lo_rad || q[1] > j2.hi_rad) continue;
      std::array<Capsule, kNumArmCapsules> body;
      arm_capsules(robot, X_FS, q, body.data());
      Capsule& upper = body[kCapsuleUpperArm];
      const Eigen::Vector3d along = upper.b_W - upper.a_W;
      // Only the upper arm raised from the shoulder: below it lies the base's support.
      if (along.dot(robot.X_WB.linear().col(2)) < 0) continue;
      const double length = along.norm();
      if (length > upper_arm_m) upper.b_W = upper.a_W + along * (upper_arm_m / length);
      for (int c = kCapsuleForearm; c < kNumArmCapsules; ++c) body[c].radius_m = -1e3;
      bodies.push_back(body);
    }
  }
  return bodies;
}

}  // namespace insitu
