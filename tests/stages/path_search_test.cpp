// The path helpers of the planners: steps of at most the given size on every joint, checked by
// an oracle.

#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "schemas/robot_config.h"
#include "stages/buffer_keys.h"
#include "stages/path_search.h"
#include "stages/sbic_prm.h"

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

// Two reachable views in free space: A with 100 votes 3 rad away on the base joint, B with 60
// votes 0.3 rad away. The paper's order takes A (more votes). The travel order weighs votes per
// second of robot time: at the UR5e's limits at speed scale 0.5 (pi/2 rad/s, 1.25 rad/s^2) and
// a 1 s scan, B's direct move takes 2 sqrt(0.3 / 1.25) = 0.98 s (60 / 1.98 = 30 a second) and
// A's at least 3 / (pi/2) + (pi/2) / 1.25 = 3.17 s (100 / 4.17 = 24 a second): it takes B.
TEST(PathSearchStage, TheTravelOrderWeighsVotesByRobotTime) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur5e", &robot));
  const SlabOracle free_everywhere(100, 101);
  SbicPrmConfig prm_config;
  prm_config.num_samples = 1;  // the nodes below connect directly (free everywhere)
  auto prm = std::make_shared<SbicPrm>(robot, prm_config);
  prm->build(free_everywhere, Parallelism{1});
  const JointVector home = {0.5, -1.4, 1.6, -1.8, -1.6, 0.0};
  JointVector far = home, near = home;
  far[0] += 3.0;
  near[0] += 0.3;

  BufferStore buffers;
  ViewCandidates& views = buffers.emplace(buffer::kViews);
  views.views.resize(2);
  views.views[0].votes = 100;
  views.views[1].votes = 60;
  views.targets = 200;
  ViewConfigSet& configs = buffers.emplace(buffer::kViewConfigs);
  configs.configs.resize(2);
  configs.configs[0].view = 0;
  configs.configs[0].q_rad = far;
  configs.configs[1].view = 1;
  configs.configs[1].q_rad = near;
  configs.views_examined = 2;
  Roadmap& roadmap = buffers.emplace(buffer::kRoadmap);
  roadmap.prm = prm;
  roadmap.oracle = &free_everywhere;
  roadmap.robot_node = prm->add_node(home, free_everywhere);
  roadmap.view_config_nodes = {prm->add_node(far, free_everywhere),
                               prm->add_node(near, free_everywhere)};
  ASSERT_TRUE(prm->shortest_path(roadmap.robot_node, roadmap.view_config_nodes[0]));
  ASSERT_TRUE(prm->shortest_path(roadmap.robot_node, roadmap.view_config_nodes[1]));
  buffers.emplace(buffer::kRobotState).q_rad = home;
  buffers.emplace(buffer::kPlan);

  PathSearchConfig config;
  config.limits = robot.scaled_rate_limits();
  config.scan_time_s = 1.0;
  config.order = ViewOrder::kPaper;
  PathSearchStage(config).run(buffers);
  EXPECT_EQ(buffers.get(buffer::kPlan).view, 0);
  config.order = ViewOrder::kTravel;
  PathSearchStage(config).run(buffers);
  const Plan& plan = buffers.get(buffer::kPlan);
  EXPECT_EQ(plan.view, 1);
  EXPECT_EQ(plan.kind, PlanKind::kModeling);
  EXPECT_NE(plan.detail.find("the best of 2 reachable"), std::string::npos) << plan.detail;
  // With B's votes below A's rate (under 24 a second), A wins again.
  buffers.get(buffer::kViews).views[1].votes = 40;
  PathSearchStage(config).run(buffers);
  EXPECT_EQ(buffers.get(buffer::kPlan).view, 0);
}

}  // namespace
}  // namespace insitu
