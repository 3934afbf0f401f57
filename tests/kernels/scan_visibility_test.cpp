// The observation test (kernels/scan_visibility.h) on analytic images: a wall, a hole, a step
// and an empty view.

#include "kernels/scan_visibility.h"

#include <algorithm>
#include <cstdint>

#include <gtest/gtest.h>

#include "tests/support/range_images.h"

namespace insitu {
namespace {

using testing::plane_image;
using testing::small_scanner;

// The observation test on a wall at 1 m (scanner frame = world), 64 x 64.
class ObservedByScan : public ::testing::Test {
 protected:
  ScannerConfig s = small_scanner(64);
  PixelRayTable rays{64, 64, s.fov_rad};
  DiscontinuityRule rule = DiscontinuityRule::for_scanner(s);
  RangeImage wall = plane_image(s, {{Eigen::Vector3d(0, 0, -1), -1.0}});

  std::uint8_t observed(const RangeImage& image, const Eigen::Vector3f& p) {
    std::uint8_t out = 7;
    observed_by_scan(1, p.data(), image, rays, Pose::Identity(), rule, 0.004f, 3.0f, Parallelism{1}, &out);
    return out;
  }
};

TEST_F(ObservedByScan, OnOrInFrontOfTheSurfaceButNotBehindIt) {
  const Eigen::Vector3f d = rays.ray_S(30, 33);
  const float t_wall = 1.0f / d.z();
  EXPECT_EQ(observed(wall, (t_wall - 0.3f) * d), 1);    // free space in front
  EXPECT_EQ(observed(wall, (t_wall - 0.001f) * d), 1);  // on the surface
  EXPECT_EQ(observed(wall, (t_wall + 0.003f) * d), 1);  // within the tolerance
  EXPECT_EQ(observed(wall, (t_wall + 0.01f) * d), 0);   // behind it: occluded
  // Outside the image, or on its last pixels (no full 3 x 3 neighbourhood): not observed.
  EXPECT_EQ(observed(wall, Eigen::Vector3f(2.0f, 0.0f, 1.0f)), 0);
  EXPECT_EQ(observed(wall, 0.5f * rays.ray_S(0, 30)), 0);
  EXPECT_EQ(observed(wall, Eigen::Vector3f(0.0f, 0.0f, -1.0f)), 0);
}

TEST_F(ObservedByScan, NotNearNoReturnsOrDiscontinuities) {
  RangeImage holed = wall;
  holed.at(31, 33) = RangeImage::kNoReturn;
  const Eigen::Vector3f d = rays.ray_S(30, 33);
  EXPECT_EQ(observed(holed, 0.8f * d), 0);  // the hole is in its 3 x 3 neighbourhood
  EXPECT_EQ(observed(holed, 0.8f * rays.ray_S(27, 33)), 1);
  // A step in range within the neighbourhood: this scan cannot tell.
  RangeImage step = wall;
  for (int row = 0; row < 64; ++row)
    for (int col = 34; col < 64; ++col) step.at(row, col) = 1.5f / rays.ray_S(row, col).z();
  EXPECT_EQ(observed(step, 0.8f * d), 0);
  EXPECT_EQ(observed(step, 0.8f * rays.ray_S(30, 20)), 1);
  // All beyond range: free up to max range.
  RangeImage empty(64, 64);
  std::fill(empty.range_m.begin(), empty.range_m.end(), RangeImage::kBeyondRange);
  EXPECT_EQ(observed(empty, 2.9f * d), 1);
  EXPECT_EQ(observed(empty, 3.1f * d), 0);
}

}  // namespace
}  // namespace insitu
