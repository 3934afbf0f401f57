#pragma once
/// @file
/// Keeping the robot's own body out of the map: a range return on the arm itself is not an
/// obstacle (the paper's robot never sees itself as one).

#include <cstddef>
#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "kernels/arm_geometry.h"
#include "kernels/parallel.h"

namespace insitu {

/// Clears end_is_hit[i] for every end point end_W[i] (world frame, metres) that lies within
/// radius_m + margin_m of the axis segment a_W..b_W of any capsule in `body_W` (the robot at the
/// configuration of the scan, world frame). Such a ray then frees the voxels up to the robot
/// and leaves the voxel of its end point as it was (see integrate_rays()).
///
/// `margin_m` (>= 0) absorbs range noise and the gap between the capsules and the body the
/// scanner sees. Shapes: end_W and end_is_hit have n entries; entries already 0 are skipped.
/// Returns how many hits were cleared. Deterministic at any parallelism.threads; neither
/// allocates (beyond std::execution's tasks) nor throws.
std::size_t exclude_body_hits(std::size_t n, const Eigen::Vector3d* end_W,
                              std::span<const Capsule> body_W, double margin_m,
                              Parallelism parallelism, std::uint8_t* end_is_hit);

/// Distance from p_W to the axis segment of `capsule` (metres; minus the radius gives the
/// distance to its surface).
double distance_to_capsule_axis(const Capsule& capsule, const Eigen::Vector3d& p_W);

}  // namespace insitu
