#pragma once
/// @file
/// The modeling next-best-view votes of the paper (Torabi & Gupta 2012, section 3.5,
/// Algorithm 2): every target patch adds one vote to every viewpoint of the viewpoint space V
/// (schemas/view_tensor.h) that sees it; the viewpoints are then ranked by their votes
/// (kernels/view_selection.h).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/scanner_config.h"
#include "schemas/target_set.h"
#include "schemas/view_tensor.h"
#include "schemas/voxel_grid.h"

namespace insitu {

namespace detail {
struct ViewVoterScratch;  // kernels/view_votes.cpp
}  // namespace detail

/// What "viewpoint v sees target (tp, n)" means; see ViewVoter::vote().
struct ViewVoteConfig {
  /// Observation cone: the ray from tp to the viewpoint makes at most this angle with n,
  /// radians, in (0, pi/2]. The scanner's breakdown angle (scene default 70 degrees).
  double breakdown_angle_rad = deg_to_rad(70.0);
  /// Apex angle of the scanner's field-of-view cone, radians, in (0, pi).
  double fov_rad = deg_to_rad(45.0);
  /// The viewpoint's distance to tp is within [min_range_m, max_range_m], metres.
  double min_range_m = 0.05;
  double max_range_m = 3.0;
  /// Whether unknown voxels (and anything outside the map) block the segment, besides the
  /// occupied ones.
  bool unknown_occludes = false;
  /// The first part of the segment from tp, metres, is not checked: tp lies within d_res of the
  /// seen surface, whose own occupied voxels must not occlude it. In [0, min_range_m).
  double occlusion_start_m = 0.04;

  /// The scanner's breakdown angle, field of view and range, the other fields at their defaults.
  static ViewVoteConfig for_scanner(const ScannerConfig& scanner);
  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// What one vote() did (sums over all targets; identical at any thread count).
struct ViewVoteStats {
  std::size_t targets = 0;
  /// (target, position) pairs with the position usable (inside the map, not occupied), inside
  /// the target's observation cone and within range.
  std::uint64_t cap_pairs = 0;
  /// Of those, the pairs whose segment is not occluded.
  std::uint64_t visible_pairs = 0;
  /// Sum of the tensor: every (target, viewpoint) vote.
  std::uint64_t votes = 0;
};

/// The vote kernel. Owns its scratch memory (the map's occluder summary, the orientation
/// pattern table, per-task candidate lists, segment columns and difference rows) and reuses it
/// from call to call; one ViewVoter must not run two vote() calls at once.
///
/// How (kernels/view_votes.cpp, with the pieces of kernels/view_pattern_table.h,
/// view_occluders.h and view_walks.h), per (sphere, ip) row of 32 positions:
///  - cap: per target, a bound on the row's circle skips rows no position of which can be in
///    its cap; then the cap and range test of each position (vectorised);
///  - visibility, per position and candidate target: the map's occluders are summarised once
///    per call as a 64-bit mask per 4x4x4-voxel brick and, per octant of directions, the
///    largest occluder-free cube of bricks ahead of every brick; the walk steps voxel by voxel
///    (Amanatides-Woo) only in bricks that hold an occluder, jumps through the free cubes
///    elsewhere, and stops where the segment enters a free box grown around the position;
///    on CPUs with AVX-512 (F, VL, DQ, BW; checked at run time, the rest of the build stays
///    baseline x86-64) sixteen segments are walked at once in the lanes of two sets of vector
///    registers, each lane taking the scalar walk's decisions with its expressions, so both
///    walks give the same tensor (set_vector_walk());
///  - votes: the set of orientations whose FOV cone holds the ray depends only on the ray's
///    direction; a table built once per field of view gives, per cell of directions, the runs
///    of orientation bins certainly inside for every direction of the cell (one run per
///    orientation row, added to difference rows that are prefix-summed per position), and the
///    few bins on the cone's edge, tested exactly with the dot product of 5 below.
class ViewVoter {
 public:
  explicit ViewVoter(Parallelism parallelism = {});
  ~ViewVoter();
  ViewVoter(const ViewVoter&) = delete;
  ViewVoter& operator=(const ViewVoter&) = delete;

  /// Fills `tensor` (resized to space.sphere_count() spheres if it has another count; every
  /// counter is overwritten) with, for every viewpoint v = (s, ip, jp, io, jo), the number of
  /// the n targets it sees. Target i is the point tp = position_W[3i .. 3i+2] with normal
  /// n = normal_W[3i .. 3i+2] (3 x n floats each, world frame, metres; the data of TargetSet's
  /// 3 x N matrices; n is used as given, it should be unit). With p = space.position_W(s, ip, jp)
  /// and a = ViewSpace::axis_W(io, jo), v sees target i iff all of:
  ///  1. position: the voxel of p (map.voxel_of) is inside the map and not occupied;
  ///  2. cap: n . d >= cos(breakdown_angle) * L, where d = p - tp and L = |d|;
  ///  3. range: min_range_m <= L <= max_range_m;
  ///  4. visibility: the segment from p0 = tp + occlusion_start_m * d / L to p passes through no
  ///     occupied voxel (and, with unknown_occludes, no unknown voxel nor any point outside the
  ///     map), "passes through" being the voxel sequence of an exact 3-D DDA (Amanatides & Woo)
  ///     of the segment, from the voxel of p0 to the voxel of p inclusive;
  ///  5. field of view: -a . d >= cos(fov / 2) * L (the ray from p to tp inside the FOV cone).
  /// Precision: every quantity above is computed in double from the float targets (converted
  /// exactly) and ViewSpace's double tables. The accelerations only skip work whose outcome is
  /// certain with a margin far above rounding (cap rows: 1e-9 relative; FOV bins: a . e off the
  /// threshold by more than 3e-13 L, against ~1e-15 L of rounding; free boxes and cubes: whole
  /// voxels), so the tensor equals a direct evaluation of 1-5 for every viewpoint except at
  /// ties: a value equal to its threshold to within rounding, or a segment through a voxel edge
  /// or corner to within rounding (the walk's voxel sequence can then differ from another
  /// exact DDA's). Tests (tests/kernels/view_votes_test.cpp) compare with a brute force.
  ///
  /// Work: positions are the unit of parallel work (a task computes all 32 x 1024 counters of a
  /// (sphere, ip) row; tasks take rows from a shared counter), so no two tasks write the same
  /// counter and the result does not depend on parallelism.threads. Allocates only when n, the
  /// map's size, the thread count or the sphere count grows past an earlier call's (and builds
  /// the pattern table on the first call and when fov_rad changes).
  /// @throws std::invalid_argument if !config.is_valid().
  ViewVoteStats vote(std::size_t n, const float* position_W, const float* normal_W,
                     const VoxelGrid& map, const ViewSpace& space, const ViewVoteConfig& config,
                     ViewTensor* tensor);
  /// The same for all targets of `targets`.
  ViewVoteStats vote(const TargetSet& targets, const VoxelGrid& map, const ViewSpace& space,
                     const ViewVoteConfig& config, ViewTensor* tensor) {
    return vote(targets.size(), targets.position_W().data(), targets.normal_W().data(), map, space,
                config, tensor);
  }

  Parallelism parallelism() const { return parallelism_; }

  /// Whether vote() may walk the segments eight at a time with AVX-512 (the default; used only
  /// where the CPU has it) or must use the portable scalar walk. Both take the same decisions,
  /// so the tensor is the same; the switch is for tests and benchmarks.
  void set_vector_walk(bool enabled) { vector_walk_ = enabled; }
  /// True if the AVX-512 walk is enabled and this CPU has it.
  bool vector_walk() const;

 private:
  Parallelism parallelism_;
  bool vector_walk_ = true;
  std::unique_ptr<detail::ViewVoterScratch> scratch_;
};

}  // namespace insitu
