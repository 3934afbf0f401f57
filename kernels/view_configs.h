#pragma once
/// @file
/// From a viewpoint (a scanner position and viewing axis, as the modeling NBV planner gives
/// it: the paper's five-tuple, roll immaterial for the conical field of view) to the arm
/// configurations that realise it (Torabi & Gupta 2012, section 4.3: "SBIC-PRM invokes inverse
/// kinematics to determine a finite set of manipulator configurations").

#include <cstddef>

#include <Eigen/Core>

#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// The scanner pose X_WS (S in the world W) whose origin is p_W (metres) and whose +z axis is
/// axis_W (unit, world frame), rolled by roll_rad about that axis.
///
/// Roll reference (roll_rad = 0): +y_S (the image's down direction, contract section 5) as
/// close as possible to the world's -z, so that images come out upright, as in
/// tests/support/analytic_scans.h's look_at(); +x_S = y_S x z_S. When the axis is within 1e-6
/// rad of vertical (-z_W has no usable projection) the reference for +y_S is +x_W instead.
/// A positive roll turns x_S toward y_S: R_WS = R_WS(0) * Rz(roll_rad).
Pose viewpoint_pose(const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis_W, double roll_rad);

/// Every inverse-kinematics solution inside the joint limits (inverse_kinematics() of
/// kernels/ur_kinematics.h, up to 8 per roll) for num_rolls rolls roll_k = k * 2 pi / num_rolls
/// (k = 0 .. num_rolls - 1) of the viewpoint (p_W, axis_W), through the mount X_FS (the
/// scanner S in the flange F): X_WF = X_WS * X_FS^-1, X_BF = X_WB^-1 * X_WF with X_WB =
/// robot.X_WB.
///
/// Count first: writes the first min(total, capacity) configurations (radians) to `out`
/// (capacity elements; may be null when capacity is 0) in (roll, IK branch) order and, when
/// roll_index is not null, the roll index k of each to roll_index (capacity elements); returns
/// the total count over all rolls. An unreachable viewpoint, a DH table that is not of the UR
/// family, or num_rolls <= 0 give 0. Neither allocates nor throws.
std::size_t view_configurations(const RobotConfig& robot, const Pose& X_FS,
                                const Eigen::Vector3d& p_W, const Eigen::Vector3d& axis_W,
                                int num_rolls, std::size_t capacity, JointVector* out,
                                int* roll_index);

}  // namespace insitu
