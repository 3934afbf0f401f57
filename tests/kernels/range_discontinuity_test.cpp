// Range discontinuities, occlusion lines, line sampling, the observation test and the
// occlusion-surface normals, against analytic images (planes, steps), the contract's ray model
// and the plain references.

#include "kernels/range_discontinuity.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace insitu {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

ScannerConfig small_scanner(int size_px) {
  ScannerConfig s;
  s.width = size_px;
  s.height = size_px;
  return s;  // 45 deg, 1 mm noise, 70 deg breakdown
}

Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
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
RangeImage plane_image(const ScannerConfig& s, const std::vector<Plane>& planes,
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

std::vector<OcclusionLine> lines_of(const RangeImage& image, const PixelRayTable& rays, const Pose& X_WS,
                                    const DiscontinuityRule& rule, int threads) {
  std::vector<std::uint32_t> rows(static_cast<std::size_t>(rays.height()) + 1);
  std::vector<OcclusionLine> lines(count_occlusion_lines(image, rays, rule, Parallelism{threads}, rows.data()));
  extract_occlusion_lines(image, rays, X_WS, rule, rows.data(), Parallelism{threads}, lines.data());
  return lines;
}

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

// Occlusion-surface normals: image-window search with closed-form runs vs brute force over the
// explicit samples.
TEST(OcclusionSurfaceNormals, EqualTheBruteForceReference) {
  const ScannerConfig s = small_scanner(128);
  const PixelRayTable rays(s.width, s.height, s.fov_rad);
  const DiscontinuityRule rule = DiscontinuityRule::for_scanner(s);
  const Pose X_WS = look_at(Eigen::Vector3d(0.0, -1.0, 1.2), Eigen::Vector3d(0.0, 0.0, 0.2));
  // A tilted step: two planes in S, plus a band beyond range and a few holes.
  std::vector<std::pair<int, int>> holes;
  for (int i = 0; i < 40; ++i) holes.push_back({(i * 37) % 128, (i * 53) % 128});
  RangeImage image = plane_image(s, {{Eigen::Vector3d(0.2, 0.1, -1).normalized(), -1.0}}, holes);
  for (int row = 0; row < s.height; ++row)
    for (int col = 0; col < s.width; ++col) {
      if (col > 70 + row / 4 && image.at(row, col) > 0) image.at(row, col) *= 1.3f;
      if (row < 10 && col > 100) image.at(row, col) = RangeImage::kBeyondRange;
    }
  const std::vector<OcclusionLine> lines = lines_of(image, rays, X_WS, rule, 2);
  const LineSampling sampling{0.005f, 0.06f};
  std::vector<std::uint32_t> offsets(lines.size() + 1);
  const std::size_t k = count_line_samples(lines.size(), lines.data(), sampling, offsets.data());
  std::vector<float> samples(3 * k);
  std::vector<std::uint8_t> far(k);
  std::vector<std::uint32_t> line_of(k);
  sample_lines(lines.size(), lines.data(), sampling, offsets.data(), Parallelism{2}, samples.data(), far.data(), line_of.data());
  // Queries: every 7th sample, displaced a little off its line.
  std::vector<float> queries;
  for (std::size_t i = 0; i < k; i += 7)
    for (int a = 0; a < 3; ++a) queries.push_back(samples[3 * i + a] + 0.001f * static_cast<float>(a - 1));
  const std::size_t m = queries.size() / 3;
  ASSERT_GT(m, 200u);
  const float radius = 0.04f;
  std::vector<float> ref_normals(3 * m), normals(3 * m), normals_one(3 * m);
  std::vector<std::uint32_t> ref_count(m), count(m), count_one(m);
  occlusion_surface_normals_reference(k, samples.data(), m, queries.data(), radius, 8, ref_normals.data(), ref_count.data());
  std::vector<std::uint32_t> pixel_offsets(static_cast<std::size_t>(s.width) * s.height + 1);
  std::vector<OcclusionEnd> ends(2 * lines.size());
  const Eigen::Vector3f origin = X_WS.translation().cast<float>();
  ends.resize(index_occlusion_ends(lines.size(), lines.data(), sampling, origin, s.width, s.height,
                                   nullptr, 0.0f, pixel_offsets.data(), ends.data()));
  occlusion_surface_normals(ends.data(), pixel_offsets.data(), rays, X_WS, sampling.spacing_m, m, queries.data(),
                            radius, 8, Parallelism{2}, normals.data(), count.data());
  occlusion_surface_normals(ends.data(), pixel_offsets.data(), rays, X_WS, sampling.spacing_m, m, queries.data(),
                            radius, 8, Parallelism{1}, normals_one.data(), count_one.data());
  std::size_t exact = 0, fitted = 0;
  for (std::size_t q = 0; q < m; ++q) {
    // Samples within float rounding of the sphere may go either way.
    ASSERT_LE(std::abs(static_cast<long>(count[q]) - static_cast<long>(ref_count[q])), 1) << q;
    exact += count[q] == ref_count[q] ? 1 : 0;
    ASSERT_EQ(count[q], count_one[q]);
    ASSERT_EQ(normals[3 * q], normals_one[3 * q]);  // thread count does not matter
    if (ref_count[q] < 8 || count[q] != ref_count[q]) continue;
    ++fitted;
    const Eigen::Vector3f a(&normals[3 * q]), b(&ref_normals[3 * q]);
    ASSERT_GT(std::abs(a.dot(b)), std::cos(1e-3f)) << q;  // up to sign, within 1 mrad
  }
  EXPECT_GT(exact, m * 99 / 100);
  EXPECT_GT(fitted, m / 2);
  // A region that holds every query leaves the normals unchanged (ends pruned away from it).
  Aabb region{Eigen::Vector3d::Constant(1e9), Eigen::Vector3d::Constant(-1e9)};
  for (std::size_t q = 0; q < m; ++q)
    for (int a = 0; a < 3; ++a) {
      region.min[a] = std::min<double>(region.min[a], queries[3 * q + a]);
      region.max[a] = std::max<double>(region.max[a], queries[3 * q + a]);
    }
  std::vector<OcclusionEnd> pruned(2 * lines.size());
  pruned.resize(index_occlusion_ends(lines.size(), lines.data(), sampling, origin, s.width, s.height,
                                     &region, radius, pixel_offsets.data(), pruned.data()));
  EXPECT_LE(pruned.size(), ends.size());
  std::vector<float> normals_pruned(3 * m);
  std::vector<std::uint32_t> count_pruned(m);
  occlusion_surface_normals(pruned.data(), pixel_offsets.data(), rays, X_WS, sampling.spacing_m, m, queries.data(),
                            radius, 8, Parallelism{2}, normals_pruned.data(), count_pruned.data());
  EXPECT_EQ(count_pruned, count);
}

TEST(OcclusionSurfaceNormals, IndexSortsEndsByNearPixel) {
  std::vector<OcclusionLine> lines(4);
  for (OcclusionLine& line : lines) line.side_W = Eigen::Vector3f(1, 0, 0);
  const int pixels[4][2] = {{2, 3}, {0, 1}, {2, 1}, {0, 1}};
  for (int i = 0; i < 4; ++i) {
    lines[i].near_W = Eigen::Vector3f(0, 0, 1.0f + i);
    lines[i].direction_W = Eigen::Vector3f(0, 0, 1);
    lines[i].length_m = i == 0 ? 0.1f : kInf;
    lines[i].cause = i == 0 ? OcclusionCause::kRangeJump : OcclusionCause::kBeyondRange;
    lines[i].near_row = pixels[i][0];
    lines[i].near_col = pixels[i][1];
  }
  const LineSampling sampling{0.005f, 0.02f};
  std::vector<std::uint32_t> offsets(4 * 4 + 1);
  std::vector<OcclusionEnd> ends(8);
  ASSERT_EQ(index_occlusion_ends(4, lines.data(), sampling, Eigen::Vector3f::Zero(), 4, 4, nullptr, 0.0f,
                                 offsets.data(), ends.data()),
            5u);
  // Pixel (0, 1): lines 1 then 3; (2, 1): line 2; (2, 3): line 0's near then far end.
  EXPECT_EQ(offsets[1], 0u);
  EXPECT_EQ(offsets[2], 2u);
  EXPECT_EQ(offsets[9], 2u);
  EXPECT_EQ(offsets[10], 3u);
  EXPECT_EQ(offsets[11], 3u);
  EXPECT_EQ(offsets[12], 5u);
  EXPECT_EQ(offsets[16], 5u);
  EXPECT_FLOAT_EQ(ends[0].anchor_W.z(), 2.0f);
  EXPECT_FLOAT_EQ(ends[1].anchor_W.z(), 4.0f);
  EXPECT_FLOAT_EQ(ends[2].anchor_W.z(), 3.0f);
  EXPECT_FLOAT_EQ(ends[3].anchor_W.z(), 1.0f);
  EXPECT_FLOAT_EQ(ends[4].anchor_W.z(), 1.1f);
  EXPECT_FLOAT_EQ(ends[4].direction_W.z(), -1.0f);
  // Depth intervals hold the samples' distances to the origin.
  EXPECT_LE(ends[3].depth_lo_m, 1.005f);
  EXPECT_GE(ends[3].depth_hi_m, 1.02f);
}

}  // namespace
}  // namespace insitu
