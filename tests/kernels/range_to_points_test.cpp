// range_image_to_scanner_points() against contract §5's pixel rays, evaluated directly.

#include "kernels/range_to_points.h"

#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

TEST(RangeImageToScannerPoints, ReturnsOnThePixelRaysAndNothingElse) {
  const int w = 9, h = 6;
  const double fov_rad = deg_to_rad(45.0);
  RangeImage image(w, h);
  for (int i = 0; i < w * h; ++i) {
    if (i % 5 == 0) continue;  // no return
    image.range_m[static_cast<std::size_t>(i)] =
        i % 7 == 0 ? RangeImage::kBeyondRange : 0.2f + 0.05f * static_cast<float>(i);
  }
  const PixelRayTable rays(w, h, fov_rad);
  for (int threads : {1, 3}) {
    SCOPED_TRACE(threads);
    const Eigen::Vector3f sentinel(7.0f, 7.0f, 7.0f);
    std::vector<Eigen::Vector3f> p_S(image.size(), sentinel);
    std::vector<std::uint8_t> hit(image.size(), 9);
    range_image_to_scanner_points(image, rays, p_S.data(), hit.data(), Parallelism{threads});
    for (int row = 0; row < h; ++row)
      for (int col = 0; col < w; ++col) {
        const std::size_t i = static_cast<std::size_t>(row) * w + col;
        const float r = image.range_m[i];
        const bool expected = r > 0.0f && r != RangeImage::kBeyondRange;
        ASSERT_EQ(hit[i], expected ? 1 : 0) << i;
        if (!expected) {
          EXPECT_EQ(p_S[i], sentinel) << i;  // left alone
          continue;
        }
        const Eigen::Vector3d reference = static_cast<double>(r) * pixel_ray_S(w, h, fov_rad, row, col);
        EXPECT_LT((p_S[i].cast<double>() - reference).norm(), 1e-6) << i;
      }
  }
}

}  // namespace
}  // namespace insitu
