#pragma once
/// @file
/// The MER exploration gain of a candidate scanner pose (Torabi & Gupta 2012, section 4.2 and
/// Algorithm 3; Torabi, Kazemi & Gupta 2007): how much a scan from there is expected to tell
/// about the unknown modeling view configurations Q_um, on the three-state occupancy grid.
///
/// The formula. Let U be the unknown voxels, B(q) the voxels the arm body meets at
/// configuration q, and for each listed voxel v
///
///     w_v = |{ q in Q_um : v in B(q) ∩ U }|                     (the caller's weight)
///
///     gain(X_WS) = sum_v  w_v * P_see(v | X_WS)
///
///     P_see(v | X_WS) = 0                       if c_v is outside the field of view,
///                     = prod_{u in R(v), u != v} tau(u)   otherwise,
///
///     tau(free) = 1,   tau(occupied) = 0,   tau(unknown) = 1 - p_occ,
///
/// where c_v is the centre of v, R(v) the voxels the segment from the scanner origin o_S to c_v
/// passes through (an exact 3-D DDA over the unbounded lattice: voxels outside the grid are
/// unknown), v itself excluded, and p_occ = ExplorationGainConfig::prior_occupancy. The field of
/// view is the cone of apex o_S, axis +z_S and half-angle fov_rad / 2, cut to the distances
/// |c_v - o_S| in [min_range_m, max_range_m]; a centre at distance 0 has no direction and is
/// outside.
///
/// Why this is the occupancy-grid MER. Under the prior, unknown voxels are independently
/// occupied with probability p_occ; a scan ray reaches v (and so decides v, free or occupied)
/// exactly when every voxel before it on the ray is free, which has probability P_see(v). A
/// configuration q in Q_um is unknown because its body meets unknown voxels; its status is
/// resolved voxel by voxel as the voxels of B(q) ∩ U are observed, so the expected information
/// a scan gives about q is counted, as in the paper ("the key underlying geometric computation
/// is that of determining the expected volume of the visible unknown region ... occupied by the
/// robot at a given configuration"), by the expected number of voxels of B(q) ∩ U it observes,
/// sum_{v in B(q) ∩ U} P_see(v). Algorithm 3 sums that over q in Q_um; exchanging the two sums
/// gives the weighted sum over voxels above. (Each observed voxel removes H(p_occ) bits of
/// workspace entropy; that constant factor is dropped as it does not change the argmax.)
///
/// The prior, p_occ = 0.1 by default. A per-voxel prior is a mean free path through unknown
/// space: a ray crosses L metres of it unblocked with probability (1 - p_occ)^(L / res) =
/// exp(-L / lambda), lambda = -res / ln(1 - p_occ). At the 2 cm of the bundled scenes, 0.1 gives
/// lambda = 19 cm, the size of a tabletop object: the unknown inside of an object, or a region
/// of that size, mostly blocks a ray (30 cm: 0.2 left), while a thin unknown shell barely does
/// (4 cm: 0.81). The maximum-entropy 0.5 (OctoMap's "unknown") gives lambda = 2.9 cm: unknown
/// space becomes an opaque fog (30 cm: 3e-5), so early in a run, when the roadmap lies in the
/// first scan's free cone and Q_um is buried behind tens of centimetres of unknown space, every
/// node's gain would be a vanishing number and the argmax (and the paper's "no progress"
/// threshold on it) would carry no information; it also ignores that most unknown space around
/// an object is in fact free. At another resolution keep lambda: p_occ = 1 - exp(-res / 0.19).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/scanner_config.h"
#include "schemas/voxel_grid.h"

namespace insitu {

struct ExplorationGainConfig {
  /// Apex angle of the field-of-view cone (the scanner's fov_deg), radians, in (0, pi].
  double fov_rad = deg_to_rad(45.0);
  /// The distances of a voxel centre from the scanner origin that count as in view, metres,
  /// 0 <= min_range_m < max_range_m, finite (the scanner's range limits).
  double min_range_m = 0.05;
  double max_range_m = 3.0;
  /// p_occ: prior probability that an unknown voxel is occupied, in [0, 1]; see the file
  /// comment for the default.
  double prior_occupancy = 0.1;

  /// The field of view and range limits of `scanner`, with the given p_occ.
  static ExplorationGainConfig for_scanner(const ScannerConfig& scanner, double prior_occupancy);

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// Scores `num_poses` scanner poses against the listed voxels: gain[p] = gain(X_WS[p]) of the
/// file comment.
///
/// Inputs: voxel_index[i] (i < num_voxels) is a linear index (VoxelGrid::index) of `map`,
/// < map.size(), and weight[i] >= 0 its w_v (finite); an index may repeat (its weights add up).
/// X_WS[p] is the scanner frame S in the world W (the scanner looks along +z_S), metres; a pose
/// with a non-finite entry scores 0. Output: gain has num_poses entries, overwritten.
/// Precondition: config.is_valid(); every map state is kUnknown, kFree or kOccupied.
///
/// Poses are spread over parallelism.threads tasks; each pose's sum runs in one task in a fixed
/// order, so the output is bit-identical at any thread count. It equals
/// exploration_gain_reference() to rounding (relative 1e-12 in practice), except that a voxel
/// centre lying on the cone or a range limit to within rounding may be counted by one and not
/// the other, and a ray through a voxel edge or corner to within rounding may pass a different
/// neighbour. Neither allocates (beyond std::execution's tasks) nor throws.
///
/// This form walks every ray voxel by voxel; ExplorationGain below computes the same gains
/// faster with scratch memory (it crosses whole free or unknown cubes of the map at once).
void exploration_gain(const VoxelGrid& map, std::size_t num_voxels,
                      const std::uint32_t* voxel_index, const float* weight,
                      std::size_t num_poses, const Pose* X_WS,
                      const ExplorationGainConfig& config, Parallelism parallelism,
                      double* gain);

/// The exploration gain with reusable scratch: what the exploration planner should keep and
/// call at every iteration. compute() has the contract of exploration_gain(), except that its
/// scratch grows to the largest inputs seen and is then reused (it allocates only when an input
/// is larger than any before): a pyramid of the map's aligned cubes of 8, 16, 32 and 64 voxels
/// telling which are all free, all unknown or all occupied (a ray crosses such a cube in one
/// step, and ends there if the cube holds its target), and the listed voxels sorted by blocks of
/// 8^3 voxels with a bounding sphere per block (a block out of view is skipped whole). The gains
/// agree with exploration_gain() to rounding (the sums run in another order, and a ray through
/// a cube's edge to within rounding may pass another neighbour) and are bit-identical at any
/// thread count.
///
/// Cost: one ray per pose-voxel pair in view (the culling costs little), about 0.25 us per ray
/// on a map carved by a few scans, whose free/unknown borders are ragged and are walked voxel by
/// voxel (bench/exploration_gain_bench.cpp). Poses in random directions, as a roadmap's nodes,
/// see a few percent of the pairs; poses all looking at the listed voxels see most of them.
class ExplorationGain {
 public:
  /// Levels of the cube pyramid.
  static constexpr int kNumCubeLevels = 4;

  void compute(const VoxelGrid& map, std::size_t num_voxels, const std::uint32_t* voxel_index,
               const float* weight, std::size_t num_poses, const Pose* X_WS,
               const ExplorationGainConfig& config, Parallelism parallelism, double* gain);

 private:
  // A group of listed voxels that share an 8^3 block of the map: entries [begin, end) of the
  // sorted arrays, and the bounding sphere of their centres (world frame, metres).
  struct Group {
    std::uint32_t begin = 0, end = 0;
    double center_W[3] = {0, 0, 0};
    double radius_m = 0;
  };

  // Per cube of level l (8 << l voxels a side, x fastest): the OR of (1 << state) over its
  // voxels inside the map.
  std::vector<std::uint8_t> cubes_[kNumCubeLevels];
  std::vector<std::uint64_t> sort_keys_;
  // The listed voxels in block order (structure of arrays).
  std::vector<std::int32_t> ijk_[3];
  std::vector<double> center_W_[3];
  std::vector<float> weight_;
  std::vector<Group> groups_;
};

/// The plain version of exploration_gain() (same contract, serial): for every pose and every
/// listed voxel, the field-of-view test by angle, and a classic Amanatides-Woo walk from the
/// scanner's voxel multiplying tau of every voxel before v. Kept as the reference the fast
/// kernels are tested against.
void exploration_gain_reference(const VoxelGrid& map, std::size_t num_voxels,
                                const std::uint32_t* voxel_index, const float* weight,
                                std::size_t num_poses, const Pose* X_WS,
                                const ExplorationGainConfig& config, double* gain);

}  // namespace insitu
