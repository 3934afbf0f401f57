#include "kernels/range_to_points.h"

namespace insitu {

std::size_t range_image_to_points(const RangeImage& image, const ScannerConfig& scanner,
                                  const Pose& X_WS, const Aabb& box_W, double margin_m,
                                  float* xyz_W, std::uint32_t* pixel) {
  const Eigen::Vector3d lo = box_W.min.array() - margin_m;
  const Eigen::Vector3d hi = box_W.max.array() + margin_m;
  std::size_t kept = 0;
  for (int row = 0; row < image.height; ++row) {
    for (int col = 0; col < image.width; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * image.width + col;
      const float r = image.range_m[i];
      if (!RangeImage::is_hit(r)) continue;
      const Eigen::Vector3d p_W = X_WS * (static_cast<double>(r) * pixel_ray_S(scanner, row, col));
      if ((p_W.array() < lo.array()).any() || (p_W.array() > hi.array()).any()) continue;
      xyz_W[3 * kept + 0] = static_cast<float>(p_W.x());
      xyz_W[3 * kept + 1] = static_cast<float>(p_W.y());
      xyz_W[3 * kept + 2] = static_cast<float>(p_W.z());
      pixel[kept] = static_cast<std::uint32_t>(i);
      ++kept;
    }
  }
  return kept;
}

}  // namespace insitu
