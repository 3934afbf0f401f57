#pragma once
/// @file
/// TargetStage: the target patches of the paper (Torabi & Gupta 2012, sections 3.3-3.4,
/// Algorithm 1), kept up to date scan after scan; their number is the termination criterion of
/// section 5.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/kdtree.h"
#include "kernels/occlusion_normals.h"
#include "kernels/parallel.h"
#include "kernels/range_discontinuity.h"
#include "kernels/scan_visibility.h"
#include "kernels/surface_boundary.h"
#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scan.h"
#include "schemas/scanner_config.h"
#include "schemas/target_set.h"
#include "stages/buffer_keys.h"
#include "stages/spatial_hash.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// Where the neighbours of a near target's PCA come from.
enum class NearNormalSource : std::uint8_t {
  /// The occlusion-surface points of the scan only: the normal of the occlusion surface, which
  /// is the tangent plane of the object along a smooth silhouette (see TargetStage).
  kOcclusionSurface,
  /// The object cloud and the occlusion-surface points together (the paper's section 3.4 prose).
  kObjectAndOcclusion,
};

struct TargetConfig {
  /// d_res: targets are sampled on occlusion lines within this distance (along the line) of the
  /// seen end, metres, > 0. The paper's map resolution.
  double d_res_m = 0.02;
  /// Between targets along a line, metres, > 0 (<= d_res_m, or lines give no target).
  double spacing_m = 0.005;
  /// PCA neighbourhood of the normals, metres, > 0 (the paper's 4 cm).
  double pca_radius_m = 0.04;
  /// Fewer PCA neighbours than this (>= 3): the normal is taken from the occlusion line instead
  /// (TargetSet::pca_normal 0).
  int min_neighbours = 8;
  /// No two targets lie closer than this (a new one that would is merged into the older one),
  /// metres, >= 0. Below spacing_m, so that the samples of one line are never merged (they are
  /// exactly spacing_m apart), while those of neighbouring pixels' lines (a pixel pitch, 2-4 mm
  /// at 0.5-1 m) mostly are.
  double merge_distance_m = 0.004;
  /// Range-jump rule (kernels/range_discontinuity.h DiscontinuityRule): noise sigmas, > 0, and
  /// the steepest incidence of a continuous surface, radians (< 0: the scanner's breakdown angle).
  double jump_noise_sigmas = 4.0;
  double max_incidence_rad = -1.0;
  /// Whether returns on the image border border the unknown outside the field of view.
  bool image_border = true;
  /// A scan observes a point up to this far behind its seen surface (range noise, the
  /// interpolation between pixels), metres, >= 0.
  double seen_tolerance_m = 0.004;
  NearNormalSource near_normals = NearNormalSource::kOcclusionSurface;

  /// Targets on the model's open boundary (step 6 of TargetStage). false: Algorithm 1 alone,
  /// the paper's targets (`--targets paper`).
  bool boundary_targets = true;
  /// Which model points are boundary points (kernels/surface_boundary.h). Its radius, 1.5 cm,
  /// holds ~150 model points at the model's 2 mm spacing; every point within 1.06 cm of a
  /// straight edge then has an empty sector wider than pi / 2.
  BoundaryRule boundary{};
  /// The model points tested: the first (in model order) in each cube of this edge, metres,
  /// > 0. Below radius * cos(max_gap / 2) - spacing, so that the band of boundary points along
  /// an edge always holds tested ones.
  double boundary_sample_m = 0.004;
  /// At most one boundary target per cube of this edge (from the tested boundary point with the
  /// widest empty sector in it, the nearest to the edge), metres, > 0. Half of d_res_m: the
  /// spacing of Algorithm 1's targets across its lines' ends.
  double boundary_spacing_m = 0.01;
  /// A boundary target lies this far beyond its boundary point along the outward tangent,
  /// metres, in (seen_tolerance_m, d_res_m]: past the seen surface's noise, within d_res of it.
  double boundary_offset_m = 0.01;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// The buffers TargetStage reads and writes (names configurable for the pipeline's wiring).
struct TargetStageBuffers {
  BufferKey<Scan> scan = buffer::kScan;  ///< read: the range image and Scan::index
  /// ScanRegistration (read, stages/register.h): its X_WS (the registered scanner pose) is used.
  /// Empty: no such buffer, scan.X_WS is taken as registered.
  BufferKey<ScanRegistration> registration = buffer::kRegistration;
  BufferKey<PointSet> model = buffer::kModel;       ///< read: the object cloud, world frame
  BufferKey<TargetSet> targets = buffer::kTargets;  ///< written
};

/// What one update did.
struct TargetStats {
  std::size_t lines = 0;           ///< occlusion lines of the scan
  std::size_t samples = 0;         ///< points sampled on them (near and far ends)
  std::size_t in_bbox = 0;         ///< samples inside object_bbox, next to a seen point inside it
  std::size_t seen_before = 0;     ///< of those, observed by an earlier scan: dropped
  std::size_t merged = 0;          ///< of the rest, merged into a target within merge_distance_m
  std::size_t added = 0;           ///< new targets
  std::size_t retired = 0;         ///< earlier targets this scan observed: removed
  std::size_t boundary_tested = 0;   ///< step 6: model points tested near this scan's returns
  std::size_t boundary_points = 0;   ///< of those, boundary points
  std::size_t boundary_samples = 0;  ///< boundary targets proposed (one per cube, in the box)
  std::size_t boundary_seen = 0;     ///< of those, observed by a scan: dropped
  std::size_t boundary_added = 0;    ///< of the rest, new targets (others were merged)
  std::size_t total = 0;           ///< targets afterwards
};

/// @system
/// name: targets
/// reads:  buffers.scan (Scan), buffers.registration (ScanRegistration, unless the name is
///         empty), buffers.model (PointSet: the object cloud after this scan's integration)
/// writes: buffers.targets (TargetSet: all current targets)
/// @endsystem
///
/// One update per scan, in this order:
///  1. Retire: every current target the new scan observes (observed_by_scan(): it lies on the
///     seen surface or in the free space in front of it, away from any discontinuity of the scan)
///     is removed.
///  2. Extract (Algorithm 1): the scan's occlusion lines (kernels/range_discontinuity.h, the jump
///     rule of DiscontinuityRule::for_scanner), sampled every spacing_m within d_res_m of their
///     seen ends: near-end samples are kNear targets, far-end samples of range jumps kFar ones.
///     A sample counts only if it and its seen end (p_near or p_far) lie inside object_bbox.
///  3. Drop the samples an earlier scan observed: the stage keeps every scan it has seen (image
///     and pose, ~256 KB each at 256 x 256) for this test. Each target is thus "unseen" by every
///     scan but the one that made it, which cannot tell (its target lies on its own occlusion
///     surface); so the set empties exactly when every boundary of the seen surface has been
///     looked at from a view that sees past it.
///  4. Merge near-duplicates: in order (the kept targets, then the new samples in line order) a
///     sample closer than merge_distance_m to a kept target is merged into it (its weight grows).
///  5. Normals of the new targets: PCA of their neighbourhoods within pca_radius_m.
///     - kFar (the paper: "the unseen surface ... could be estimated by continuing the seen
///       surface"): over the object cloud (buffers.model), KdTree neighbours (the tree is built
///       over the model points in the queries' cells only), oriented towards the scanner that
///       saw p_far.
///     - kNear, by default (NearNormalSource::kOcclusionSurface): over the scan's
///       occlusion-surface points (occlusion_points(): every line sampled every spacing_m up to
///       d_res_m + pca_radius_m from each end), found through the range image rather than a
///       tree (kernels/occlusion_normals.h occlusion_surface_normals(): exact neighbour sets,
///       closed-form sums along each line). With NearNormalSource::kObjectAndOcclusion (the
///       section 3.4 prose and the issue: "the object cloud plus occlusion-surface points"), over
///       both, KdTree neighbours. Algorithm 1 swaps near and far in its kd-tree assignment; the
///       prose is followed. Oriented along the line's side_W: away from the seen surface behind
///       p_near, to the side the neighbouring ray passed, where the viewpoints that see past the
///       silhouette are.
///     Why the occlusion surface alone by default: along a smooth silhouette the occlusion
///     surface is tangent to the object, so its normal IS the normal of the hidden surface where
///     it starts (tests: within 10 degrees of a sphere's normals); at a sharp edge the hidden face
///     turns further away than the occlusion surface by an angle the scan does not reveal, and
///     the occlusion normal is the nearest orientation the face can have. Adding the seen
///     surface's points tilts the estimate back towards the seen face (by 12-30 degrees at the
///     test box's edges), i.e. towards the views the hidden face is least visible from.
///     With fewer than min_neighbours neighbours the normal comes from the line alone: side_W
///     (near) or the direction back to the scanner (far), pca_normal 0.
/// Only the new targets get normals; kept targets keep theirs.
///  6. Boundary targets (config.boundary_targets; issue 20): where the integrated model's
///     surface ends without a range jump, Algorithm 1 has nothing to say. The paper's
///     termination theory (its Appendix) is about all the boundary curves of the scanned
///     surface, of which Algorithm 1 finds those at range jumps and image borders; the rest
///     are where the surface continues past the breakdown angle or into space no scan
///     covered, and where a target of Algorithm 1 was retired because it lay off the hidden
///     surface (an occlusion line's samples are in front of it) while the surface behind it
///     stays unseen: the chair's seat seen from the side. So:
///     - the model points near this scan's returns inside object_bbox (within the rule's
///       radius of them: only there can a point's neighbourhood have changed) are tested, one
///       per boundary_sample_m cube, with the model's normals, by the angle criterion
///       (kernels/surface_boundary.h);
///     - per boundary_spacing_m cube, the boundary point with the widest empty sector proposes
///       a target boundary_offset_m beyond it along the sector's bisector, on the continuation
///       of the seen surface, with the seen surface's normal (the model's, oriented to the
///       scanners that saw it, pca_normal 1), if that lies inside object_bbox;
///     - a proposal any scan observed, this one included, is dropped (as in step 3; unlike an
///       occlusion line's samples, it does not lie on this scan's occlusion surface): beyond a
///       true edge seen against what is behind it, the proposal lies in free space the scans
///       saw; where the surface goes on unseen, no scan observed it;
///     - the rest merge into the targets (step 4's rule) as kind kBoundary.
///     They are retired (step 1) and counted for termination like the others.
///
/// Why the workspace map is not read: the paper checks a target's voxel to tell whether it was
/// scanned before, but a target lies within d_res (2 cm) of the seen surface, on the boundary of
/// the free space its own scan carved, so its voxel at the map's 2 cm is free or occupied as
/// soon as that scan is integrated (at a much finer map a few fresh targets do fall in unknown
/// voxels). Step 3's test at pixel resolution against the kept scans is the
/// exact form of that check.
///
/// Deterministic: the same scans give the same targets at any parallelism.threads. A scan whose
/// registration refused it (ScanRegistration::refused) leaves the targets as they were.
class TargetStage : public Stage {
 public:
  /// `scanner` gives the ray model, range limits, noise and breakdown angle; `object_bbox` the
  /// world box (metres) the object lies in. @throws std::invalid_argument if !config.is_valid()
  /// (the message names the field).
  TargetStage(const ScannerConfig& scanner, const Aabb& object_bbox, TargetConfig config = {},
              Parallelism parallelism = {}, TargetStageBuffers buffers = {});

  std::string name() const override { return stage_name::kTargets; }
  std::vector<std::string> reads() const override;
  std::vector<std::string> writes() const override;
  void run(BufferStore& buffers) override;

  /// Steps 1-5 for one scan with its registered pose X_WS and the object cloud `model` (world
  /// frame; with or without normals). @throws std::invalid_argument if the image is not
  /// scanner.width x scanner.height.
  void update(const RangeImage& image, const Pose& X_WS, int scan_index, const PointSet& model);

  /// Steps 2, 4 (among the new samples only) and 5 for one scan, ignoring earlier scans and
  /// targets: Algorithm 1 on one range image. Writes the targets into *out (resized). Does not
  /// change the stage's state other than its scratch. Same exceptions as update().
  void extract(const RangeImage& image, const Pose& X_WS, int scan_index, const PointSet& model,
               TargetSet* out);

  /// The current targets (what run() writes).
  const TargetSet& targets() const { return targets_; }
  /// Forgets all targets and scans.
  void reset();

  const TargetStats& last_stats() const { return stats_; }
  const TargetConfig& config() const { return config_; }
  const DiscontinuityRule& rule() const { return rule_; }
  /// The last scan's occlusion lines (world frame).
  const std::vector<OcclusionLine>& last_lines() const { return lines_; }
  /// The last scan's occlusion-surface points (3 x n, world frame): its lines sampled every
  /// spacing_m up to d_res_m + pca_radius_m from each end, the cloud of the near targets' PCA.
  void occlusion_points(Eigen::Matrix3Xf* xyz_W);

 private:
  struct View {
    RangeImage image;
    Pose X_WS;
  };

  void check_image(const RangeImage& image) const;
  // Steps 2 (lines, samples, box test): fills lines_, sample scratch and candidates_ (indices of
  // the samples that count).
  void make_candidates(const RangeImage& image, const Pose& X_WS);
  // Step 4: appends the candidates whose keep_ flag is set to *out unless within the merge
  // distance of a target already in *out (first `existing` of which are indexed already).
  void merge_into(TargetSet* out, std::size_t existing, int scan_index);
  // Step 5 for targets [first, out->size()) of *out (all made from lines_ of this scan).
  void compute_normals(const PointSet& model, const Pose& X_WS, TargetSet* out, std::size_t first);
  void index_for_merge(const TargetSet& set, std::size_t count);
  // Step 4's rule for one point: the first target of *out closer than merge_distance_m to p
  // (CellHash::kNone if none, or if merging is off).
  std::uint32_t merge_target(const TargetSet& out, const Eigen::Vector3f& p) const;
  // Steps 3 and 6: clears keep_[c] for each of the first n points of query_xyz_ that the scan
  // (image at X_WS) observed; returns how many it cleared.
  std::size_t drop_observed(const RangeImage& image, const Pose& X_WS, std::size_t n);
  // Writes target i of *out (sized already): a new target, weight 1, no attempts.
  static void set_new_target(TargetSet* out, std::size_t i, const Eigen::Vector3f& p,
                             const Eigen::Vector3f& normal, TargetKind kind, int scan_index,
                             std::uint8_t pca_normal);
  // Indexes target t (at p) for merge_target().
  void index_target(std::uint32_t t, const Eigen::Vector3f& p);
  // Step 6: proposes, tests and merges the boundary targets of this scan into targets_.
  void add_boundary_targets(const RangeImage& image, const Pose& X_WS, int scan_index,
                            const PointSet& model);

  ScannerConfig scanner_;
  Aabb object_bbox_;
  TargetConfig config_;
  Parallelism parallelism_;
  TargetStageBuffers names_;
  DiscontinuityRule rule_;
  LineSampling target_sampling_, surface_sampling_;
  PixelRayTable rays_;
  TargetSet targets_;
  std::vector<View> views_;
  TargetStats stats_;

  // Scratch reused from run to run.
  std::vector<std::uint32_t> row_offsets_, sample_offsets_;
  std::vector<OcclusionLine> lines_;
  Eigen::Matrix3Xf sample_xyz_;
  std::vector<std::uint8_t> sample_far_;
  std::vector<std::uint32_t> sample_line_;
  std::vector<std::uint32_t> candidates_;  // sample indices inside the box
  std::vector<std::uint8_t> keep_;         // per candidate
  std::vector<std::uint32_t> target_line_;  // per target appended this scan: its line
  std::vector<std::uint8_t> observed_;
  Eigen::Matrix3Xf occlusion_xyz_;
  std::vector<std::uint8_t> occlusion_far_;
  std::vector<std::uint32_t> occlusion_line_;
  std::vector<std::uint32_t> occlusion_offsets_;
  std::vector<std::uint32_t> end_offsets_;  // occlusion-line ends by near pixel
  std::vector<OcclusionEnd> ends_;
  Eigen::Matrix3Xf cloud_xyz_, subset_xyz_, query_xyz_, query_normals_;
  std::vector<std::uint32_t> query_target_, query_neighbours_;
  std::vector<std::uint8_t> query_ok_;
  CellHash cell_marks_;
  KdTree tree_;
  CellIndex merge_cells_;
  CellHash merge_hash_;                  // cell -> first target in it
  std::vector<std::uint32_t> merge_next_;  // next target in the same cell
  // Step 6's scratch.
  CellHash scan_cells_, query_cells_, tree_cells_, sample_cells_, spacing_cells_;
  std::vector<Eigen::Vector3i> scan_cell_list_;  // the cells of scan_cells_, in order met
  std::vector<std::uint32_t> boundary_query_, boundary_best_;
  Eigen::Matrix3Xf boundary_xyz_, boundary_normals_, boundary_outward_, proposal_xyz_;
  std::vector<float> boundary_gap_;
  KdTree boundary_tree_;
};

}  // namespace insitu
