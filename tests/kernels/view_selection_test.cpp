// The ranking of the viewpoints (kernels/view_selection.h): analytic cases, and the counting-sort
// selection against the plain partial sort of tests/support/view_votes_reference.h.

#include "kernels/view_selection.h"

#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "schemas/view_tensor.h"
#include "tests/support/view_votes_reference.h"

namespace insitu {
namespace {

ViewSpace test_space() { return ViewSpace(Eigen::Vector3d(0.0, 0.0, 0.1), {0.3, 0.4, 0.5, 0.6}); }

TEST(ViewSelection, SortsByVotesThenIndexAboveTheThreshold) {
  const ViewSpace space = test_space();
  ViewTensor tensor(4);
  auto set = [&](int s, int ip, int jp, int io, int jo, std::uint32_t v) {
    tensor.mutable_votes()[ViewTensor::index(s, ip, jp, io, jo)] = v;
  };
  set(3, 1, 2, 3, 4, 9);
  set(0, 5, 5, 5, 5, 12);
  set(2, 0, 0, 0, 1, 9);
  set(1, 31, 31, 31, 31, 15);  // exactly 15% of 100: not more
  set(0, 0, 0, 0, 0, 16);
  ViewSelectConfig config;
  config.min_fraction = 0.08;
  std::vector<Viewpoint> list = select_viewpoints(tensor, space, 100, config);
  ASSERT_EQ(list.size(), 5u);
  EXPECT_EQ(list[0].votes, 16u);
  EXPECT_EQ(list[1].votes, 15u);
  EXPECT_EQ(list[2].votes, 12u);
  EXPECT_EQ(list[3].votes, 9u);
  EXPECT_EQ(list[3].s, 2);  // the smaller flat index first among equals
  EXPECT_EQ(list[4].s, 3);
  EXPECT_EQ(list[4].io, 3);
  EXPECT_EQ(list[4].jo, 4);
  EXPECT_TRUE(list[4].position_W.isApprox(space.position_W(3, 1, 2)));
  EXPECT_TRUE(list[4].axis_W.isApprox(ViewSpace::axis_W(3, 4)));
  config.min_fraction = 0.15;
  list = select_viewpoints(tensor, space, 100, config);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0].votes, 16u);
  config.min_fraction = 0.0;
  config.max_count = 2;
  list = select_viewpoints(tensor, space, 100, config);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[1].votes, 15u);
  const Viewpoint best = best_viewpoint(tensor, space);
  EXPECT_EQ(best.votes, 16u);
  EXPECT_EQ(best.flat_index, 0u);
  tensor.mutable_votes()[77] = 16;  // a tie: the first stays best
  EXPECT_EQ(best_viewpoint(tensor, space).flat_index, 0u);
}

// The counting-sort selection equals the plain partial sort on tensors full of ties, at every
// thread count, for thresholds on and between integers and for caps that cut inside a run of
// equal counts; best_viewpoint() is the first of the maximal counters.
TEST(ViewSelection, EqualsThePlainSortWithTiesAtAnyThreadCount) {
  const ViewSpace space = test_space();
  std::mt19937_64 rng(11);
  // (targets, min_fraction, max_count): thresholds on an integer (15 of 100, 10 of 200, 0) and
  // between integers (2.997 of 3, 20.0001), caps below, inside and above what qualifies.
  const struct {
    std::size_t targets;
    double fraction;
    std::size_t cap;
  } cases[] = {{100, 0.0, 5000000}, {100, 0.15, 1000}, {200, 0.05, 65536},
               {3, 0.999, 1},       {100, 0.200001, 5000000}, {3, 0.0, 1000}};
  for (int trial = 0; trial < 3; ++trial) {
    ViewTensor tensor(4);
    auto votes = tensor.mutable_votes();
    // Mostly zero, the rest small counts (many ties), a few large ones.
    std::uniform_int_distribution<int> kind(0, 99), small(1, 40), large(41, 400);
    for (auto& v : votes) {
      const int k = kind(rng);
      v = k < 95 ? 0u : k < 99 ? static_cast<std::uint32_t>(small(rng))
                               : static_cast<std::uint32_t>(large(rng));
    }
    if (trial == 2) std::fill(votes.begin(), votes.end(), 7u);  // one run of equal counts
    for (const auto& c : cases) {
      if (trial == 2 && c.cap > 65536) continue;  // 4.19 M viewpoints: too many to list
      const ViewSelectConfig config{.min_fraction = c.fraction, .max_count = c.cap};
      const std::vector<Viewpoint> want =
          testing::reference_select_viewpoints(tensor, space, c.targets, config);
      for (int threads : {1, 2, 3}) {
        const std::vector<Viewpoint> got =
            select_viewpoints(tensor, space, c.targets, config, Parallelism{threads});
        ASSERT_EQ(got.size(), want.size())
            << trial << " " << c.targets << " " << c.fraction << " " << c.cap << " " << threads;
        for (std::size_t k = 0; k < got.size(); ++k) {
          ASSERT_EQ(got[k].flat_index, want[k].flat_index) << k;
          ASSERT_EQ(got[k].votes, want[k].votes) << k;
        }
      }
    }
    const auto it = std::max_element(votes.begin(), votes.end());
    for (int threads : {1, 2, 3}) {
      const Viewpoint best = best_viewpoint(tensor, space, Parallelism{threads});
      EXPECT_EQ(best.flat_index, static_cast<std::size_t>(it - votes.begin())) << threads;
      EXPECT_EQ(best.votes, *it);
    }
  }
}

}  // namespace
}  // namespace insitu
