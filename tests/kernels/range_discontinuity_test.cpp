// Range discontinuities, occlusion lines and line sampling, against analytic images (planes,
// steps), the contract's ray model and the plain reference.

#include "kernels/range_discontinuity.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tests/support/range_images.h"

namespace insitu {
namespace {

using testing::lines_of;
using testing::look_at;
using testing::plane_image;
using testing::small_scanner;

constexpr float kInf = std::numeric_limits<float>::infinity();

// A front-facing wall at z = 1 m in S for columns < w / 2 and one at z = 1.5 m beyond: a step.
RangeImage step_image(const ScannerConfig& s) {
  RangeImage image(s.width, s.height);
  for (int row = 0; row < s.height; ++row)
    for (int col = 0; col < s.width; ++col) {
      const Eigen::Vector3d ray = pixel_ray_S(s, row, col);
      const double z = col < s.width / 2 ? 1.0 : 1.5;
      image.at(row, col) = static_cast<float>(z / ray.z());
    }
  return image;
}

TEST(DiscontinuityRule, ThresholdIsTheLargestStepOfASeenPlanePlusNoise) {
  const ScannerConfig s = small_scanner(256);
  const DiscontinuityRule rule = DiscontinuityRule::for_scanner(s, 4.0);
  EXPECT_NEAR(rule.jump_offset_m, 4.0 * std::sqrt(2.0) * 0.001, 1e-7);
  // Independent check of the slope term: a plane whose normal makes exactly the breakdown angle
  // with the ray of pixel (128, 128), tilted about the image x axis so that the next row's ray
  // (delta = fov / 256 farther) is steeper: the range step between the two rays at range r is
  // the slope term times r, to first order.
  const Eigen::Vector3d a = pixel_ray_S(s, 127, 128), b = pixel_ray_S(s, 128, 128);
  const double delta = std::acos(a.dot(b));
  const Eigen::Vector3d axis = a.cross(b).normalized();
  // The plane normal: -b rotated by the breakdown angle about the axis, towards a, so that the
  // incidence at b is theta_b and at a it is theta_b - delta.
  const Eigen::Vector3d n = Eigen::AngleAxisd(-s.breakdown_angle_rad, axis) * (-b);
  const double incidence_b = std::acos(-n.dot(b));
  const double incidence_a = std::acos(-n.dot(a));
  ASSERT_NEAR(incidence_b, s.breakdown_angle_rad, 1e-9);
  ASSERT_NEAR(incidence_a, s.breakdown_angle_rad - delta, 1e-9);
  const double d = 1.0;  // plane -n . p = d
  const double range_a = d / (-n.dot(a)), range_b = d / (-n.dot(b));
  const double step = range_b - range_a;
  // The rule's slope term uses delta = fov / min(w, h) = this delta exactly.
  EXPECT_NEAR(rule.jump_per_m * range_a, step, 1e-6 * range_a + 1e-3 * step);
  EXPECT_GT(rule.threshold_m(static_cast<float>(range_a)), step);  // seen as continuous
}

TEST(OcclusionLines, StepBetweenTwoWallsGivesJumpLinesOnTheStep) {
  const ScannerConfig s = small_scanner(64);
  const PixelRayTable rays(s.width, s.height, s.fov_rad);
  DiscontinuityRule rule = DiscontinuityRule::for_scanner(s);
  rule.image_border = false;
  const Pose X_WS = look_at(Eigen::Vector3d(0.2, -0.3, 1.0), Eigen::Vector3d(0.5, 1.0, 0.9));
  const RangeImage image = step_image(s);
  const std::vector<OcclusionLine> lines = lines_of(image, rays, X_WS, rule, 2);
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(s.height));  // one per row, on the step
  const Eigen::Vector3d origin = X_WS.translation();
  for (const OcclusionLine& line : lines) {
    EXPECT_EQ(line.cause, OcclusionCause::kRangeJump);
    EXPECT_EQ(line.near_col, s.width / 2 - 1);
    EXPECT_EQ(line.other_col, s.width / 2);
    EXPECT_EQ(line.near_row, line.other_row);
    // p_near on the 1 m wall, p_far on the 1.5 m one, in the world through X_WS.
    const Eigen::Vector3d near_S = X_WS.inverse() * line.near_W.cast<double>();
    const Eigen::Vector3d far_S = X_WS.inverse() * line.far_W().cast<double>();
    EXPECT_NEAR(near_S.z(), 1.0, 1e-5);
    EXPECT_NEAR(far_S.z(), 1.5, 1e-5);
    EXPECT_NEAR((near_S.normalized() - pixel_ray_S(s, line.near_row, line.near_col)).norm(), 0.0, 1e-5);
    EXPECT_NEAR(line.direction_W.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(line.side_W.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(line.side_W.dot(line.direction_W), 0.0f, 1e-5f);
    // The side points from the near ray towards the far pixel's ray (to +x in S here).
    const Eigen::Vector3d side_S = X_WS.linear().transpose() * line.side_W.cast<double>();
    EXPECT_GT(side_S.x(), 0.5);
    (void)origin;
  }
}

TEST(OcclusionLines, BeyondRangeNoReturnAndBorderCauses) {
  const ScannerConfig s = small_scanner(32);
  const PixelRayTable rays(s.width, s.height, s.fov_rad);
  const Pose X_WS = Pose::Identity();
  // A wall at 1 m with one no-return pixel in the middle and the right quarter beyond range.
  RangeImage image = plane_image(s, {{Eigen::Vector3d(0, 0, -1), -1.0}}, {{10, 10}});
  for (int row = 0; row < s.height; ++row)
    for (int col = 24; col < s.width; ++col) image.at(row, col) = RangeImage::kBeyondRange;
  DiscontinuityRule rule = DiscontinuityRule::for_scanner(s);
  rule.image_border = false;
  const std::vector<OcclusionLine> lines = lines_of(image, rays, X_WS, rule, 1);
  std::size_t no_return = 0, beyond = 0;
  for (const OcclusionLine& line : lines) {
    ASSERT_NE(line.cause, OcclusionCause::kRangeJump);
    if (line.cause == OcclusionCause::kNoReturn) {
      ++no_return;
      // Towards the scanner origin, over the whole way there.
      EXPECT_LT((line.direction_W + line.near_W.normalized()).norm(), 1e-5f);
      EXPECT_NEAR(line.length_m, line.near_W.norm(), 1e-5f);
      EXPECT_EQ(std::abs(line.other_row - 10) + std::abs(line.other_col - 10), 0);
    } else {
      ++beyond;
      EXPECT_EQ(line.near_col, 23);
      EXPECT_EQ(line.other_col, 24);
      EXPECT_TRUE(std::isinf(line.length_m));
      // Along the beyond-range pixel's ray.
      EXPECT_LT((line.direction_W - rays.ray_S(line.other_row, line.other_col)).norm(), 1e-6f);
    }
  }
  EXPECT_EQ(no_return, 4u);  // the four neighbours of the hole
  EXPECT_EQ(beyond, static_cast<std::size_t>(s.height));
  // With the border rule, every return on the border adds one line per outside neighbour:
  // columns 0 .. 23 on the top and bottom rows, rows 0 .. h - 1 on the left column (the right
  // border is beyond range: no return there), corners twice.
  rule.image_border = true;
  const std::vector<OcclusionLine> with_border = lines_of(image, rays, X_WS, rule, 2);
  EXPECT_EQ(with_border.size(), lines.size() + 2 * 24 + static_cast<std::size_t>(s.height));
}

TEST(OcclusionLines, OptimisedEqualsReferenceAndIsDeterministic) {
  const ScannerConfig s = small_scanner(96);
  const PixelRayTable rays(s.width, s.height, s.fov_rad);
  const DiscontinuityRule rule = DiscontinuityRule::for_scanner(s);
  const Pose X_WS = look_at(Eigen::Vector3d(1.0, -2.0, 1.5), Eigen::Vector3d(0.0, 0.5, 0.3));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> range(0.4f, 2.5f);
  std::uniform_int_distribution<int> kind(0, 19);
  RangeImage image(s.width, s.height);
  // Patches of smooth ranges with random steps, holes, beyond-range and NaN pixels.
  for (int row = 0; row < s.height; ++row)
    for (int col = 0; col < s.width; ++col) {
      const int k = kind(rng);
      float r = 1.0f + 0.3f * std::sin(0.2f * row) + ((col / 9 + row / 13) % 3) * 0.25f;
      if (k == 0) r = RangeImage::kNoReturn;
      else if (k == 1) r = RangeImage::kBeyondRange;
      else if (k == 2) r = std::numeric_limits<float>::quiet_NaN();
      else if (k == 3) r = range(rng);
      image.at(row, col) = r;
    }
  std::vector<OcclusionLine> reference(200000);
  reference.resize(extract_occlusion_lines_reference(image, s.fov_rad, X_WS, rule, reference.size(), reference.data()));
  const std::vector<OcclusionLine> one = lines_of(image, rays, X_WS, rule, 1);
  const std::vector<OcclusionLine> two = lines_of(image, rays, X_WS, rule, 2);
  ASSERT_GT(reference.size(), 1000u);
  ASSERT_EQ(one.size(), reference.size());
  ASSERT_EQ(two.size(), reference.size());
  constexpr float kFloatVsDoubleRaysM = 1e-5f;  // 10 um: float table vs double pixel_ray_S
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const OcclusionLine &a = one[i], &b = reference[i];
    ASSERT_EQ(a.cause, b.cause) << i;
    ASSERT_EQ(a.near_row, b.near_row) << i;
    ASSERT_EQ(a.near_col, b.near_col) << i;
    ASSERT_EQ(a.other_row, b.other_row) << i;
    ASSERT_EQ(a.other_col, b.other_col) << i;
    ASSERT_LT((a.near_W - b.near_W).norm(), kFloatVsDoubleRaysM) << i;
    ASSERT_LT((a.direction_W - b.direction_W).norm(), 1e-4f) << i;
    if (std::isfinite(b.length_m)) {
      ASSERT_NEAR(a.length_m, b.length_m, kFloatVsDoubleRaysM) << i;
    }
    // Bit for bit at any thread count.
    ASSERT_EQ(a.near_W, two[i].near_W);
    ASSERT_EQ(a.direction_W, two[i].direction_W);
    ASSERT_EQ(a.side_W, two[i].side_W);
  }
}

TEST(LineSampling, SamplesLieAtMultiplesOfTheSpacingFromTheSeenEnds) {
  OcclusionLine jump{};
  jump.side_W = Eigen::Vector3f(1, 0, 0);
  jump.near_W = Eigen::Vector3f(1, 2, 3);
  jump.direction_W = Eigen::Vector3f(0, 0.6f, 0.8f);
  jump.length_m = 0.03f;  // half is 15 mm: 3 samples per end at 5 mm
  jump.cause = OcclusionCause::kRangeJump;
  OcclusionLine beyond = jump;
  beyond.cause = OcclusionCause::kBeyondRange;
  beyond.length_m = kInf;
  OcclusionLine hole = jump;
  hole.cause = OcclusionCause::kNoReturn;
  hole.length_m = 0.012f;  // 2 samples
  const std::vector<OcclusionLine> lines{jump, beyond, hole};
  const LineSampling sampling{0.005f, 0.02f};
  std::vector<std::uint32_t> offsets(lines.size() + 1);
  ASSERT_EQ(count_line_samples(lines.size(), lines.data(), sampling, offsets.data()), 6u + 4u + 2u);
  EXPECT_EQ(offsets, (std::vector<std::uint32_t>{0, 6, 10, 12}));
  std::vector<float> xyz(3 * 12);
  std::vector<std::uint8_t> far(12);
  std::vector<std::uint32_t> line(12);
  sample_lines(lines.size(), lines.data(), sampling, offsets.data(), Parallelism{2}, xyz.data(), far.data(), line.data());
  auto p = [&](std::size_t i) { return Eigen::Vector3f(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]); };
  for (int k = 1; k <= 3; ++k) {
    EXPECT_LT((p(k - 1) - (jump.near_W + 0.005f * k * jump.direction_W)).norm(), 1e-6f);
    EXPECT_EQ(far[k - 1], 0);
    EXPECT_LT((p(2 + k) - (jump.far_W() - 0.005f * k * jump.direction_W)).norm(), 1e-6f);
    EXPECT_EQ(far[2 + k], 1);
  }
  for (int k = 1; k <= 4; ++k) EXPECT_LT((p(5 + k) - (beyond.near_W + 0.005f * k * beyond.direction_W)).norm(), 1e-6f);
  EXPECT_EQ(line[11], 2u);
  // A reach that is a multiple of the spacing keeps its last sample despite rounding.
  const LineSampling tight{0.004f, 0.02f};
  ASSERT_EQ(count_line_samples(1, &beyond, tight, offsets.data()), 5u);
}

}  // namespace
}  // namespace insitu
