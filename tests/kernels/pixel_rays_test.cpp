// The pixel-ray table (kernels/pixel_rays.h) against the contract's ray model.

#include "kernels/pixel_rays.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "schemas/pose.h"
#include "schemas/range_image.h"

namespace insitu {
namespace {

TEST(PixelRayTable, MatchesTheContractRayModelAndInvertsIt) {
  const int w = 40, h = 30;
  const double fov = deg_to_rad(45.0);
  const PixelRayTable rays(w, h, fov);
  EXPECT_DOUBLE_EQ(rays.neighbour_angle_rad(), fov / 30.0);
  for (int row = -1; row <= h; ++row)
    for (int col = -1; col <= w; ++col) {
      const Eigen::Vector3d expected = pixel_ray_S(w, h, fov, row, col);
      ASSERT_LT((rays.ray_S(row, col).cast<double>() - expected).norm(), 1e-6) << row << " " << col;
      // Projection of a point anywhere on the ray gives the pixel's centre.
      float row_f, col_f;
      ASSERT_TRUE(rays.project((2.7 * expected).cast<float>(), &row_f, &col_f));
      EXPECT_NEAR(row_f, row, 1e-3);
      EXPECT_NEAR(col_f, col, 1e-3);
    }
  float row_f, col_f;
  EXPECT_FALSE(rays.project(Eigen::Vector3f(0.1f, 0.0f, -1.0f), &row_f, &col_f));
  // Adjacent vertical rays are exactly fov / h apart; horizontal ones at most fov / w.
  const double vertical = std::acos(std::clamp(pixel_ray_S(w, h, fov, 3, 7).dot(pixel_ray_S(w, h, fov, 4, 7)), -1.0, 1.0));
  EXPECT_NEAR(vertical, fov / h, 1e-6);
  const double horizontal = std::acos(std::clamp(pixel_ray_S(w, h, fov, 0, 7).dot(pixel_ray_S(w, h, fov, 0, 8)), -1.0, 1.0));
  EXPECT_LE(horizontal, fov / w + 1e-9);
}

}  // namespace
}  // namespace insitu
