// The robot-body filter against hand-worked distances to capsules.

#include "kernels/self_filter.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

TEST(SelfFilter, DistanceToCapsuleAxis) {
  const Capsule c{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 0.1};
  EXPECT_DOUBLE_EQ(distance_to_capsule_axis(c, {0.5, 0.3, 0.4}), 0.5);  // beside the segment
  EXPECT_DOUBLE_EQ(distance_to_capsule_axis(c, {-0.3, 0.4, 0.0}), 0.5);  // beyond end a
  EXPECT_DOUBLE_EQ(distance_to_capsule_axis(c, {1.6, 0.0, 0.8}), 1.0);   // beyond end b
  const Capsule sphere{Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1), 0.2};
  EXPECT_DOUBLE_EQ(distance_to_capsule_axis(sphere, {1, 1, 3}), 2.0);
}

TEST(SelfFilter, ClearsExactlyTheHitsWithinRadiusPlusMargin) {
  const std::vector<Capsule> body = {{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 0.1},
                                     {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.5, 0, 1), 0.05}};
  const double margin_m = 0.02;
  const std::vector<Eigen::Vector3d> ends = {
      {0.11, 0.0, 0.5},   // 0.11 from link 0 axis: inside 0.12
      {0.13, 0.0, 0.5},   // 0.13: outside
      {0.3, 0.06, 1.0},   // 0.06 from link 1 axis: inside 0.07
      {0.3, 0.0, 1.08},   // 0.08: outside
      {0.0, 0.0, -0.115}, // below the cap of link 0: 0.115 < 0.12, inside
      {2.0, 2.0, 2.0},    // far
      {0.0, 0.0, 0.5},    // on the axis, but not a hit (a beyond-range ray): untouched
  };
  std::vector<std::uint8_t> is_hit = {1, 1, 1, 1, 1, 1, 0};
  const std::size_t cleared =
      exclude_body_hits(ends.size(), ends.data(), body, margin_m, {}, is_hit.data());
  EXPECT_EQ(cleared, 3u);
  EXPECT_EQ(is_hit, (std::vector<std::uint8_t>{0, 1, 0, 1, 0, 1, 0}));
  // No capsules: nothing changes.
  std::vector<std::uint8_t> all = {1, 1, 1};
  EXPECT_EQ(exclude_body_hits(3, ends.data(), {}, margin_m, {}, all.data()), 0u);
  EXPECT_EQ(all, (std::vector<std::uint8_t>{1, 1, 1}));
}

TEST(SelfFilter, SameResultAtAnyThreadCount) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> ends(20000);
  for (auto& e : ends) e = Eigen::Vector3d(u(rng), u(rng), u(rng));
  const std::vector<Capsule> body = {{Eigen::Vector3d(-0.5, 0, 0), Eigen::Vector3d(0.5, 0.2, 0.1), 0.2},
                                     {Eigen::Vector3d(0, -0.6, 0.3), Eigen::Vector3d(0, 0.6, 0.3), 0.1}};
  std::vector<std::uint8_t> expected(ends.size(), 1);
  std::size_t expected_cleared = 0;
  for (std::size_t i = 0; i < ends.size(); ++i)  // brute force
    for (const Capsule& c : body)
      if (distance_to_capsule_axis(c, ends[i]) <= c.radius_m + 0.01) {
        expected[i] = 0;
        ++expected_cleared;
        break;
      }
  ASSERT_GT(expected_cleared, 100u);
  for (int threads : {1, 2, 7}) {
    std::vector<std::uint8_t> is_hit(ends.size(), 1);
    EXPECT_EQ(exclude_body_hits(ends.size(), ends.data(), body, 0.01, Parallelism{threads},
                                is_hit.data()),
              expected_cleared);
    EXPECT_EQ(is_hit, expected);
  }
}

}  // namespace
}  // namespace insitu
