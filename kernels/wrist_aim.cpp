#include "kernels/wrist_aim.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "kernels/ur_kinematics.h"

namespace insitu {
namespace {

// The unit direction to p_W in the scanner frame (zero if p_W is at the scanner's origin).
Eigen::Vector3d direction_in_scanner(const RobotConfig& robot, const Pose& X_FS,
                                     const Eigen::Vector3d& p_W, const JointVector& q_rad) {
  const Pose X_WS = robot.X_WB * forward_kinematics(robot, q_rad) * X_FS;
  const Eigen::Vector3d d = X_WS.linear().transpose() * (p_W - X_WS.translation());
  const double n = d.norm();
  return n > 0 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
}

// The angle of the unit direction d (scanner frame) from the scanner's +z axis, radians.
double off_axis_rad(const Eigen::Vector3d& d) {
  return std::atan2(std::hypot(d.x(), d.y()), d.z());
}

// Gauss-Newton from *q_rad; true when it ends within tolerance.
bool aim_from(const RobotConfig& robot, const Pose& X_FS, const Eigen::Vector3d& p_W,
              JointVector* q_rad, double tolerance_rad) {
  constexpr int kIterations = 20;
  constexpr double kDelta = 1e-6;
  JointVector& q = *q_rad;
  for (int it = 0; it <= kIterations; ++it) {
    const Eigen::Vector3d d = direction_in_scanner(robot, X_FS, p_W, q);
    if (d.squaredNorm() == 0) return false;
    if (d.z() > 0 && off_axis_rad(d) <= tolerance_rad) return true;
    if (it == kIterations) break;
    // Aim for (0, 0) from the front; from behind, (x, y) is pushed outward through the side.
    Eigen::Vector2d e(d.x(), d.y());
    if (d.z() <= 0) {
      const double r = e.norm();
      e = r > 0 ? Eigen::Vector2d(e / r) : Eigen::Vector2d(1, 0);
    }
    Eigen::Matrix2d J;
    for (int c = 0; c < 2; ++c) {
      JointVector plus = q, minus = q;
      plus[3 + c] += kDelta;
      minus[3 + c] -= kDelta;
      const Eigen::Vector3d dp = direction_in_scanner(robot, X_FS, p_W, plus);
      const Eigen::Vector3d dm = direction_in_scanner(robot, X_FS, p_W, minus);
      J(0, c) = (dp.x() - dm.x()) / (2 * kDelta);
      J(1, c) = (dp.y() - dm.y()) / (2 * kDelta);
    }
    if (!std::isfinite(J.determinant()) || std::abs(J.determinant()) < 1e-12) return false;
    Eigen::Vector2d step = -J.partialPivLu().solve(e);
    const double longest = step.cwiseAbs().maxCoeff();
    if (longest > 0.5) step *= 0.5 / longest;  // stay where the linearisation holds
    q[3] += step.x();
    q[4] += step.y();
  }
  return false;
}

}  // namespace

double aim_error_rad(const RobotConfig& robot, const Pose& X_FS, const Eigen::Vector3d& p_W,
                     const JointVector& q_rad) {
  const Eigen::Vector3d d = direction_in_scanner(robot, X_FS, p_W, q_rad);
  return d.squaredNorm() == 0 ? M_PI : off_axis_rad(d);
}

bool aim_wrist(const RobotConfig& robot, const Pose& X_FS, const Eigen::Vector3d& p_W,
               JointVector* q_rad, double tolerance_rad) {
  // Starts, in a fixed order: the configuration itself, then joint 4 turned by a quarter,
  // a half and three quarters of a turn, each also with joint 5 turned by a half (that
  // reverses the scanner's axis). The first start that converges gives the answer, so the
  // wrist moves the least when the point is already nearly in front.
  const JointVector start = *q_rad;
  JointVector q = start;
  for (int k = 0; k < 8; ++k) {
    q = start;
    q[3] += (k % 4) * (M_PI / 2);
    if (q[3] > M_PI + start[3] - 1e-12) q[3] -= 2 * M_PI;
    if (k >= 4) q[4] += q[4] > 0 ? -M_PI : M_PI;
    if (aim_from(robot, X_FS, p_W, &q, tolerance_rad)) {
      *q_rad = q;
      return true;
    }
  }
  *q_rad = q;
  return false;
}

}  // namespace insitu
