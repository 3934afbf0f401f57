#pragma once
/// @file
/// Turns the wrist so that the scanner looks at a point: joints 4 and 5 of a six-joint arm are
/// changed (joints 1-3 and 6 stay) until the scanner's +z axis passes through p_W. For an
/// exploration view aimed at unknown space from a configuration the robot can already reach: a
/// wrist motion is short, and joints 1-3, which place the wrist, keep where the roadmap put them.
///
/// The problem: with d_S = R_WS(q)^T (p_W - o_S(q)) the direction to the point in the scanner
/// frame S, find (q4, q5) with d_S.x = d_S.y = 0 and d_S.z > 0. Gauss-Newton on the unit
/// vector's (x, y), with a central-difference Jacobian, from the given configuration.

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// Aims *q_rad (in place: joints 4 and 5 only, i.e. indices 3 and 4) at p_W, from up to
/// eight starts (the given wrist, then joint 4 turned by quarter turns and joint 5 by a half
/// turn); returns whether the scanner's axis ends within tolerance_rad of the direction to p_W
/// (looking at it, not away). X_FS is the scanner in the flange frame. On failure *q_rad holds
/// the last iterate. The joint limits are not checked (the caller's planner checks the
/// configuration).
bool aim_wrist(const RobotConfig& robot, const Pose& X_FS, const Eigen::Vector3d& p_W,
               JointVector* q_rad, double tolerance_rad = 0.02);

/// The angle between the scanner's +z axis at q_rad and the direction from its origin to p_W,
/// radians in [0, pi] (pi if p_W is at the origin).
double aim_error_rad(const RobotConfig& robot, const Pose& X_FS, const Eigen::Vector3d& p_W,
                     const JointVector& q_rad);

}  // namespace insitu
