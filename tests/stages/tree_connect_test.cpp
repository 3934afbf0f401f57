// The tree search of stages/tree_connect.h and SbicPrm::add_path() against a
// joint-space box world whose free paths are known by construction: a wall
// across joint 0 with one gap, checked by an independent straight-line walk at
// 1-degree steps.

#include "stages/tree_connect.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stages/sbic_prm.h"

namespace insitu {
namespace {

constexpr double kStep = M_PI / 180.0;

/// The wall: |q0| <= 0.2 is blocked except where q1 is in the gap [gap_lo,
/// gap_hi]. Inside the wall, a configuration is kCollision where solid, and in
/// the "fog" part (q1 in [fog_lo, fog_hi], disjoint from the gap) kUnknown.
class WallOracle : public ConfigOracle {
public:
  WallOracle(double gap_lo, double gap_hi, double fog_lo, double fog_hi)
      : gap_lo_(gap_lo), gap_hi_(gap_hi), fog_lo_(fog_lo), fog_hi_(fog_hi) {}
  ConfigCheck check(const JointVector &q) const override {
    if (std::abs(q[0]) > 0.2)
      return {};
    if (q[1] >= gap_lo_ && q[1] <= gap_hi_)
      return {};
    if (q[1] >= fog_lo_ && q[1] <= fog_hi_)
      return {ConfigStatus::kUnknown, 0};
    return {ConfigStatus::kCollision, 1};
  }
  bool witness_changed(const ConfigCheck &) const override { return false; }

private:
  double gap_lo_, gap_hi_, fog_lo_, fog_hi_;
};

std::array<JointLimit, 6> box(double half) {
  std::array<JointLimit, 6> b;
  for (JointLimit &l : b)
    l = {-half, half};
  return b;
}

/// Every configuration along the path at 1-degree steps has one of the allowed
/// statuses.
bool path_has_only(const std::vector<JointVector> &path,
                   const ConfigOracle &oracle, bool unknown_allowed) {
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    double longest = 0;
    for (int j = 0; j < 6; ++j)
      longest = std::max(longest, std::abs(path[i + 1][j] - path[i][j]));
    const int n = std::max(1, static_cast<int>(std::ceil(longest / kStep)));
    for (int s = 0; s <= n; ++s) {
      JointVector q;
      for (int j = 0; j < 6; ++j)
        q[j] = path[i][j] + (path[i + 1][j] - path[i][j]) * s / n;
      const ConfigStatus status = oracle.check(q).status;
      if (status == ConfigStatus::kCollision)
        return false;
      if (status == ConfigStatus::kUnknown && !unknown_allowed)
        return false;
    }
  }
  return true;
}

const JointVector kLeft = {-1.0, -1.0, 0.2, 0.0, 0.0, 0.0};
const JointVector kRight = {1.0, -1.0, -0.2, 0.0, 0.0, 0.0};

TEST(TreeConnect, FindsThePathThroughTheGapAndOnlyFreeConfigurations) {
  const WallOracle oracle(0.6, 0.9, 2.0, 2.5);
  TreeConnectConfig config;
  config.max_samples = 2000;
  const std::vector<JointVector> path =
      tree_connect(kLeft, kRight, box(1.5), oracle, kStep, config);
  ASSERT_FALSE(path.empty());
  EXPECT_EQ(path.front(), kLeft);
  EXPECT_EQ(path.back(), kRight);
  EXPECT_TRUE(path_has_only(path, oracle, false));
  // The straight motion crosses the solid wall, so the path turned through the
  // gap.
  EXPECT_GT(path.size(), 2u);
  // The same seed gives the same path; another seed may give another, as free.
  EXPECT_EQ(path, tree_connect(kLeft, kRight, box(1.5), oracle, kStep, config));
  config.seed = 7;
  const std::vector<JointVector> other =
      tree_connect(kLeft, kRight, box(1.5), oracle, kStep, config);
  ASSERT_FALSE(other.empty());
  EXPECT_TRUE(path_has_only(other, oracle, false));
}

TEST(TreeConnect, ADirectMotionIsReturnedAsItIs) {
  const WallOracle oracle(0.6, 0.9, 2.0, 2.5);
  const JointVector a = {0.5, 0.0, 0.0, 0.0, 0.0, 0.0};
  const JointVector b = {1.2, 0.4, 0.3, 0.0, 0.0, 0.0};
  const std::vector<JointVector> path =
      tree_connect(a, b, box(1.5), oracle, kStep, {});
  ASSERT_EQ(path.size(), 2u);
  EXPECT_EQ(path.front(), a);
  EXPECT_EQ(path.back(), b);
}

TEST(TreeConnect, NoGapNoPathAndUnknownOnlyWhenOptimistic) {
  // The only opening is fog: no free path, but an optimistic one through the
  // fog.
  const WallOracle oracle(5.0, 5.1, 0.6, 0.9);
  TreeConnectConfig config;
  config.max_samples = 2000;
  EXPECT_TRUE(
      tree_connect(kLeft, kRight, box(1.5), oracle, kStep, config).empty());
  config.through_unknown = true;
  const std::vector<JointVector> path =
      tree_connect(kLeft, kRight, box(1.5), oracle, kStep, config);
  ASSERT_FALSE(path.empty());
  EXPECT_TRUE(path_has_only(path, oracle, true));
  EXPECT_FALSE(path_has_only(path, oracle, false)); // it does cross the fog
  // An end that is not free gives nothing.
  JointVector inside = kLeft;
  inside[0] = 0.0;
  inside[1] = -1.0;
  EXPECT_TRUE(
      tree_connect(inside, kRight, box(1.5), oracle, kStep, config).empty());
}

TEST(SbicPrmAddPath, JoinsTwoComponentsAlongTheGivenPath) {
  const WallOracle oracle(0.6, 0.9, 2.0, 2.5);
  RobotConfig robot;
  for (JointLimit &l : robot.joint_limits)
    l = {-1.5, 1.5};
  SbicPrmConfig prm_config;
  prm_config.num_samples = 40;
  SbicPrm prm(robot, prm_config);
  prm.build(oracle, Parallelism{1});
  const int a = prm.add_node(kLeft, oracle);
  const int b = prm.add_node(kRight, oracle);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  TreeConnectConfig config;
  config.max_samples = 2000;
  const std::vector<JointVector> path =
      tree_connect(kLeft, kRight, robot.joint_limits, oracle,
                   prm.config().max_step_rad, config);
  ASSERT_FALSE(path.empty());
  const std::vector<int> ids = prm.add_path(path, oracle);
  ASSERT_FALSE(ids.empty());
  EXPECT_EQ(ids.front(), a);
  EXPECT_EQ(ids.back(), b);
  const PathResult found = prm.shortest_path(a, b);
  ASSERT_TRUE(found);
  EXPECT_TRUE(path_has_only(found.waypoints_rad, oracle, false));
  // A path through collision joins nothing.
  const JointVector solid = {0.0, -1.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_TRUE(prm.add_path({kLeft, solid, kRight}, oracle).empty());
  // Nor does one whose straight segment crosses the wall although both ends are
  // free.
  const JointVector far_left = {-1.2, 0.0, 0.0, 0.0, 0.0, 0.0};
  const JointVector far_right = {1.2, 0.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_TRUE(prm.add_path({far_left, far_right}, oracle).empty());
}

} // namespace
} // namespace insitu
