#pragma once
// Range images and scanner poses for the range-image kernel tests (tests/kernels/
// range_discontinuity_test.cpp, scan_visibility_test.cpp, occlusion_normals_test.cpp): exact
// images of planes under the contract's ray model, a look-at pose, and the occlusion lines of
// an image through the optimised count + extract pair.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "kernels/range_discontinuity.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scanner_config.h"

namespace insitu::testing {

inline ScannerConfig small_scanner(int size_px) {
  ScannerConfig s;
  s.width = size_px;
  s.height = size_px;
  return s;  // 45 deg, 1 mm noise, 70 deg breakdown
}

inline Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = (-Eigen::Vector3d::UnitZ()).cross(z).normalized();
  Pose X = Pose::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = z.cross(x);
  X.linear().col(2) = z;
  X.translation() = eye;
  return X;
}

// Exact range image of planes n . p = d (scanner frame S, n towards the scanner), the nearest in
// front of the scanner wins; kBeyondRange where none within max range.
struct Plane {
  Eigen::Vector3d n;
  double d;
};
inline RangeImage plane_image(const ScannerConfig& s, const std::vector<Plane>& planes,
                              const std::vector<std::pair<int, int>>& no_returns = {}) {
  RangeImage image(s.width, s.height);
  for (int row = 0; row < s.height; ++row)
    for (int col = 0; col < s.width; ++col) {
      const Eigen::Vector3d ray = pixel_ray_S(s, row, col);
      double best = std::numeric_limits<double>::infinity();
      for (const Plane& p : planes) {
        const double denom = p.n.dot(ray);
        if (std::abs(denom) < 1e-12) continue;
        const double t = p.d / denom;
        if (t > 0 && t < best) best = t;
      }
      image.at(row, col) = best <= s.max_range_m ? static_cast<float>(best) : RangeImage::kBeyondRange;
    }
  for (auto [row, col] : no_returns) image.at(row, col) = RangeImage::kNoReturn;
  return image;
}

// The occlusion lines of `image` by count_occlusion_lines() + extract_occlusion_lines().
inline std::vector<OcclusionLine> lines_of(const RangeImage& image, const PixelRayTable& rays,
                                           const Pose& X_WS, const DiscontinuityRule& rule,
                                           int threads) {
  std::vector<std::uint32_t> rows(static_cast<std::size_t>(rays.height()) + 1);
  std::vector<OcclusionLine> lines(count_occlusion_lines(image, rays, rule, Parallelism{threads}, rows.data()));
  extract_occlusion_lines(image, rays, X_WS, rule, rows.data(), Parallelism{threads}, lines.data());
  return lines;
}

}  // namespace insitu::testing
