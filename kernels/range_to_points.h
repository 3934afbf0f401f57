#pragma once
/// @file
/// Range image to world points, the ingest kernel.

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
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

/// Every pixel i of `image` with a return (RangeImage::is_hit) as a scanner-frame point,
/// p_S[i] = r * rays.ray_S(row, col), with hit[i] = 1; hit[i] = 0 (p_S[i] untouched) elsewhere:
/// the dense input of window_normal(). Both buffers hold image.size() entries; rays must have
/// the image's size. Rows in parallel; each pixel is written by one task only.
void range_image_to_scanner_points(const RangeImage& image, const PixelRayTable& rays,
                                   Eigen::Vector3f* p_S, std::uint8_t* hit,
                                   Parallelism parallelism = {});

/// PCA normal at pixel (row, col) of a range image's points p_S (scanner frame, width x height,
/// row-major; hit[j] != 0 where pixel j has a return): over the returns of the (2 window + 1)^2
/// pixels around it that lie within sqrt(radius2) of its point, itself included. Oriented
/// towards the scanner origin. Returns false, leaving the outputs alone, with fewer than
/// min_neighbours such returns or a degenerate spread. If plane_offset_m is not null it gets
/// n · (mean − p): how far along the normal the neighbours' mean plane lies from the point.
bool window_normal(const Eigen::Vector3f* p_S, const std::uint8_t* hit, int width, int height,
                   int row, int col, int window, float radius2, int min_neighbours,
                   Eigen::Vector3f* normal_S, float* plane_offset_m = nullptr);

}  // namespace insitu
