#pragma once
/// @file
/// The SBIC-PRM status of an arm configuration against the workspace map (Torabi & Gupta 2012,
/// section 4.1): free, in collision or unknown, from the arm's capsules (kernels/arm_geometry.h)
/// inflated by a safety margin and the voxels of a VoxelGrid; and the voxels the body meets
/// (for the exploration planner's information gain and the initial free region of section 4.3).
///
/// Geometry, shared by every function here. The counted capsules are all but
/// kCapsuleShoulderColumn (it never moves; pipeline/sim/clearance.h says why). A capsule
/// inflated by margin m is the set of points within radius_m + m of its segment [a_W, b_W].
/// A voxel is MET when its CLOSED cube [lo, lo + res]^3 intersects the inflated capsule, i.e.
/// when the distance from the segment to the cube is <= radius_m + m (touching counts). Voxels
/// outside the grid read unknown, never change, and are met when the inflated capsule reaches
/// the boundary of the grid box or beyond (some point with a coordinate <= box min or >= box
/// max): "the body leaves the grid".
///
/// Status (schemas/config_status.h): kCollision if any counted capsule meets an occupied voxel;
/// else kUnknown if any meets an unknown voxel or leaves the grid; else kFree. Collision always
/// beats unknown. Witness: kCollision -> the index of a met occupied voxel; kUnknown ->
/// ConfigCheck::kOutsideGrid whenever any counted capsule leaves the grid (the status can then
/// never become free, so the planner may stop waiting for it), else the index of a met unknown
/// voxel; kFree -> ConfigCheck::kNone. Which met voxel is reported is deterministic for a given
/// function, map and capsules, but may differ between the functions.
///
/// Exactness: the fast functions decide a block or voxel by sufficient bounds from its centre's
/// distance to the segment (see arm_map_check.cpp), and every voxel those leave open by the
/// exact segment-to-box distance; they and the reference can then only differ for bodies
/// tangent to a voxel to within rounding (~1e-15 m).
///
/// Which to use: ArmMapChecker (a per-map summary, refresh() after each map update) is the fast
/// one, for SBIC-PRM's samples and edges: ~1.5 us per configuration on the chair workspace at
/// 2 cm (1 M voxels, 45% unknown; bench/arm_map_check_bench.cpp), 20-35x faster than FCL on
/// OctoMap trees. capsules_status() needs no set-up and does not allocate, at 8-25x its cost.
///
/// `capsules` has kNumArmCapsules elements indexed by ArmCapsule (world frame W, metres). An
/// inflated radius radius_m + margin < 0 is an empty body (meets nothing); a capsule with a
/// NaN coordinate or radius counts as leaving the grid (unknown, never free).

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/arm_geometry.h"
#include "kernels/parallel.h"
#include "schemas/config_status.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "schemas/voxel_grid.h"

namespace insitu {

struct ArmMapCheckConfig {
  double margin_m = 0.03;  ///< safety margin added to every capsule radius, metres, >= 0
};

/// Squared distance (m^2) from the segment [a_W, b_W] to the closed axis-aligned box
/// [lo_W, hi_W] (lo_W <= hi_W componentwise); 0 when they intersect. Exact up to rounding: the
/// distance is evaluated at the minimiser of the convex piecewise-quadratic f(t), found on its
/// linear-derivative piece between breakpoints. a_W == b_W gives the point-to-box distance.
double segment_box_distance_sq(const Eigen::Vector3d& a_W, const Eigen::Vector3d& b_W,
                               const Eigen::Vector3d& lo_W, const Eigen::Vector3d& hi_W);

/// True when the closed cube of voxel `ijk` (inside the grid or not: only its geometry is
/// used) meets `capsule` inflated by margin_m.
bool capsule_meets_voxel(const VoxelGrid& map, const Capsule& capsule, double margin_m,
                         const Eigen::Vector3i& ijk);

/// True when `capsule` inflated by margin_m leaves the grid, i.e. meets a voxel outside it
/// (see the file comment).
bool capsule_leaves_grid(const VoxelGrid& map, const Capsule& capsule, double margin_m);

/// Status of the counted capsules inflated by config.margin_m against `map` (see the file
/// comment for the exact contract): ArmMapChecker's block search, with every block's content
/// read from the voxels on the way. Neither allocates nor throws. For many checks against one
/// map version ArmMapChecker::check() is faster and returns the same status.
ConfigCheck capsules_status(const VoxelGrid& map, const Capsule* capsules /*kNumArmCapsules*/,
                            const ArmMapCheckConfig& config);

/// The plain scalar reference of capsules_status(): every voxel of each counted capsule's
/// bounding box, each tested with segment_box_distance_sq(). Same contract; witnesses are the
/// first met voxel in (capsule, index) order. Neither allocates nor throws.
ConfigCheck capsules_status_reference(const VoxelGrid& map, const Capsule* capsules,
                                      const ArmMapCheckConfig& config);

/// capsules_status() of arm_capsules(robot, X_FS, q_rad) (X_FS: the scanner S in the flange F;
/// q_rad: radians). Neither allocates nor throws.
ConfigCheck config_status(const VoxelGrid& map, const RobotConfig& robot, const Pose& X_FS,
                          const JointVector& q_rad, const ArmMapCheckConfig& config);

/// The linear indices (VoxelGrid::index) of the grid voxels in `state` (kUnknown, kFree or
/// kOccupied) met by the counted capsules inflated by margin_m, each voxel once, in ascending
/// order. Writes the first min(count, capacity) of them to `out` (capacity elements; may be
/// null when capacity is 0) and returns the total count. Voxels outside the grid are not
/// counted (capsule_leaves_grid() tells whether there are any). Neither allocates nor throws.
std::size_t met_voxels(const VoxelGrid& map, const Capsule* capsules, double margin_m,
                       std::uint8_t state, std::size_t capacity, std::uint32_t* out);

/// Sets every unknown grid voxel met by the counted capsules inflated by margin_m to kFree:
/// the paper's "small initial free region around the home configuration" (section 4.3), whose
/// truth is that the arm is standing there. Returns how many voxels changed. Neither allocates
/// nor throws.
std::size_t free_body_region(VoxelGrid* map, const Capsule* capsules, double margin_m);

/// The fast status check for SBIC-PRM: a map reference plus a two-level summary of it (per
/// brick of 4^3 voxels and per super-brick of 16^3 voxels: which states occur), so that whole
/// free (or, once an unknown voxel is found, non-occupied) blocks are skipped, bricks whose
/// voxels are all met (centre within radius - sqrt(3) res of the segment) are decided without
/// a distance test, and only the bricks that straddle a capsule's surface are examined voxel
/// by voxel.
///
/// Lifetime: the map must outlive the checker and not move. The summary describes the map as
/// it was at construction or at the last refresh(): call refresh() after every map update
/// (check() on a changed map without refresh() may return a wrong status). check() is const,
/// keeps no state between calls and may run on many threads at once; refresh() may not run
/// concurrently with check().
class ArmMapChecker {
 public:
  /// Builds the summary (refresh()). @throws std::invalid_argument if config.margin_m is
  /// negative or not finite.
  ArmMapChecker(const VoxelGrid& map, const ArmMapCheckConfig& config,
                Parallelism parallelism = {});

  /// Rebuilds the summary from the map: O(voxels), in parallel over brick layers; the result
  /// does not depend on parallelism.threads.
  void refresh(Parallelism parallelism = {});

  /// Same status as capsules_status(map, capsules, config) (see the file comment). Neither
  /// allocates nor throws.
  ConfigCheck check(const Capsule* capsules /*kNumArmCapsules*/) const;
  /// check() of arm_capsules(robot, X_FS, q_rad).
  ConfigCheck check(const RobotConfig& robot, const Pose& X_FS, const JointVector& q_rad) const;

  const VoxelGrid& map() const { return *map_; }
  const ArmMapCheckConfig& config() const { return config_; }

  /// Brick edge in voxels, and super-brick edge in bricks.
  static constexpr int kBrick = 4;
  static constexpr int kSuper = 4;

 private:
  struct Summary;  // a read-only view of the flags below, for the shared search
  const VoxelGrid* map_;
  ArmMapCheckConfig config_;
  Eigen::Vector3i brick_dims_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i super_dims_ = Eigen::Vector3i::Zero();
  /// Per brick / super-brick, x fastest: bit (1 << state) set when a voxel in it has that
  /// state (only voxels inside the grid count).
  std::vector<std::uint8_t> brick_flags_;
  std::vector<std::uint8_t> super_flags_;
};

}  // namespace insitu
