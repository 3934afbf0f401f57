#pragma once
/// @file
/// The arm: a six-joint serial arm in standard Denavit–Hartenberg form (scene file "robot").

#include <array>
#include <string>

#include "schemas/pose.h"

namespace insitu {

/// One standard DH row: link i's frame from link i-1's is
/// Rz(theta_i + theta_offset) * Tz(d) * Tx(a) * Rx(alpha), with theta_i the joint angle.
struct DhRow {
  double a_m = 0.0;
  double d_m = 0.0;
  double alpha_rad = 0.0;
  double theta_offset_rad = 0.0;
};

struct JointLimit {
  double lo_rad = 0.0;
  double hi_rad = 0.0;
};

using JointVector = std::array<double, 6>;  ///< joint angles q1..q6, radians

/// A resolved arm: whatever the scene gave (a preset or an explicit DH table), the loader
/// fills every field here.
struct RobotConfig {
  std::string preset;                    ///< "ur5e", "ur10e", or "" for an explicit table
  Pose X_WB = Pose::Identity();          ///< the arm's base frame B in the world ("base")
  std::array<DhRow, 6> dh{};
  std::array<JointLimit, 6> joint_limits{};
  std::array<double, 6> link_radii_m{};  ///< capsule radius of link i (the body moved by joint i)
  JointVector home_rad{};                ///< start configuration ("home_deg")
  double joint_noise_rad = deg_to_rad(0.05);  ///< sigma of the reported-joint-angle noise
};

/// The public Universal Robots DH parameters and joint limits (+-360 deg, the elbow +-180 deg),
/// with capsule radii that cover the links, and a home configuration that looks forward and
/// down. Returns false for an unknown name.
bool robot_preset(const std::string& name, RobotConfig* out);

}  // namespace insitu
