#pragma once
/// @file
/// Rigid poses. Inside the code a pose is an Eigen::Isometry3d named X_AB: the pose of frame B
/// in frame A, so p_A = X_AB * p_B. In files a pose is {"xyz": [m], "rpy_deg": [roll, pitch, yaw]}
/// with R = Rz(yaw) * Ry(pitch) * Rx(roll) (scene files), or {"xyz", "quat_wxyz"} (datasets).

#include <array>

#include <Eigen/Geometry>

namespace insitu {

using Pose = Eigen::Isometry3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double deg_to_rad(double deg) { return deg * kPi / 180.0; }
constexpr double rad_to_deg(double rad) { return rad * 180.0 / kPi; }

/// R = Rz(yaw) * Ry(pitch) * Rx(roll), all in radians.
inline Eigen::Matrix3d rotation_from_rpy(double roll_rad, double pitch_rad, double yaw_rad) {
  return (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// The scene-file convention: translation in metres, roll/pitch/yaw in degrees.
inline Pose pose_from_xyz_rpy_deg(const Eigen::Vector3d& xyz_m, const Eigen::Vector3d& rpy_deg) {
  Pose X = Pose::Identity();
  X.linear() = rotation_from_rpy(deg_to_rad(rpy_deg.x()), deg_to_rad(rpy_deg.y()),
                                 deg_to_rad(rpy_deg.z()));
  X.translation() = xyz_m;
  return X;
}

/// The dataset convention: translation in metres and a unit quaternion (w, x, y, z).
inline Pose pose_from_xyz_quat_wxyz(const Eigen::Vector3d& xyz_m, const std::array<double, 4>& wxyz) {
  Eigen::Quaterniond q(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
  Pose X = Pose::Identity();
  X.linear() = q.normalized().toRotationMatrix();
  X.translation() = xyz_m;
  return X;
}

/// The quaternion (w, x, y, z) of a pose's rotation, with w >= 0 so that it is unique.
inline std::array<double, 4> quat_wxyz(const Pose& X) {
  Eigen::Quaterniond q(X.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  return {q.w(), q.x(), q.y(), q.z()};
}

/// An axis-aligned box in the world frame, metres.
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();

  bool contains(const Eigen::Vector3d& p_W) const {
    return (p_W.array() >= min.array()).all() && (p_W.array() <= max.array()).all();
  }
  bool contains(const Aabb& other) const { return contains(other.min) && contains(other.max); }
  Eigen::Vector3d center() const { return 0.5 * (min + max); }
  Eigen::Vector3d size() const { return max - min; }
};

}  // namespace insitu
