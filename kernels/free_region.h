#pragma once
/// @file
/// The free space a run may assume before its first scan (Torabi & Gupta 2012, section 4.3:
/// "a small initial free area around" the home configuration): where the arm's own body stands
/// at home and near it, and the space beside its base that the arm needs to turn at all. Both
/// are given as configurations or capsule sets; the caller marks the voxels they fill free
/// (free_body_region(), kernels/arm_map_check.h).

#include <array>
#include <vector>

#include "kernels/arm_geometry.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// The configurations whose bodies make up the region around home: a grid over the box
/// home +- arm_rad on joints 1-3 and 6 and home +- wrist_rad on joints 4 and 5, with five values
/// on joints 1-3, seven on 4-5 and three on 6 (each grid holds its centre, so home is one of
/// them), clamped to the joint limits; joint 1 varies fastest. In the workspace this is the
/// arm's body near home plus a ball around the wrist, in which the scanner may turn to look
/// around (the wrist links are short). Both half-widths <= 0 give home alone. Angles in radians.
std::vector<JointVector> home_region_configs(const RobotConfig& robot, const JointVector& home_rad,
                                             double arm_rad, double wrist_rad);

/// The margin with which each of home_region_configs()' bodies is freed, so that the region is
/// the same at any map resolution. The grid's bodies leave gaps between them (two neighbouring
/// samples of a wrist joint are 30 degrees apart, ~10 cm at the scanner): a configuration
/// between samples bulges up to a few centimetres past their union. A voxel is freed when its
/// cube meets a sample's inflated body, so the freed cubes bridge those gaps where the cubes
/// are as large as `dense_cell_m` (the voxel size at which the grid is dense enough: its
/// configurations are then free), and a finer map splits them and reopens the gaps, leaving
/// the roadmap near home unknown (README "Map resolution"). Below that cell each body is freed
/// with margin_m plus half the difference, so that the freed cubes reach about as far past the
/// bodies as the coarse map's do; at dense_cell_m and coarser it is margin_m alone. Metres.
double home_region_margin(double margin_m, double resolution_m, double dense_cell_m);

/// The base region: the shoulder housing and the first `upper_arm_m` metres of the upper arm,
/// swept over joint 1 at every 5 degrees of [0, 360) and over joint 2 at every 10 degrees of
/// [-180, 180] within its limits, keeping only the poses that raise the upper arm from the
/// shoulder (its direction has a non-negative component along the base's z axis: below it lies
/// the base's support); the other joints at robot.home_rad. The capsules past the upper arm are
/// made empty (radius -1000 m, so that radius + any margin is negative). One capsule set
/// (kNumArmCapsules, ArmCapsule order, world frame) per kept pose, joint 1 outermost.
std::vector<std::array<Capsule, kNumArmCapsules>> base_region_bodies(const RobotConfig& robot,
                                                                     const Pose& X_FS,
                                                                     double upper_arm_m);

}  // namespace insitu
