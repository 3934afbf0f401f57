// The occlusion-surface normals (kernels/occlusion_normals.h): the image-window search with
// closed-form runs against the brute force over the explicit samples, and the index of the
// sampled ends.

#include "kernels/occlusion_normals.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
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
