#pragma once
/// @file
/// Normals of a scan's occlusion surfaces (the surfaces its occlusion lines sweep, sampled as
/// kernels/range_discontinuity.h sample_lines() samples them) at query points: the sampled
/// ends indexed by near pixel, the image-window search over them, and the brute-force
/// reference. The kernels neither allocate (beyond std::execution's own tasks) nor throw; the
/// caller checks shapes.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "kernels/range_discontinuity.h"
#include "schemas/pose.h"

namespace insitu {

/// One sampled end of an occlusion line, as occlusion_surface_normals() reads it: the samples
/// anchor_W + (k * spacing_m) * direction_W, k = 1 .. samples, are exactly (bit for bit) those of
/// sample_lines() for that end.
struct OcclusionEnd {
  Eigen::Vector3f anchor_W;     ///< p_near (near end) or p_far (far end of a range jump)
  Eigen::Vector3f direction_W;  ///< the line's direction (near end) or its opposite (far end)
  std::uint32_t samples;        ///< K of LineSampling
  std::int32_t col;             ///< the line's near pixel column
  float depth_lo_m, depth_hi_m;  ///< the samples' distances to the scan's origin lie in here
  /// For the closed-form moments of a run of samples a + k w (world frame, double; a = anchor,
  /// w = spacing * direction): the moments (1, x, y, z, xx, xy, xz, yy, yz, zz) of the run
  /// k = lo .. hi are sum_j c_j moment[j] with c = (count, sum k, sum k^2), i.e.
  /// moment[0] = (1, a, upper(a a^T)), moment[1] = (0, w, upper(a w^T + w a^T)),
  /// moment[2] = (0, 0, upper(w w^T)).
  double moment[3][10];
};

/// Indexes the sampled ends of n lines by their near pixel for occlusion_surface_normals():
/// writes the ends with at least one sample into `ends` (capacity 2 n) sorted by near pixel
/// p = row * width + col (ties in line order, a near end before its far end), and
/// pixel_offsets (width * height + 1 entries, exclusive prefix sums: the ends of pixel p are
/// ends[pixel_offsets[p] .. pixel_offsets[p + 1])). If region_W is given (world box, metres),
/// ends whose samples' bounding box lies farther than margin_m from it are left out: they
/// cannot be within margin_m of a query inside the region. origin_W: the scan's origin
/// (X_WS.translation()), for the ends' depth intervals. Returns the number of ends. Serial
/// counting sort. Precondition: every near pixel lies inside the image (as
/// extract_occlusion_lines() makes).
std::size_t index_occlusion_ends(std::size_t n, const OcclusionLine* lines,
                                 const LineSampling& sampling, const Eigen::Vector3f& origin_W,
                                 int width, int height, const Aabb* region_W, float margin_m,
                                 std::uint32_t* pixel_offsets, OcclusionEnd* ends);

/// PCA normals of the occlusion surface of one scan at m query points (query_xyz: 3 x m, world
/// frame): for query q, the covariance of the occlusion-surface points within radius_m
/// (inclusive) of q -- the samples that sample_lines() gives for these lines and this spacing --
/// and its eigenvector of the smallest eigenvalue, unit, of either sign (the caller orients it).
/// Writes normals_xyz (3 x m; zero where fewer than max(min_neighbours, 3) points) and
/// neighbours (m counts).
///
/// The neighbours are found through the image, without a tree: every sample of a line projects
/// between the centres of its two (4-neighbour) pixels, so a sample within radius_m of q, at an
/// angle of at most asin(radius_m / |q - origin|) from q's ray, belongs to a line whose near
/// pixel lies in a window around q's pixel that this angle bounds (rows at fov / height per row,
/// columns at (cos(fov / 2) - angle) fov / width per column, plus two pixels), each row of which
/// is one range of `ends` (index_occlusion_ends()). Ends are first tested on their depth
/// interval, then on the distance of their line. The ball meets each end's line in an interval,
/// whose run of samples is computed analytically and added in closed form (sums of 1, k, k^2),
/// so the cost does not grow with the sampling density. The neighbour sets equal the
/// reference's except for samples within float rounding (~1e-7 relative) of the sphere.
/// ends and pixel_offsets: from index_occlusion_ends() for the same spacing_m (with a region,
/// the queries must lie inside it and margin_m must be >= radius_m). X_WS: the scan's pose (the
/// lines are in the world frame). Runs in parallel over the queries (one task per thread, each
/// taking every threads-th query); each output depends on its query only.
void occlusion_surface_normals(const OcclusionEnd* ends, const std::uint32_t* pixel_offsets,
                               const PixelRayTable& rays, const Pose& X_WS, float spacing_m,
                               std::size_t m, const float* query_xyz, float radius_m,
                               int min_neighbours, Parallelism parallelism, float* normals_xyz,
                               std::uint32_t* neighbours);

/// The plain reference of occlusion_surface_normals(): brute force over the k samples
/// samples_xyz (3 x k, from sample_lines()), serial, each tested and added one by one. Same
/// neighbour counts (but for samples on the sphere to within rounding); normals equal up to sign
/// and rounding.
void occlusion_surface_normals_reference(std::size_t k, const float* samples_xyz, std::size_t m,
                                         const float* query_xyz, float radius_m,
                                         int min_neighbours, float* normals_xyz,
                                         std::uint32_t* neighbours);

}  // namespace insitu
