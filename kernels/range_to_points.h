#pragma once
/// @file
/// Range image to world points, the ingest kernel.

#include <cstddef>
#include <cstdint>

#include "schemas/pose.h"
#include "schemas/range_image.h"

namespace insitu {

/// For each pixel i of `image` (width x height, row-major) with a return (RangeImage::is_hit),
/// writes p_W = X_WS * (r * pixel_ray_S(row, col)) to xyz_W[3 j .. 3 j + 2] if p_W lies inside
/// `box_W` grown by margin_m on every side, and pixel index i to pixel[j] (j counts the kept
/// points in pixel order). Returns the number kept. Buffers have capacity image.size().
/// Serial and allocation-free: a 256x256 image takes well under a millisecond.
std::size_t range_image_to_points(const RangeImage& image, const ScannerConfig& scanner,
                                  const Pose& X_WS, const Aabb& box_W, double margin_m,
                                  float* xyz_W, std::uint32_t* pixel);

}  // namespace insitu
