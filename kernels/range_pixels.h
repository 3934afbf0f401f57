#pragma once
/// @file
/// What a range image's pixel holds, and how many samples an occlusion line's end gets, as the
/// range-image kernels (kernels/range_discontinuity.cpp, scan_visibility.cpp,
/// occlusion_normals.cpp) share them. Internal to those kernels, not public API.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "kernels/range_discontinuity.h"
#include "schemas/range_image.h"

namespace insitu::detail {

// What a pixel's range value says: a return, beyond range, or nothing known.
enum class PixelClass : std::uint8_t { kHit, kBeyond, kUnknown };

inline PixelClass classify(float r) {
  if (r > 0.0f && std::isfinite(r)) return PixelClass::kHit;
  if (r == RangeImage::kBeyondRange) return PixelClass::kBeyond;
  return PixelClass::kUnknown;  // kNoReturn, negative, NaN
}

// The range of pixel (row, col), which lies inside the image.
inline float range_at(const RangeImage& image, int row, int col) {
  return image.range_m[static_cast<std::size_t>(row) * image.width + col];
}

// K of LineSampling: the samples of each sampled end of `line`.
inline std::uint32_t samples_per_end(const OcclusionLine& line, const LineSampling& sampling) {
  const float available =
      line.cause == OcclusionCause::kRangeJump ? 0.5f * line.length_m : line.length_m;
  const float reach = std::min(sampling.reach_m, available);
  if (!(reach > 0.0f)) return 0;
  // The relative slack keeps reach = k * spacing (e.g. 2 cm / 5 mm) at k samples in float.
  return static_cast<std::uint32_t>(std::floor(reach / sampling.spacing_m * (1.0f + 1e-5f)));
}

}  // namespace insitu::detail
