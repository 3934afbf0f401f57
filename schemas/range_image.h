#pragma once
/// @file
/// RangeImage: one scan, as the scanner gives it, and the scanner's ray model (contract §5).

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "schemas/scanner_config.h"

namespace insitu {

/// A width x height range image, row-major from the top-left pixel.
///
/// `range_m[row * width + col]` is the range along pixel (row, col)'s ray, metres, float:
///  - a finite value > 0: the ray hit a surface at that range;
///  - kNoReturn (0): nothing is known along the ray (dark, specular or grazing surface);
///  - kBeyondRange (+inf): the ray met nothing within the scanner's max range: it is free up to it.
/// The image is in the scanner frame S; the pose X_WS travels beside it (see Scan).
struct RangeImage {
  static constexpr float kNoReturn = 0.0f;
  static constexpr float kBeyondRange = std::numeric_limits<float>::infinity();

  int width = 0;
  int height = 0;
  std::vector<float> range_m;  ///< size width * height

  RangeImage() = default;
  RangeImage(int w, int h) : width(w), height(h), range_m(static_cast<std::size_t>(w) * h, kNoReturn) {}

  std::size_t size() const { return range_m.size(); }
  float at(int row, int col) const { return range_m[static_cast<std::size_t>(row) * width + col]; }
  float& at(int row, int col) { return range_m[static_cast<std::size_t>(row) * width + col]; }
  static bool is_hit(float r) { return r > 0.0f && std::isfinite(r); }
};

/// Unit direction of pixel (row, col) in the scanner frame S (contract §5): with
/// u = (2 col + 1)/width - 1, v = (2 row + 1)/height - 1, alpha = u fov/2, beta = v fov/2,
/// d = (sin(alpha) cos(beta), sin(beta), cos(alpha) cos(beta)). +z is the axis, +x along a row,
/// +y down the columns. The vector is unit length by construction.
inline Eigen::Vector3d pixel_ray_S(int width, int height, double fov_rad, int row, int col) {
  const double u = (2.0 * col + 1.0) / width - 1.0;
  const double v = (2.0 * row + 1.0) / height - 1.0;
  const double alpha = u * fov_rad / 2.0;
  const double beta = v * fov_rad / 2.0;
  return {std::sin(alpha) * std::cos(beta), std::sin(beta), std::cos(alpha) * std::cos(beta)};
}

inline Eigen::Vector3d pixel_ray_S(const ScannerConfig& scanner, int row, int col) {
  return pixel_ray_S(scanner.width, scanner.height, scanner.fov_rad, row, col);
}

}  // namespace insitu
