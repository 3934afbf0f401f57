// link_groups() against connected components found by brute force, and facing_index().

#include "kernels/link_groups.h"

#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

// Connected components by breadth-first search over all pairs.
std::vector<std::vector<std::uint32_t>> brute_groups(const Eigen::Matrix3Xd& xyz, double link_m,
                                                     const std::vector<std::uint8_t>& labels) {
  const auto n = static_cast<std::size_t>(xyz.cols());
  std::vector<int> group(n, -1);
  std::vector<std::vector<std::uint32_t>> out;
  for (std::size_t s = 0; s < n; ++s) {
    if (group[s] >= 0) continue;
    std::vector<std::uint32_t> members{static_cast<std::uint32_t>(s)};
    group[s] = static_cast<int>(out.size());
    for (std::size_t k = 0; k < members.size(); ++k)
      for (std::size_t j = 0; j < n; ++j)
        if (group[j] < 0 && labels[j] == labels[members[k]] &&
            (xyz.col(j) - xyz.col(members[k])).squaredNorm() < link_m * link_m) {
          group[j] = group[s];
          members.push_back(static_cast<std::uint32_t>(j));
        }
    std::sort(members.begin(), members.end());
    out.push_back(std::move(members));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

TEST(LinkGroups, AreTheConnectedComponentsOfTheLinkGraph) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0.0, 0.5);
  std::uniform_int_distribution<int> label(0, 2);
  for (int trial = 0; trial < 5; ++trial) {
    const int n = 600;
    Eigen::Matrix3Xd xyz(3, n);
    std::vector<std::uint8_t> labels(n);
    for (int i = 0; i < n; ++i) {
      xyz.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 * u(rng));
      labels[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(trial == 0 ? 0 : label(rng));
    }
    EXPECT_EQ(link_groups(xyz, 0.04, labels), brute_groups(xyz, 0.04, labels)) << trial;
  }
  // Without labels all points are alike.
  Eigen::Matrix3Xd line(3, 4);
  line << 0, 0.03, 0.06, 0.2, 0, 0, 0, 0, 0, 0, 0, 0;
  const auto groups = link_groups(line, 0.04);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0], (std::vector<std::uint32_t>{0, 1, 2}));
  EXPECT_EQ(groups[1], (std::vector<std::uint32_t>{3}));
}

TEST(LinkGroups, FacingIsTheNearestAxisDirection) {
  EXPECT_STREQ(facing_name(facing_index({0.9, 0.3, -0.2})), "+x");
  EXPECT_STREQ(facing_name(facing_index({0.1, -0.7, 0.6})), "-y");
  EXPECT_STREQ(facing_name(facing_index({0.1, 0.2, -0.9})), "-z");
  EXPECT_EQ(facings(Eigen::Matrix3Xd::Identity(3, 3)), (std::vector<std::uint8_t>{0, 2, 4}));
}

}  // namespace
}  // namespace insitu
