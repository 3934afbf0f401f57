#include "kernels/kdtree.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

std::vector<float> random_cloud(std::size_t n, std::mt19937_64& rng, float scale = 1.0f) {
  std::uniform_real_distribution<float> u(-scale, scale);
  std::vector<float> xyz(3 * n);
  for (float& v : xyz) v = u(rng);
  return xyz;
}

// A cloud with duplicated points and points on a coarse grid: many exactly equal distances,
// which exercises the tie-break by index.
std::vector<float> grid_cloud_with_duplicates(std::mt19937_64& rng) {
  std::vector<float> xyz;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 6; ++k) {
        xyz.insert(xyz.end(), {0.25f * i, 0.25f * j, 0.25f * k});
        if ((i + j + k) % 5 == 0) xyz.insert(xyz.end(), {0.25f * i, 0.25f * j, 0.25f * k});
      }
  // Shuffle the points (as triples) so duplicates are not adjacent in index order.
  const std::size_t n = xyz.size() / 3;
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<float> out(xyz.size());
  for (std::size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) out[3 * i + a] = xyz[3 * order[i] + a];
  return out;
}

void expect_same_as_brute_force(const std::vector<float>& xyz, const std::vector<float>& queries,
                                int leaf_size) {
  const std::size_t n = xyz.size() / 3;
  KdTree tree;
  tree.build(n, xyz.data(), leaf_size);
  ASSERT_EQ(tree.size(), n);
  const std::size_t k = 9;
  std::vector<std::uint32_t> ti(n + 1), bi(n + 1);
  std::vector<float> td(n + 1), bd(n + 1);
  for (std::size_t q = 0; q < queries.size() / 3; ++q) {
    const float* query = queries.data() + 3 * q;
    for (float max_d : {0.05f, 0.3f, std::numeric_limits<float>::infinity()}) {
      std::uint32_t t_index = 7, b_index = 7;
      float t_d2 = -1, b_d2 = -1;
      const bool t_found = tree.nearest(query, max_d, &t_index, &t_d2);
      const bool b_found = nearest_brute_force(n, xyz.data(), query, max_d, &b_index, &b_d2);
      ASSERT_EQ(t_found, b_found) << "query " << q << " max " << max_d;
      EXPECT_EQ(t_index, b_index);
      EXPECT_EQ(t_d2, b_d2);

      const std::size_t t_count = tree.knn(query, k, ti.data(), td.data(), max_d);
      const std::size_t b_count = knn_brute_force(n, xyz.data(), query, k, bi.data(), bd.data(), max_d);
      ASSERT_EQ(t_count, b_count);
      for (std::size_t i = 0; i < t_count; ++i) {
        EXPECT_EQ(ti[i], bi[i]) << "query " << q << " rank " << i;
        EXPECT_EQ(td[i], bd[i]);
      }
    }
    for (float radius : {0.0f, 0.1f, 0.26f, 0.5f}) {
      const std::size_t t_count = tree.radius_search(query, radius, ti.size(), ti.data(), td.data());
      const std::size_t b_count =
          radius_search_brute_force(n, xyz.data(), query, radius, bi.size(), bi.data(), bd.data());
      ASSERT_EQ(t_count, b_count) << "query " << q << " radius " << radius;
      EXPECT_EQ(tree.radius_search(query, radius, 0, nullptr, nullptr), t_count);  // count first
      // The tree reports leaf order; compare as sets of (index, d2).
      std::vector<std::pair<std::uint32_t, float>> a, b;
      for (std::size_t i = 0; i < t_count; ++i) a.emplace_back(ti[i], td[i]);
      for (std::size_t i = 0; i < b_count; ++i) b.emplace_back(bi[i], bd[i]);
      std::sort(a.begin(), a.end());
      EXPECT_EQ(a, b);
    }
  }
}

TEST(KdTree, MatchesBruteForceOnRandomClouds) {
  std::mt19937_64 rng(12345);
  for (std::size_t n : {1u, 2u, 5u, 17u, 100u, 1000u, 4099u}) {
    for (int leaf_size : {1, 4, 12, 64}) {
      const auto xyz = random_cloud(n, rng);
      auto queries = random_cloud(40, rng, 1.2f);
      // Queries exactly on data points too.
      for (std::size_t i = 0; i < std::min<std::size_t>(n, 10); ++i)
        queries.insert(queries.end(), xyz.begin() + 3 * i, xyz.begin() + 3 * i + 3);
      SCOPED_TRACE(::testing::Message() << "n=" << n << " leaf=" << leaf_size);
      expect_same_as_brute_force(xyz, queries, leaf_size);
    }
  }
}

TEST(KdTree, MatchesBruteForceWithTiesAndDuplicates) {
  std::mt19937_64 rng(99);
  const auto xyz = grid_cloud_with_duplicates(rng);
  std::vector<float> queries;
  for (int i = 0; i < 30; ++i) {  // on grid points, on cell centres and on edge midpoints
    queries.insert(queries.end(), {0.25f * (i % 12), 0.25f * (i % 7), 0.25f * (i % 5)});
    queries.insert(queries.end(), {0.125f + 0.25f * (i % 11), 0.125f + 0.25f * (i % 9), 0.125f});
    queries.insert(queries.end(), {0.125f + 0.25f * (i % 10), 0.25f * (i % 4), 0.5f});
  }
  for (int leaf_size : {1, 3, 12}) expect_same_as_brute_force(xyz, queries, leaf_size);
}

TEST(KdTree, EmptyTreeFindsNothing) {
  KdTree tree;
  tree.build(0, nullptr);
  const float q[3] = {0, 0, 0};
  std::uint32_t index = 5;
  float d2 = 1;
  EXPECT_FALSE(tree.nearest(q, 10.0f, &index, &d2));
  EXPECT_EQ(index, 5u);
  EXPECT_EQ(tree.knn(q, 3, &index, &d2), 0u);
  EXPECT_EQ(tree.radius_search(q, 10.0f, 0, nullptr, nullptr), 0u);
}

TEST(KdTree, RebuildReusesTheTree) {
  std::mt19937_64 rng(7);
  KdTree tree;
  const auto a = random_cloud(3000, rng);
  tree.build(3000, a.data());
  const auto b = random_cloud(500, rng);
  tree.build(500, b.data());
  ASSERT_EQ(tree.size(), 500u);
  expect_same_as_brute_force(b, random_cloud(20, rng), KdTree::kDefaultLeafSize);
}

TEST(KdTree, RadiusSearchTruncatesToCapacity) {
  std::mt19937_64 rng(3);
  const auto xyz = random_cloud(2000, rng);
  KdTree tree;
  tree.build(2000, xyz.data());
  const float q[3] = {0, 0, 0};
  const std::size_t total = tree.radius_search(q, 0.5f, 0, nullptr, nullptr);
  ASSERT_GT(total, 20u);
  std::vector<std::uint32_t> idx(10, KdTree::kNone);
  EXPECT_EQ(tree.radius_search(q, 0.5f, idx.size(), idx.data(), nullptr), total);
  for (std::uint32_t i : idx) {
    ASSERT_NE(i, KdTree::kNone);
    const float* p = xyz.data() + 3 * i;
    EXPECT_LE(p[0] * p[0] + p[1] * p[1] + p[2] * p[2], 0.25f);
  }
}

}  // namespace
}  // namespace insitu
