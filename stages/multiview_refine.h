#pragma once
/// @file
/// Multi-view refinement: after each scan, the poses of all the scans that saw the object are
/// re-estimated together, so that every pair of overlapping scans agrees, instead of each scan
/// being fitted once onto a model that holds the errors of the scans before it.
///
/// Unknowns: one rigid correction per view k (the first view is the fixed frame), applied about
/// the object box's centre c. A correction ξ = (ω, τ) moves a world point p to
/// c + R(ω)(p − c) + τ. The pose X_k minimises
///
///   E = Σ_{i≠j} Σ_{(a,b) ∈ C_ij} ρ( n_b · (X_i p_a − X_j q_b) ) / σ_d²
///     + Σ_k ( ‖log(R_k R̂_kᵀ)‖² / (σ_r² / 3) + ‖C_k(c) − c‖² / (σ_t² / 3) )
///
/// where
/// - p_a are a view's source points and q_b, n_b (normal rotated by X_j) the other view's
///   points: C_ij pairs each source point of view i with its nearest point of view j within
///   the gate, normals agreeing within max_normal_angle_deg;
/// - ρ is the Huber loss of scale huber_m, σ_d = range_sigma_m;
/// - R̂_k is the reported rotation and C_k = X_k X̂_k⁻¹ the total correction of view k from its
///   reported pose X̂_k: the prior says that the robot's reported pose is off by σ_r (RMS
///   rotation angle) and σ_t (RMS displacement of c), as PoseSigma gives them — 1/3 of each
///   per axis. Without a PoseSigma the prior is weak (5° and 5 cm).
///
/// It is minimised by Gauss–Newton (IRLS for ρ) on the linearised residuals, re-pairing the
/// points each round with a gate that shrinks from gate_start_m to gate_end_m. The prior keeps a
/// direction the geometry does not fix (a mug's rotation about its axis, seen without the
/// handle) where the arm reported it.
///
/// Everything is deterministic: views are paired in parallel, one task per source view, each
/// writing its own pairs, and the normal equations are summed in view order.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/kdtree.h"
#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "schemas/pose_sigma.h"
#include "schemas/scan.h"
#include "schemas/scan_poses.h"
#include "schemas/scanner_config.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct MultiViewConfig {
  /// A view's points are its returns within this distance of the object box, metres: the
  /// object and what surrounds it (a support, nearby obstacles), which is as static as the
  /// object and fixes directions the object alone leaves loose.
  double context_margin_m = 0.15;
  /// A scan takes part only if at least this many of its returns lie within 5 cm of the box
  /// (the registration's source points, IngestStage).
  int min_object_points = 60;
  /// A view's points and normals (PCA over the returns of the (2 w + 1)^2 pixels around each,
  /// w = normal_window_px, within normal_radius_m, at least min_normal_neighbours of them, as
  /// IntegrateStage computes them), each moved along its normal onto its neighbours' mean plane,
  /// which averages out the range noise.
  int normal_window_px = 2;
  double normal_radius_m = 0.01;
  int min_normal_neighbours = 5;
  /// A view keeps at most this many points (every k-th) as the points others pair with, and at
  /// most max_source_points of those (every k-th) as its own source points.
  int max_target_points = 30000;
  int max_source_points = 1500;
  /// A view with fewer points with a normal does not take part (its pose stays as given).
  int min_view_points = 60;
  /// The pairing gate: gate_start_m in the first round, times gate_shrink each round, down to
  /// gate_end_m.
  double gate_start_m = 0.006;
  double gate_end_m = 0.003;
  double gate_shrink = 0.7;
  double max_normal_angle_deg = 45.0;
  /// A pair whose source point lies farther than this from the other point along that point's
  /// tangent plane is dropped (it is beyond the other view's edge), metres; 0 keeps all.
  double max_tangential_m = 0.0025;
  /// A pair of views with fewer matches than this is not used in that round: a thin overlap
  /// (an edge, a grazing strip) is where the residuals are biased.
  int min_pair_matches = 150;
  /// The matches of a pair of views count as at most this many independent measurements
  /// (each weighs min(1, this / matches)): their errors are correlated, and at full weight the
  /// data's small biases move a view far along a direction that only a few of its points fix,
  /// against its prior.
  int pair_information_matches = 50;
  double huber_m = 0.0015;
  double range_sigma_m = 0.001;
  /// Rounds of pairing, and Gauss–Newton steps per round.
  int max_rounds = 6;
  int steps_per_round = 2;
  /// Converged when the gate is at its end and no view's points move by more than this in a
  /// round (rotation times the view's radius, plus translation).
  double convergence_m = 2e-5;

  /// Returns false and names the offending field in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

/// What one refine() did.
struct MultiViewStats {
  std::size_t views = 0;        ///< views that took part
  std::size_t pairs = 0;        ///< pairs of views with enough matches, last round
  std::size_t matches = 0;      ///< point pairs, last round
  int rounds = 0;
  double rms_m = 0.0;           ///< RMS point-to-plane residual of the last round's pairs
  double max_change_m = 0.0;    ///< largest move of a view's points over the whole refine()
};

/// The views and their poses, and the joint refinement over them. Not thread-safe; it runs
/// its own loops in parallel.
class MultiViewRefinement {
 public:
  /// `centre_W` is c above (the object box's centre); `prior` the reported poses' uncertainty.
  /// @throws std::invalid_argument naming the field if `config` is not valid.
  MultiViewRefinement(const MultiViewConfig& config, const Eigen::Vector3d& centre_W,
                      std::optional<PoseSigma> prior, Parallelism parallelism = {});
  ~MultiViewRefinement();
  MultiViewRefinement(const MultiViewRefinement&) = delete;
  MultiViewRefinement& operator=(const MultiViewRefinement&) = delete;

  /// Adds a view: its points and normals (unit, towards the scanner) in its scanner frame, its
  /// reported pose and the pose to start from (the registered one). Returns false, and keeps
  /// nothing, with fewer than min_view_points points.
  bool add_view(int scan_index, const Eigen::Matrix3Xf& xyz_S, const Eigen::Matrix3Xf& normals_S,
                const Pose& X_reported, const Pose& X_initial);

  /// Re-estimates every view's pose but the first's. Without two views, does nothing.
  MultiViewStats refine();

  std::size_t size() const;
  int scan_index(std::size_t view) const;
  const Pose& pose(std::size_t view) const;
  /// The pose of the view of that scan, if it has one.
  const Pose* pose_of_scan(int scan_index) const;

 private:
  struct View;
  struct Pairs;
  void pair_views(float gate_m);
  double gauss_newton_step();

  MultiViewConfig config_;
  Eigen::Vector3d centre_W_;
  double prior_rotation_rad_;   // per-axis sigma
  double prior_translation_m_;  // per-axis sigma
  Parallelism parallelism_;
  std::vector<std::unique_ptr<View>> views_;
  std::vector<Pairs> pairs_;  // [i * views + j]: source view i against view j
  MultiViewStats stats_;
};

/// The buffers RefineStage reads and writes (names configurable for the pipeline's wiring).
struct RefineStageBuffers {
  BufferKey<Scan> scan = buffer::kScan;                   ///< read: the reported X_WS
  BufferKey<PointSet> scan_points = buffer::kScanPoints;  ///< read: its points near the box, W
  /// read: the registered X_WS
  BufferKey<ScanRegistration> registration = buffer::kRegistration;
  BufferKey<ScanRegistration> refined = buffer::kRefined;  ///< written: the refined X_WS
  BufferKey<ScanPoses> scan_poses = buffer::kScanPoses;    ///< written: every view's pose
};

/// @system
/// name: refine
/// reads:  buffers.scan (Scan), buffers.scan_points (PointSet, W), buffers.registration
///         (ScanRegistration)
/// writes: buffers.refined (ScanRegistration: the registration's, with X_WS the new scan's
///         refined pose), buffers.scan_poses (ScanPoses: the refined pose of every view)
/// @endsystem
///
/// Runs after "register" and before the stages that use the new scan's pose: the new scan
/// joins the views (MultiViewRefinement) at its registered pose, with its returns within
/// context_margin_m of the box, and all poses are refined together. A scan with fewer than
/// min_object_points source points does not join and keeps its registered pose. IntegrateStage re-integrates the model when an earlier scan's pose in scan_poses has
/// moved since it was integrated.
class RefineStage : public Stage {
 public:
  RefineStage(const ScannerConfig& scanner, const MultiViewConfig& config, const Aabb& object_bbox,
              std::optional<PoseSigma> prior, Parallelism parallelism = {},
              RefineStageBuffers buffers = {});

  std::string name() const override { return stage_name::kRefine; }
  std::vector<std::string> reads() const override;
  std::vector<std::string> writes() const override;
  void run(BufferStore& buffers) override;

  const MultiViewRefinement& refinement() const { return refinement_; }
  const MultiViewStats& last_stats() const { return stats_; }

 private:
  void build_view(const Scan& scan);  // view_xyz_, view_normals_ of the scan

  ScannerConfig scanner_;
  MultiViewConfig config_;
  PixelRayTable rays_;
  Aabb object_bbox_;
  RefineStageBuffers names_;
  MultiViewRefinement refinement_;
  MultiViewStats stats_;
  // Scratch: the scan's points in S, whether a return, and the view's points and normals.
  std::vector<Eigen::Vector3f> p_S_;
  std::vector<std::uint8_t> hit_;
  Eigen::Matrix3Xf view_xyz_, view_normals_;
};

}  // namespace insitu
