#pragma once
/// @file
/// Whether a scan observed points of the world (Torabi & Gupta 2012, section 3.4: a target the
/// new scan observes is retired). The kernel neither allocates (beyond std::execution's own
/// tasks) nor throws; the caller checks shapes.

#include <cstddef>
#include <cstdint>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "kernels/range_discontinuity.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"

namespace insitu {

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
