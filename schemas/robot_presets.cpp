// The robot presets of contract §2.
//
// DH parameters: Universal Robots' published standard DH table for the e-Series ("DH
// parameters for calculations of kinematics and dynamics", universal-robots.com;
// Universal_Robots_ROS2_Description's config/ur10e/physical_parameters.yaml gives the same
// UR10e numbers rounded to the millimetre: 0.181, -0.613, -0.571, 0.174, 0.120, 0.117):
//   UR5e : d1 0.1625, a2 -0.425,  a3 -0.3922,  d4 0.1333,  d5 0.0997,  d6 0.0996
//   UR10e: d1 0.1807, a2 -0.6127, a3 -0.57155, d4 0.17415, d5 0.11985, d6 0.11655
//   alpha = [pi/2, 0, 0, pi/2, -pi/2, 0], every theta offset 0.
//
// Joint limits: Universal_Robots_ROS2_Description, config/ur5e/joint_limits.yaml and
// config/ur10e/joint_limits.yaml (sources cited there: the e-Series user manuals, v5.8):
// +-360 deg on every joint except elbow_joint, which that file limits to +-180 deg because the
// shoulder-lift link physically blocks the elbow beyond about +-pi (ros-industrial/universal_robot
// issue 265). We take the same elbow limit: a configuration beyond it would collide with itself,
// and this model has no self-collision test.
//
// Capsule radii (kernels/arm_geometry.h describes which segment each covers): half the outer
// diameter of the joint housings that the link's capsule must enclose, plus ~5-10 mm. The only
// published numbers we found are the cylinder radii of Universal_Robots_ROS2_Description's
// physical_parameters.yaml: 0.075 m for every UR10e link from the shoulder to wrist 2, 0.045 m
// for its wrist 3, 0.06 m for the UR5e base. The rest is our estimate of the housing diameters
// (UR10e shoulder ~0.15 m, UR5e shoulder and elbow ~0.13 m, wrists ~0.09-0.10 m), not a CAD
// fit: meant to be a few millimetres conservative, unverified against the real meshes.
// The UR10e forearm's radius is larger than its tube because the capsule sits at the DH offset
// d4 = 0.174 m along the parallel joint axes while physical_parameters.yaml puts the real tube
// at shoulder_offset - elbow_offset = 0.137 m; 0.085 m still encloses a ~0.045 m tube there.
// (UR5e: 0.131 m against d4 = 0.133 m, no such correction needed.)
//
// Joint speed limits: the e-Series datasheets: UR5e 180 deg/s on every joint; UR10e 120 deg/s
// on the base and shoulder, 180 deg/s on the others. Joint accelerations: the datasheets give
// none (the arm is limited by its joint torques); we take Universal Robots' own MoveIt
// configuration's 5 rad/s^2 on every joint (ur_moveit_config, config/joint_limits.yaml, which
// calls it conservative, chosen for time parameterisation).
//
// Home: q = (0, -80, -120, -25, 90, 0) deg for both arms: the elbow up, the upper arm leaning
// 10 deg back from vertical (q2 = -90 deg is upright), the forearm reaching forward over the
// base's +x axis, and the wrist turning the flange's +z (the scanner's axis with the default
// mount) to (1, 0, -1)/sqrt(2) in the base: forward and 45 deg down, with the flange's +y (the
// image's down direction) at (-1, 0, -1)/sqrt(2), so images come out upright. The flange is
// then at (0.44, -0.13, 0.45) m (UR5e) / (0.60, -0.17, 0.59) m (UR10e) in the base frame,
// clear of the floor. tests/kernels/ur_kinematics_test.cpp checks the viewing direction.

#include <cmath>

#include "schemas/robot_config.h"

namespace insitu {
namespace {

struct PresetNumbers {
  double d1, a2, a3, d4, d5, d6;
  std::array<double, 6> link_radii_m;
  std::array<double, 6> home_deg;
  std::array<double, 6> speed_deg_s;
};

RobotConfig make_ur(const char* name, const PresetNumbers& n) {
  RobotConfig robot;
  robot.preset = name;
  const double alpha_rad[6] = {kPi / 2, 0.0, 0.0, kPi / 2, -kPi / 2, 0.0};
  const double a_m[6] = {0.0, n.a2, n.a3, 0.0, 0.0, 0.0};
  const double d_m[6] = {n.d1, 0.0, 0.0, n.d4, n.d5, n.d6};
  for (int i = 0; i < 6; ++i) {
    robot.dh[i] = DhRow{a_m[i], d_m[i], alpha_rad[i], 0.0};
    const double limit_rad = deg_to_rad(i == 2 ? 180.0 : 360.0);
    robot.joint_limits[i] = JointLimit{-limit_rad, limit_rad};
    robot.home_rad[i] = deg_to_rad(n.home_deg[i]);
  }
  robot.link_radii_m = n.link_radii_m;
  robot.rate_limits = RobotConfig::default_rate_limits();
  for (int i = 0; i < 6; ++i) robot.rate_limits.velocity_rad_s[i] = deg_to_rad(n.speed_deg_s[i]);
  return robot;
}

}  // namespace

bool robot_preset(const std::string& name, RobotConfig* out) {
  // Home angles: see the file comment. Same joint pattern for both arms.
  if (name == "ur5e") {
    *out = make_ur("ur5e", {0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996,
                            {0.075, 0.070, 0.060, 0.050, 0.050, 0.045},
                            {0.0, -80.0, -120.0, -25.0, 90.0, 0.0},
                            {180.0, 180.0, 180.0, 180.0, 180.0, 180.0}});
    return true;
  }
  if (name == "ur10e") {
    *out = make_ur("ur10e", {0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655,
                             {0.085, 0.080, 0.085, 0.060, 0.060, 0.050},
                             {0.0, -80.0, -120.0, -25.0, 90.0, 0.0},
                             {120.0, 120.0, 180.0, 180.0, 180.0, 180.0}});
    return true;
  }
  return false;
}

}  // namespace insitu
