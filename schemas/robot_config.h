#pragma once
/// @file
/// The arm: a six-joint serial arm in standard Denavit–Hartenberg form (scene file "robot").

#include <array>
#include <string>
#include <vector>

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

/// Per-joint speed and acceleration limits, both > 0 on every joint.
struct JointRateLimits {
  JointVector velocity_rad_s{};
  JointVector acceleration_rad_s2{};
};

/// Where else the arm's base may be put ("stations"): the world poses of the base frame an
/// operator may push the cart to, and how far off the pushed cart may land.
struct BaseStations {
  std::vector<Pose> X_WB;                          ///< "bases"; empty: the base never moves
  double placement_error_m = 0.05;                 ///< per axis, x and y of the base frame
  double placement_error_rad = deg_to_rad(5.0);    ///< about the base frame's z axis
  double relocation_time_s = 120.0;                ///< the cart's move, seconds
};

/// A resolved arm: whatever the scene gave (a preset or an explicit DH table), the loader
/// fills every field here.
struct RobotConfig {
  std::string preset;                    ///< "ur5e", "ur10e", or "" for an explicit table
  Pose X_WB = Pose::Identity();          ///< the arm's base frame B in the world ("base")
  BaseStations stations;                 ///< "stations"
  std::array<DhRow, 6> dh{};
  std::array<JointLimit, 6> joint_limits{};
  std::array<double, 6> link_radii_m{};  ///< capsule radius of link i (the body moved by joint i)
  JointVector home_rad{};                ///< start configuration ("home_deg")
  double joint_noise_rad = deg_to_rad(0.05);  ///< sigma of the reported-joint-angle noise
  /// The arm's limits at full speed ("joint_speed_limits_deg_s",
  /// "joint_acceleration_limits_deg_s2"; the preset's, or default_rate_limits() for a "dh" table).
  JointRateLimits rate_limits = default_rate_limits();
  /// The speed slider: the fraction of full speed the arm runs its trajectories at, in (0, 1]
  /// ("speed_scale"; scaled_rate_limits()).
  double speed_scale = 0.5;

  /// rate_limits at speed_scale: speeds times the scale, accelerations times its square, so
  /// every trajectory takes 1 / speed_scale times as long as at full speed (a UR's speed slider).
  JointRateLimits scaled_rate_limits() const {
    JointRateLimits l = rate_limits;
    for (std::size_t j = 0; j < l.velocity_rad_s.size(); ++j) {
      l.velocity_rad_s[j] *= speed_scale;
      l.acceleration_rad_s2[j] *= speed_scale * speed_scale;
    }
    return l;
  }

  /// 180 deg/s and 5 rad/s^2 on every joint: the UR5e's (schemas/robot_presets.cpp).
  static JointRateLimits default_rate_limits() {
    JointRateLimits l;
    l.velocity_rad_s.fill(deg_to_rad(180.0));
    l.acceleration_rad_s2.fill(5.0);
    return l;
  }
};

/// The public Universal Robots DH parameters, joint limits (+-360 deg, the elbow +-180 deg) and
/// joint speed limits, with capsule radii that cover the links, and a home configuration that looks forward and
/// down. Returns false for an unknown name.
bool robot_preset(const std::string& name, RobotConfig* out);

}  // namespace insitu
