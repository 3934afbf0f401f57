#pragma once
/// @file
/// Range discontinuities of a range image and what they give (Torabi & Gupta 2012, section 3.4
/// and Algorithm 1): occlusion lines from p_near to p_far, and target points sampled along them
/// within d_res of the seen surface. The test of whether a scan observed a point (which retires
/// targets) is in kernels/scan_visibility.h, the normals of the occlusion surfaces in
/// kernels/occlusion_normals.h.
///
/// Count-first kernels: count_*() fills the offsets the matching extract/sample kernel writes
/// at, so the caller allocates exactly once. None of them allocates (beyond std::execution's
/// own tasks) or throws; the caller checks shapes.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scanner_config.h"

namespace insitu {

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

}  // namespace insitu
