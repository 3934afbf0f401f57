#pragma once
/// @file
/// Range discontinuities of a range image and what they give (Torabi & Gupta 2012, section 3.4
/// and Algorithm 1): occlusion lines from p_near to p_far, target points sampled along them
/// within d_res of the seen surface, and the test of whether a point of the world was observed
/// by a scan (which retires targets).
///
/// Count-first kernels: count_*() fills the offsets the matching extract/sample kernel writes
/// at, so the caller allocates exactly once. None of them allocates (beyond std::execution's
/// own tasks) or throws; the caller checks shapes.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scanner_config.h"

namespace insitu {

/// The contract §5 pixel rays as a separable table (per column sin/cos alpha, per row sin/cos
/// beta), with one virtual pixel beyond each image edge (rows -1 and height, columns -1 and
/// width: the formula extended), and its inverse, the projection of a direction to continuous
/// pixel coordinates. Not a kernel: reset() allocates.
class PixelRayTable {
 public:
  PixelRayTable() = default;
  PixelRayTable(int width, int height, double fov_rad) { reset(width, height, fov_rad); }
  /// Recomputes the table (reusing its memory). Precondition: width, height > 0, 0 < fov < pi.
  void reset(int width, int height, double fov_rad);

  int width() const { return width_; }
  int height() const { return height_; }
  double fov_rad() const { return fov_rad_; }
  /// The largest angle between the rays of two 4-neighbours: fov / min(width, height)
  /// (vertical neighbours are exactly fov / height apart, horizontal ones at most fov / width).
  double neighbour_angle_rad() const { return fov_rad_ / (width_ < height_ ? width_ : height_); }

  /// Unit ray of pixel (row, col) in the scanner frame S; row in [-1, height], col in [-1, width].
  Eigen::Vector3f ray_S(int row, int col) const {
    const auto r = static_cast<std::size_t>(row + 1);
    const auto c = static_cast<std::size_t>(col + 1);
    return {sin_alpha_[c] * cos_beta_[r], sin_beta_[r], cos_alpha_[c] * cos_beta_[r]};
  }

  /// Continuous pixel coordinates of the ray through p_S (scanner frame, any distance): pixel
  /// (row, col)'s centre is at (row, col) exactly. Returns false if p_S.z() <= 0 (behind the
  /// scanner or at 90 degrees; never inside the field of view).
  bool project(const Eigen::Vector3f& p_S, float* row_f, float* col_f) const;

 private:
  int width_ = 0;
  int height_ = 0;
  double fov_rad_ = 0.0;
  std::vector<float> sin_alpha_, cos_alpha_;  // width + 2: columns -1 .. width
  std::vector<float> sin_beta_, cos_beta_;    // height + 2: rows -1 .. height
};

/// When two 4-neighbouring pixels are not on one continuous surface.
///
/// Two returns r_1, r_2 are a range jump if |r_1 - r_2| > threshold_m(min(r_1, r_2)), with
///   threshold_m(r) = jump_offset_m + jump_per_m * r,
///   jump_offset_m  = noise_sigmas * sqrt(2) * noise_sigma_m      (noise of a difference),
///   jump_per_m     = cos(theta_max - delta) / cos(theta_max) - 1 (slope term),
/// delta the largest angle between neighbouring rays and theta_max the largest incidence angle a
/// surface can be seen at (the breakdown angle: steeper surfaces give no return). A plane at
/// distance h seen at incidence phi is at range h / cos(phi), so two rays delta apart that both
/// return differ by at most r (cos(theta_max - delta) / cos(theta_max) - 1): the threshold is
/// the largest step a continuous surface seen by both pixels can make, plus the noise. It grows
/// linearly with range, and with the incidence allowed. (At the defaults, 1 mm noise, 70 degrees,
/// 45 degrees / 256 pixels: 5.7 mm + 8.4 mm per metre of range.) Steps smaller than that on
/// surfaces seen head-on are missed; they are below the map's resolution at the usual ranges.
///
/// A return beside a beyond-range pixel, or beside a no-return (0, negative or NaN), is a
/// discontinuity too; so, if image_border is set, is a return on the image's border (the unknown
/// outside the field of view is treated as a no-return).
struct DiscontinuityRule {
  float jump_offset_m = 0.0057f;
  float jump_per_m = 0.0084f;
  bool image_border = true;

  float threshold_m(float near_range_m) const { return jump_offset_m + jump_per_m * near_range_m; }

  /// The rule above for `scanner` (noise_sigma_m, breakdown_angle_rad, fov_rad, width, height);
  /// max_incidence_rad < 0 means the scanner's breakdown angle.
  static DiscontinuityRule for_scanner(const ScannerConfig& scanner, double noise_sigmas = 4.0,
                                       double max_incidence_rad = -1.0, bool image_border = true);
};

/// What the neighbour of an occlusion line's near pixel was.
enum class OcclusionCause : std::uint8_t {
  kRangeJump,    ///< a return farther than the jump threshold: p_far exists
  kBeyondRange,  ///< no surface within max range: the line runs off along that pixel's ray
  kNoReturn,     ///< nothing known (no return, or outside the image): the line runs from p_near
                 ///< towards the scanner origin (Algorithm 1: "the occlusion line O_FOV p_near")
};

/// One occlusion line, world frame W, metres.
struct OcclusionLine {
  Eigen::Vector3f near_W;       ///< p_near: the return of the near pixel, where the line starts
  Eigen::Vector3f direction_W;  ///< unit: towards p_far (kRangeJump); along the other pixel's ray,
                                ///< away from the scanner (kBeyondRange); towards the scanner
                                ///< origin (kNoReturn)
  /// Unit, perpendicular to direction_W, pointing from the near pixel's ray towards the other
  /// pixel's ray: the side of the occlusion surface the other ray passed (free or unknown
  /// space), away from the seen surface behind p_near.
  Eigen::Vector3f side_W;
  float length_m;               ///< |p_far - p_near| (kRangeJump), +inf (kBeyondRange),
                                ///< |origin - p_near| (kNoReturn); p_far = near + length * direction
  std::int32_t near_row, near_col;    ///< the near pixel
  std::int32_t other_row, other_col;  ///< its neighbour (may be -1, width or height: outside)
  OcclusionCause cause;

  Eigen::Vector3f far_W() const { return near_W + length_m * direction_W; }
};

/// Counts the occlusion lines of `image` under `rule`: one per discontinuous pair of
/// 4-neighbours (each pair once) and, with rule.image_border, one per return on the border
/// towards each outside neighbour. Writes row_offsets (height + 1 entries): the exclusive prefix
/// sums of the per-row counts (row_offsets[height] is the total), which is also returned.
/// Pixels are visited row-major; pixel (row, col) owns its pairs with, in order, the virtual
/// left neighbour (col 0), the virtual upper one (row 0), the right one, the lower one (each
/// virtual beyond the last column / row). Runs in parallel over rows.
/// Precondition: image.range_m has rays.width() * rays.height() entries.
std::size_t count_occlusion_lines(const RangeImage& image, const PixelRayTable& rays,
                                  const DiscontinuityRule& rule, Parallelism parallelism,
                                  std::uint32_t* row_offsets);

/// Writes the row_offsets[height] lines counted by count_occlusion_lines() (same image, rays,
/// rule) into `lines`, in the order described there, transformed to the world by X_WS (the scan's
/// pose; the scanner origin is X_WS.translation()). Deterministic: the output does not depend on
/// parallelism.threads.
void extract_occlusion_lines(const RangeImage& image, const PixelRayTable& rays,
                             const Pose& X_WS, const DiscontinuityRule& rule,
                             const std::uint32_t* row_offsets, Parallelism parallelism,
                             OcclusionLine* lines);

/// The plain serial reference of count + extract: pixel_ray_S() in double for every pixel, one
/// pass. Writes the first min(total, capacity) lines (same order) and returns the total. Equal to
/// the optimised pair up to float rounding of the points (the rays are computed differently).
std::size_t extract_occlusion_lines_reference(const RangeImage& image, double fov_rad,
                                              const Pose& X_WS, const DiscontinuityRule& rule,
                                              std::size_t capacity, OcclusionLine* lines);

/// Where target points (and occlusion-surface points) are sampled along occlusion lines.
/// From the near end: p_near + k * spacing_m * direction for k = 1 .. K; from the far end
/// (kRangeJump only): p_far - k * spacing_m * direction for k = 1 .. K; with
/// K = floor(min(reach_m, available) / spacing_m), where available is length / 2 for a range jump
/// (the two ends' samples never overlap) and length for the other causes. The seen points
/// themselves (k = 0) are not samples.
struct LineSampling {
  float spacing_m = 0.005f;  ///< between samples, > 0
  float reach_m = 0.02f;     ///< d_res: the samples lie within this distance (along the line) of
                             ///< the seen end, >= 0
};

/// Counts the samples of n lines; writes offsets (n + 1 entries, exclusive prefix sums: line l's
/// samples are [offsets[l], offsets[l + 1])) and returns the total. Serial (it is cheap).
std::size_t count_line_samples(std::size_t n, const OcclusionLine* lines,
                               const LineSampling& sampling, std::uint32_t* offsets);

/// Writes the samples counted by count_line_samples(): for line l, first its near-end samples
/// (k = 1 .. K), then its far-end ones (k = 1 .. K). xyz_W: 3 x total floats (interleaved, world
/// frame); at_far_end: total entries (1 for a far-end sample); line_index: total entries (l).
void sample_lines(std::size_t n, const OcclusionLine* lines, const LineSampling& sampling,
                  const std::uint32_t* offsets, Parallelism parallelism, float* xyz_W,
                  std::uint8_t* at_far_end, std::uint32_t* line_index);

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

/// Whether a scan observed each of n points (xyz_W: 3 x n, world frame): writes observed[i] = 1
/// if the scan's rays establish what is at point i, 0 otherwise. With t the point's distance to
/// the scanner origin X_WS.translation() and (row_f, col_f) its projection (PixelRayTable::
/// project), the point is observed iff
///  - the 3 x 3 pixels around the nearest pixel lie inside the image, and
///  - they are all returns without a range jump between any two 4-neighbours among them (`rule`),
///    and t <= (their range interpolated bilinearly at (row_f, col_f)) + tolerance_m: the point
///    is on the seen surface or in the free space in front of it; or
///  - they are all beyond range and t <= max_range_m: the point is in free space.
/// A point behind the seen surface (occluded), beside a no-return, or whose neighbourhood holds a
/// discontinuity of this scan (it lies on one of this scan's occlusion surfaces, where the
/// scan cannot tell) is not observed. Runs in parallel over the points; deterministic.
/// Precondition: image.range_m has rays.width() * rays.height() entries.
void observed_by_scan(std::size_t n, const float* xyz_W, const RangeImage& image,
                      const PixelRayTable& rays, const Pose& X_WS, const DiscontinuityRule& rule,
                      float tolerance_m, float max_range_m, Parallelism parallelism,
                      std::uint8_t* observed);

}  // namespace insitu
