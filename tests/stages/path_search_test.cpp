// The path helpers of the planners: steps of at most the given size on every joint, checked by
// an oracle.

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stages/path_search.h"

namespace insitu {
namespace {

/// Free everywhere except where joint 0 lies in [lo, hi] (collision there).
class SlabOracle final : public ConfigOracle {
 public:
  SlabOracle(double lo, double hi) : lo_(lo), hi_(hi) {}
  ConfigCheck check(const JointVector& q) const override {
    ++calls;
    ConfigCheck c;
    if (q[0] >= lo_ && q[0] <= hi_) c.status = ConfigStatus::kCollision;
    return c;
  }
  bool witness_changed(const ConfigCheck&) const override { return false; }
  mutable int calls = 0;

 private:
  double lo_, hi_;
};

TEST(PathSteps, EveryStepIsAtMostTheGivenSizeAndEndsAreIncluded) {
  const std::vector<JointVector> path = {{0, 0, 0, 0, 0, 0}, {0.1, -0.05, 0, 0, 0, 0}, {0.1, 0.2, 0, 0, 0, 0}};
  const double step = deg_to_rad(1.0);
  std::vector<JointVector> seen;
  EXPECT_TRUE(for_each_path_step(path, step, [&](const JointVector& q) {
    seen.push_back(q);
    return true;
  }));
  // ceil(0.1 / step) + ceil(0.25 / step) steps, the first configuration excluded.
  EXPECT_EQ(seen.size(), static_cast<std::size_t>(std::ceil(0.1 / step) + std::ceil(0.25 / step)));
  JointVector previous = path.front();
  for (const JointVector& q : seen) {
    for (int j = 0; j < 6; ++j) EXPECT_LE(std::abs(q[j] - previous[j]), step + 1e-15);
    previous = q;
  }
  EXPECT_EQ(seen.back(), path.back());
  // It stops when told to.
  int count = 0;
  EXPECT_FALSE(for_each_path_step(path, step, [&](const JointVector&) { return ++count < 3; }));
  EXPECT_EQ(count, 3);
}

TEST(PathSteps, PathIsFreeFindsAThinObstacleBetweenWaypoints) {
  // Two waypoints 0.2 rad apart on joint 0 and an obstacle 1 degree wide between them: the
  // waypoints are free, a 1-degree step still lands in it.
  const SlabOracle oracle(0.1, 0.1 + deg_to_rad(1.0));
  const std::vector<JointVector> path = {{0, 0, 0, 0, 0, 0}, {0.2, 0, 0, 0, 0, 0}};
  EXPECT_EQ(oracle.check(path[0]).status, ConfigStatus::kFree);
  EXPECT_EQ(oracle.check(path[1]).status, ConfigStatus::kFree);
  EXPECT_FALSE(path_is_free(path, oracle, deg_to_rad(1.0)));
  const SlabOracle elsewhere(0.5, 0.6);
  EXPECT_TRUE(path_is_free(path, elsewhere, deg_to_rad(1.0)));
  EXPECT_TRUE(path_is_free({}, elsewhere, deg_to_rad(1.0)));
}

TEST(PathFromRobot, StartsAtTheReportedConfigurationWithoutRepeats) {
  const JointVector reported = {0.001, 0, 0, 0, 0, 0};
  const std::vector<JointVector> nodes = {{0, 0, 0, 0, 0, 0}, {0.5, 0, 0, 0, 0, 0}};
  const auto path = path_from_robot(reported, nodes);
  ASSERT_EQ(path.size(), 3u);
  EXPECT_EQ(path[0], reported);
  EXPECT_EQ(path_from_robot(nodes[0], nodes).size(), 2u);
}

}  // namespace
}  // namespace insitu
