#pragma once
/// @file
/// The arm's collision geometry: capsules in the world frame for one configuration.

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// The set of points within radius_m of the segment [a_W, b_W] (world frame, metres).
/// a_W == b_W is a sphere.
struct Capsule {
  Eigen::Vector3d a_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_W = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
};

/// The scanner housing: a capsule of this radius and overall length (cap tips included) behind
/// the scanner's optical window at the S origin, along -z_S: the segment from (0, 0, -(L - r))
/// to (0, 0, -r) in S. The sensor looks along +z_S from the S origin, so nothing of it lies in
/// its own field of view and no return is hidden behind it. A mount that puts S less than
/// kScannerBodyLength_m in front of the flange (the default identity mount puts it on the flange
/// face) makes the housing overlap the wrist, which is harmless; a real sensor's mount has S
/// about its length out. Sized for a wrist-mounted structured-light or time-of-flight sensor.
constexpr double kScannerBodyRadius_m = 0.04;
constexpr double kScannerBodyLength_m = 0.12;

/// The slots of arm_capsules()' output, in this order. `link_radii_m[i]` is the radius of the
/// capsules of link i + 1 (the body moved by joint i + 1).
enum ArmCapsule : int {
  kCapsuleShoulderColumn = 0,  ///< link 1, along the joint-1 axis; never moves (see below)
  kCapsuleShoulderHousing,     ///< link 1, the joint-2 housing
  kCapsuleUpperArm,            ///< link 2
  kCapsuleForearm,             ///< link 3
  kCapsuleWrist1,              ///< link 4
  kCapsuleWrist2,              ///< link 5
  kCapsuleWrist3,              ///< link 6 (the flange)
  kCapsuleScanner,             ///< the scanner body, via the mount X_FS
  kNumArmCapsules
};

/// The arm's capsules in the world frame at joint angles q_rad, for the robot's base pose
/// robot.X_WB and the scanner mount X_FS (scanner in flange). `out` has kNumArmCapsules
/// elements, indexed by ArmCapsule. Neither allocates nor throws.
///
/// The fixed base housing on the mounting surface is not modelled: it cannot move, and what it
/// rests on is its mount. O_i is the origin of DH frame i, z_i its z axis (z_{i-1} is joint i's
/// axis), all from forward_kinematics_frames().
///
/// Arms of the UR family (has_ur_geometry()): the real upper arm and forearm do not lie in the
/// plane of the DH origins O1, O2, O3 but are set off along the parallel joint axes 2-4 by
/// about d4 (the table puts that offset at the wrist, O3 -> O4; kinematically equivalent, as
/// translations along parallel joint axes commute through the chain). With s = d4 (signed)
/// and r_i = link_radii_m[i]:
/// - shoulder column  O0 + r_0 z0 -> O1 (radius r_0): the base joint's housing from the
///   mounting face (its lower cap just touches the base plane z_B = 0) to the shoulder axis;
/// - shoulder housing O1 -> O1 + s z1 (r_0): the joint-2 housing, out to the upper arm;
/// - upper arm        O1 + s z1 -> O2 + s z2 (r_1), the elbow housing in its end cap;
/// - forearm          O2 + s z2 -> O4 = O3 + d4 z3 (r_2), the joint-4 housing in its end cap;
/// - wrist 1          O4 -> O5 (r_3): along the joint-5 axis, joint-4 and -5 housings in its caps;
/// - wrist 2          O5 -> O5 + (d6 / 2) z5 (r_4): the joint-6 housing;
/// - wrist 3          O5 + (d6 / 2) z5 -> O6 - min(r_5, d6 / 2) z6 (r_5): the flange, its cap
///   ending at the flange face.
/// Any other DH table (the stick figure of the table, enlarged where it bends): with
/// P_i = O_{i-1} + d_i z_{i-1} (so O_i = P_i + a_i x_i),
/// - shoulder column  O0 + sign(d1) min(r_0, |d1|) z0 -> P1 (r_0);
/// - shoulder housing P1 -> O1 (r_0);
/// - links 2..6       O_{i-1} -> O_i with radius r_{i-1} + |a_i d_i| / hypot(a_i, d_i), which
///   encloses the L-shaped path O_{i-1} -> P_i -> O_i at radius r_{i-1}.
/// The shoulder column is invariant under every joint (a capsule on the joint-1 axis), so a
/// clearance test learns nothing from it about a path and may leave it out.
void arm_capsules(const RobotConfig& robot, const Pose& X_FS, const JointVector& q_rad,
                  Capsule* out);

/// Same, from the DH frames already computed: X_BL has kNumLinkFrames (7) elements, as written
/// by forward_kinematics_frames() for the same robot. Neither allocates nor throws.
void arm_capsules_from_frames(const RobotConfig& robot, const Pose& X_FS, const Pose* X_BL,
                              Capsule* out);

}  // namespace insitu
