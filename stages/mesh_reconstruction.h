#pragma once
/// @file
/// Surface reconstruction of the object model into a triangle mesh (contract §4 mesh.ply):
/// the model is first thinned to a minimum point spacing, each kept point is projected onto
/// the plane fitted to the model's points around it (which removes most of the range noise),
/// then the points are meshed by CGAL's advancing-front surface reconstruction (Da &
/// Cohen-Steiner), and the triangles are oriented consistently and outward. CGAL stays inside mesh_reconstruction.cpp: this header does not include it.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/kdtree.h"
#include "kernels/parallel.h"
#include "schemas/point_set.h"
#include "schemas/triangle_mesh.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// Defaults suit integrated models of table-top objects (0.05 to 1 m across, 1 mm noise); see
/// bench/mesh_bench.cpp. A 3 mm spacing gives finer meshes of clean models but, at 1 mm noise,
/// more holes where the smoothing does not apply (curved or thin parts).
struct MeshConfig {
  /// The model is thinned so that no two kept points are closer than this (greedy, in the
  /// model's point order). The mesh's edges are about 1 to 2 times this long.
  double spacing_m = 0.004;
  /// If the thinned model still has more points than this, the spacing is raised (by the
  /// square root of the excess) until it has at most this many: it bounds the time (CGAL
  /// meshes about 40k points a second here) for large objects.
  int max_points = 25000;
  /// CGAL's radius_ratio_bound: candidate triangles outside the beta-wedge are discarded if
  /// the ratio of their radius to that of the adjacent surface triangle exceeds it (larger
  /// fills more holes and makes more spurious bridges). CGAL's default.
  double radius_ratio_bound = 5.0;
  /// CGAL's beta: half the angle of the wedge in which only a candidate's radius counts for
  /// its plausibility. CGAL's default, 0.52 rad (30 degrees).
  double beta_rad = 0.52;
  /// Each kept point is moved along the normal of the plane fitted (PCA) to the model's points
  /// within max(smoothing_radius_m, 2 * effective spacing) of it, onto that plane; 0 keeps the
  /// points as they are. On a smooth surface it divides the noise by about the square root of
  /// the neighbour count (1 mm becomes 0.2 mm on a 0.1 m sphere sampled at 0.7 points/mm^2),
  /// and it moves the points toward the centre of curvature by about radius^2 / (4 R) (0.16 mm
  /// on that sphere).
  double smoothing_radius_m = 0.008;
  /// A point whose neighbourhood has a surface variation lambda_min / (lambda_0 + lambda_1 +
  /// lambda_2) of its covariance above this is not on a plane (a sharp edge or corner, two
  /// walls closer than ~0.3 radius, or noise above ~0.2 radius) and is not moved; 1/3 moves
  /// every point. 0.05 leaves a box's edges as sharp as without smoothing.
  double smoothing_max_variation = 0.05;
  /// Triangles with a perimeter above this many (effective) spacings are never added: they
  /// would bridge gaps between unscanned parts. 0 disables the bound.
  double max_perimeter_spacings = 12.0;
  /// Connected components (across shared edges) with fewer triangles are dropped as debris.
  int min_component_triangles = 10;
  /// Fewer points than this (after thinning) give an empty mesh with kTooFewPoints.
  int min_points = 20;

  /// Returns false and names the offending key in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

enum class MeshStatus {
  kOk,            ///< the mesh has at least one triangle
  kTooFewPoints,  ///< fewer than MeshConfig::min_points points after thinning: empty mesh
  kDegenerate,    ///< the points are (nearly) collinear or coplanar: empty mesh
  kNoSurface,     ///< the reconstruction produced no triangle (or only debris): empty mesh
};

const char* to_string(MeshStatus status);

/// A reconstruction and what it took. The mesh is in the frame of the input points.
struct MeshResult {
  MeshStatus status = MeshStatus::kTooFewPoints;
  /// One vertex per thinned point that some triangle uses (in the input's order), at the point
  /// or, with smoothing, its projection onto the local plane; triangles are counter-clockwise
  /// seen from outside (TriangleMesh's convention).
  TriangleMesh mesh;
  std::size_t input_points = 0;  ///< points of the model
  std::size_t used_points = 0;   ///< points after thinning, given to CGAL
  double spacing_m = 0.0;        ///< the thinning spacing used (>= MeshConfig::spacing_m)
  int components = 0;            ///< connected components kept (shared-edge connectivity)
  int boundary_edges = 0;        ///< edges with one triangle (0 for a closed mesh)
  int flipped_components = 0;    ///< components whose orientation was reversed to face outward
  explicit operator bool() const { return status == MeshStatus::kOk; }
};

/// Greedy minimum-distance thinning: walks the `n` points `xyz` (3 x n floats, interleaved) in
/// order and keeps a point if no point kept before it lies within `spacing_m` (exclusive).
/// Writes the kept indices (increasing) into *kept (cleared first) and returns their count.
/// Every input point is then within spacing_m of a kept point. Uses a hash grid of cell
/// spacing_m. Precondition: spacing_m > 0, finite coordinates. Allocates (it is a stage
/// helper, not a kernel).
std::size_t thin_by_spacing(std::size_t n, const float* xyz, double spacing_m,
                            std::vector<std::uint32_t>* kept);

/// Meshes point sets; owns the kd-tree and buffers of the smoothing step and reuses them from
/// call to call (CGAL's Delaunay triangulation, the bulk of the time, is built afresh each
/// time: it cannot be updated in place). Not thread-safe (one instance per thread); the
/// smoothing runs in parallel, each point's result independent of the others, so the result
/// does not depend on the thread count.
class MeshReconstructor {
 public:
  /// @throws std::invalid_argument naming the key if `config` is not valid.
  explicit MeshReconstructor(const MeshConfig& config = {}, Parallelism parallelism = {});
  const MeshConfig& config() const { return config_; }

  /// Reconstructs a mesh of `points` (any frame; normals optional). Normals, when present,
  /// decide which side is outside (the side a component's points' normals point to on
  /// balance); without them a component is oriented so that its triangles face away from its
  /// centroid on balance (right for closed or nearly closed surfaces).
  /// Expected outcomes (too few points, degenerate input, nothing reconstructed) are statuses
  /// with an empty mesh, never exceptions.
  MeshResult reconstruct(const PointSet& points);

 private:
  MeshConfig config_;
  Parallelism parallelism_;
  KdTree tree_;
  std::vector<std::uint32_t> kept_;
  Eigen::Matrix3Xf smoothed_;
};

/// MeshReconstructor(config).reconstruct(points), for one-off use.
/// @throws std::invalid_argument naming the key if `config` is not valid.
MeshResult reconstruct_mesh(const PointSet& points, const MeshConfig& config = {});

/// The buffers MeshStage reads and writes.
struct MeshStageBuffers {
  BufferKey<PointSet> model = buffer::kModel;  ///< the object model (read)
  BufferKey<MeshResult> mesh = buffer::kMesh;  ///< written
};

/// @system MeshStage
/// Stage "mesh": meshes the current object model. Off the critical path: nothing downstream in
/// the iteration reads its output (the run writes it to mesh.ply).
///   reads:  buffers.model (PointSet, with or without normals)
///   writes: buffers.mesh (MeshResult; status kTooFewPoints for an empty model)
class MeshStage : public Stage {
 public:
  /// @throws std::invalid_argument naming the key if `config` is not valid.
  explicit MeshStage(const MeshConfig& config = {}, MeshStageBuffers buffers = {},
                     Parallelism parallelism = {});
  std::string name() const override { return stage_name::kMesh; }
  std::vector<std::string> reads() const override { return buffer_names(names_.model); }
  std::vector<std::string> writes() const override { return buffer_names(names_.mesh); }
  void run(BufferStore& buffers) override;

 private:
  MeshStageBuffers names_;
  MeshReconstructor reconstructor_;
};

}  // namespace insitu
