#include "kernels/view_configs.h"

#include <Eigen/Geometry>

#include "kernels/ur_kinematics.h"

namespace insitu {
namespace {

// Below this |reference x axis| (the sine of the angle to vertical) the fallback is used.
constexpr double kVerticalSine = 1e-6;

}  // namespace

Pose viewpoint_pose(const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis_W, double roll_rad) {
  const Eigen::Vector3d z = axis_W.normalized();
  Eigen::Vector3d x = (-Eigen::Vector3d::UnitZ()).cross(z);
  if (x.norm() < kVerticalSine) x = Eigen::Vector3d::UnitX().cross(z);
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Pose X_WS = Pose::Identity();
  X_WS.linear().col(0) = x;
  X_WS.linear().col(1) = y;
  X_WS.linear().col(2) = z;
  X_WS.linear() =
      X_WS.linear() * Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_WS.translation() = p_W;
  return X_WS;
}

std::size_t view_configurations(const RobotConfig& robot, const Pose& X_FS,
                                const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis_W,
                                int num_rolls, std::size_t capacity, JointVector* out,
                                int* roll_index) {
  std::size_t count = 0;
  const Pose X_SF = X_FS.inverse();
  const Pose X_BW = robot.X_WB.inverse();
  for (int k = 0; k < num_rolls; ++k) {
    const double roll_rad = 2.0 * kPi * k / num_rolls;
    const Pose X_BF = X_BW * viewpoint_pose(p_W, axis_W, roll_rad) * X_SF;
    const IkSolutions ik = inverse_kinematics(robot, X_BF);
    for (int s = 0; s < ik.count; ++s, ++count) {
      if (count >= capacity) continue;
      out[count] = ik.q_rad[s];
      if (roll_index != nullptr) roll_index[count] = k;
    }
  }
  return count;
}

}  // namespace insitu
