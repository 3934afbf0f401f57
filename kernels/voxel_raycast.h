#pragma once
/// @file
/// Integrating one scan's ranging rays into the workspace map: the update of the paper's
/// section 3.2 ("the voxel hit by the ranging ray is categorized as obstacle, the intermediate
/// voxels along the ranging ray will be considered as free, and the region behind the hit
/// voxel stays as it was"), as a 3-D DDA (Amanatides & Woo 1987) over a dense VoxelGrid.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "schemas/voxel_grid.h"

namespace insitu {

/// What a scan's rays do to a voxel that an EARLIER scan left occupied and that they only pass.
/// Within one scan the order never matters: a voxel that one ray ends in (a hit) and another
/// passes is occupied (as in OctoMap's computeUpdate, which removes a scan's free cells that are
/// also its occupied cells).
enum class OccupiedPolicy : std::uint8_t {
  /// The paper's rule: every voxel a ray passes becomes free, whatever it was. It is what
  /// OctoMap does when one observation decides (prob_hit 0.97, prob_miss 0.03, clamping
  /// 0.1 / 0.9): the latest scan that saw a voxel sets it. Rays grazing a surface seen earlier
  /// can free voxels of that surface.
  kLatestScanWins,
  /// Occupied stays occupied; a passing ray frees only unknown voxels (conservative for
  /// collision checking; a wrong hit is never removed).
  kKeepOccupied,
};

/// Integrates n rays of one scan into `grid`.
///
/// Ray r runs from origin_W (the scanner's origin, world frame, metres; shared by all rays) to
/// end_W[r] (world frame, metres). The voxels it passes — from the voxel of origin_W, or the
/// voxel where it enters the grid, up to but excluding the voxel of end_W[r] — become free
/// (subject to `policy`). If end_is_hit[r] != 0 the voxel of end_W[r] becomes occupied; if
/// end_is_hit[r] == 0 (a beyond-range ray: the caller puts end_W[r] at max range; or a ray that
/// hit the robot itself) that voxel is left as it was. This is exactly the cell set of OctoMap's
/// computeRayKeys (origin voxel included, end voxel excluded; nothing when both are the same voxel).
///
/// Box clipping: only the part of a ray inside the grid counts. A ray whose end lies outside the
/// grid frees every grid voxel it passes up to where it leaves the grid, and marks nothing
/// occupied. Voxels outside the grid do not exist (they read as unknown).
///
/// Shapes: end_W and end_is_hit have n entries. A ray whose end point is not finite (NaN) is
/// ignored: that is how a caller passes a no-return pixel, which changes nothing. A ray of zero
/// length only marks its hit.
///
/// Determinism: a first pass writes only kFree, a second only kOccupied, so the result does not
/// depend on the order of rays nor on parallelism.threads. It equals integrate_rays_reference()
/// voxel for voxel, except possibly for a ray that runs through a voxel edge or corner to within
/// rounding (~1e-13 voxel), where the two traversals may settle the tie differently.
/// Neither allocates (beyond std::execution's own tasks) nor throws.
void integrate_rays(std::size_t n, const Eigen::Vector3d& origin_W, const Eigen::Vector3d* end_W,
                    const std::uint8_t* end_is_hit, OccupiedPolicy policy, Parallelism parallelism,
                    VoxelGrid& grid);

/// The plain, serial, one-ray-at-a-time version of integrate_rays() (same contract), with the
/// classic Amanatides-Woo traversal (one boundary crossing at a time, as OctoMap's
/// computeRayKeys), kept as the reference the optimised kernel is tested against.
void integrate_rays_reference(std::size_t n, const Eigen::Vector3d& origin_W,
                              const Eigen::Vector3d* end_W, const std::uint8_t* end_is_hit,
                              OccupiedPolicy policy, VoxelGrid& grid);

}  // namespace insitu
