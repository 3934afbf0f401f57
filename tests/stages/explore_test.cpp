// ExploreStage (stages/explore.h) on a map free but for the body of one unknown view
// configuration, against the brute-force exploration gain (exploration_gain_reference(),
// kernels/exploration_gain.h) of every reachable roadmap node: the paper's mode takes the node
// of the highest gain; the aimed mode's bans take the next best after each view that realised
// nothing, end exploration after max_unpaid_scans of them, and measure what a view realised.

#include "stages/explore.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "kernels/exploration_gain.h"
#include "kernels/ur_kinematics.h"
#include "kernels/wrist_aim.h"
#include "schemas/robot_config.h"
#include "schemas/scanner_config.h"
#include "schemas/voxel_grid.h"
#include "stages/buffer_keys.h"
#include "stages/sbic_prm.h"

namespace insitu {
namespace {

class FreeOracle final : public ConfigOracle {
 public:
  ConfigCheck check(const JointVector&) const override { return ConfigCheck{}; }
  bool witness_changed(const ConfigCheck&) const override { return false; }
};

// The world of the tests: a UR5e, a 5 cm map all free but for the voxels the body of the
// unknown view configuration Q meets (with the stage's margin), and a roadmap of the robot's
// node and of views from around it with the wrist turned to look at Q's body.
class ExploreStageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(robot_preset("ur5e", &robot_));
    scanner_.X_FS = Pose(Eigen::Translation3d(0.0, 0.0, 0.05));
    map_ = VoxelGrid({Eigen::Vector3d(-1.2, -1.2, -0.3), Eigen::Vector3d(1.2, 1.2, 1.5)}, 0.05);
    std::fill(map_.mutable_states().begin(), map_.mutable_states().end(), VoxelGrid::kFree);
    const JointVector q_unknown = {0.0, -1.2, 1.4, -1.8, -1.57, 0.0};
    std::array<Capsule, kNumArmCapsules> capsules;
    arm_capsules(robot_, scanner_.X_FS, q_unknown, capsules.data());
    const double margin = ExploreConfig{}.margin_m;
    std::vector<std::uint32_t> met(100000);
    met.resize(met_voxels(map_, capsules.data(), margin, VoxelGrid::kFree, met.size(), met.data()));
    ASSERT_GT(met.size(), 50u);
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (std::uint32_t v : met) {
      map_.mutable_states()[v] = VoxelGrid::kUnknown;
      centre += map_.center_W(map_.voxel_of_index(v));
    }
    centre /= static_cast<double>(met.size());
    unknown_ = met;

    SbicPrmConfig prm_config;
    prm_config.num_samples = 1;
    prm_config.k_neighbors = 20;
    prm_ = std::make_shared<SbicPrm>(robot_, prm_config);
    prm_->build(oracle_, Parallelism{1});
    home_ = {0.5, -1.4, 1.6, -1.8, -1.6, 0.0};
    robot_node_ = prm_->add_node(home_, oracle_);
    ASSERT_GE(robot_node_, 0);
    // Views around the base, each looking at Q's body: far enough apart that no two are within
    // the repeat rule's 5 cm and 15 degrees, or the bans' 0.05 rad.
    for (double j1 : {1.0, 1.6, 2.2, 2.8, -1.0, -1.6, -2.2, -2.8})
      for (double j2 : {-1.0, -1.8}) {
        JointVector q = {j1, j2, 1.5, -1.8, -1.6, 0.0};
        if (!aim_wrist(robot_, scanner_.X_FS, centre, &q)) continue;
        const int node = prm_->add_node(q, oracle_);
        if (node >= 0) views_.push_back(node);
      }
    ASSERT_GE(views_.size(), 6u);
  }

  // The buffers ExploreStage reads, for the map as it is now.
  BufferStore buffers() const {
    BufferStore b;
    Plan& plan = b.emplace(buffer::kPlan);
    plan.unknown_configs = {0};
    plan.detail = "no modeling view is reachable";
    ViewConfigSet& configs = b.emplace(buffer::kViewConfigs);
    configs.configs.resize(1);
    configs.configs[0].q_rad = {0.0, -1.2, 1.4, -1.8, -1.57, 0.0};
    configs.views_examined = 1;
    Roadmap& roadmap = b.emplace(buffer::kRoadmap);
    roadmap.prm = prm_;
    roadmap.oracle = &oracle_;
    roadmap.robot_node = robot_node_;
    roadmap.built = true;
    b.emplace(buffer::kMap) = map_;
    RobotState& robot = b.emplace(buffer::kRobotState);
    robot.q_rad = home_;
    robot.node = robot_node_;
    b.emplace(buffer::kExploration);
    return b;
  }

  // The brute-force gain of every node the robot can reach (but its own), each unknown voxel
  // weighted `weight`, in ascending node order.
  std::vector<std::pair<int, double>> reference_gains(const ExploreConfig& config,
                                                      float weight) const {
    std::vector<std::pair<int, double>> out;
    const std::vector<float> weights(unknown_.size(), weight);
    const auto gain_config = ExplorationGainConfig::for_scanner(scanner_, config.prior_occupancy);
    for (int node : prm_->component(robot_node_)) {
      if (node == robot_node_) continue;
      const Pose X_WS = robot_.X_WB * forward_kinematics(robot_, prm_->node(node)) * scanner_.X_FS;
      double gain = 0;
      exploration_gain_reference(map_, unknown_.size(), unknown_.data(), weights.data(), 1, &X_WS,
                                 gain_config, &gain);
      out.emplace_back(node, gain);
    }
    return out;
  }

  RobotConfig robot_;
  ScannerConfig scanner_;
  VoxelGrid map_;
  std::vector<std::uint32_t> unknown_;
  FreeOracle oracle_;
  std::shared_ptr<SbicPrm> prm_;
  JointVector home_{};
  int robot_node_ = -1;
  std::vector<int> views_;
};

TEST_F(ExploreStageTest, ThePapersModeTakesTheNodeOfTheHighestGain) {
  const ExploreConfig config = paper_exploration(ExploreConfig{});
  // The paper's weights: each unknown voxel counts once for the one configuration it blocks.
  const auto gains = reference_gains(config, 1.0f);
  ASSERT_GE(gains.size(), views_.size());
  const auto best = std::max_element(gains.begin(), gains.end(), [](const auto& a, const auto& b) {
    return a.second < b.second;  // the first of equal gains, as the stage's ties
  });
  ASSERT_GT(best->second, config.min_gain);

  BufferStore b = buffers();
  ExploreStage(robot_, scanner_, config, Parallelism{2}).run(b);
  const Plan& plan = b.get(buffer::kExploration);
  ASSERT_EQ(plan.kind, PlanKind::kExploration) << plan.detail;
  EXPECT_EQ(plan.goal_node, best->first);
  EXPECT_NEAR(plan.gain, best->second, 1e-6 * best->second);
  ASSERT_GE(plan.path_rad.size(), 2u);
  EXPECT_EQ(plan.path_rad.front(), home_);
  EXPECT_EQ(plan.path_rad.back(), prm_->node(best->first));
  EXPECT_EQ(plan.unknown_configs, std::vector<int>{0});
  EXPECT_FALSE(plan.last_realised_gain) << "nothing was explored before";
}

TEST_F(ExploreStageTest, ViewsThatRealiseNothingAreBannedUntilExplorationStops) {
  ExploreConfig config;
  config.aim_clusters = 0;     // the roadmap's nodes alone, so the reference covers them all
  config.miss_discount = 1.0;  // the gains stay those of the unchanged map
  config.repeat_distance_m = -1.0;  // the bans alone keep a view from being taken again
  // Focused weights: the one configuration counts 1, spread over its unknown voxels.
  auto gains = reference_gains(config, 1.0f / static_cast<float>(unknown_.size()));
  std::stable_sort(gains.begin(), gains.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  ASSERT_GT(gains[static_cast<std::size_t>(config.max_unpaid_scans)].second,
            config.min_focused_gain);

  // The map never changes: no scan realises anything, so each view is banned after its scan and
  // the next best is taken, until max_unpaid_scans views in a row did not pay.
  BufferStore b = buffers();
  ExploreStage stage(robot_, scanner_, config, Parallelism{2});
  for (int run = 0; run <= config.max_unpaid_scans; ++run) {
    SCOPED_TRACE("run " + std::to_string(run));
    stage.run(b);
    const Plan& plan = b.get(buffer::kExploration);
    if (run > 0) {
      ASSERT_TRUE(plan.last_realised_gain);
      EXPECT_EQ(*plan.last_realised_gain, 0.0);
    }
    if (run == config.max_unpaid_scans) {
      EXPECT_EQ(plan.kind, PlanKind::kNone);
      EXPECT_EQ(plan.detail.rfind("exploration stopped paying", 0), 0u) << plan.detail;
      break;
    }
    ASSERT_EQ(plan.kind, PlanKind::kExploration) << plan.detail;
    EXPECT_EQ(plan.goal_node, gains[static_cast<std::size_t>(run)].first);
    EXPECT_NEAR(plan.gain, gains[static_cast<std::size_t>(run)].second, 1e-6);
  }
}

TEST_F(ExploreStageTest, AScanThatSawEverythingRealisedAllItsWeight) {
  ExploreConfig config;
  config.aim_clusters = 0;
  ExploreStage stage(robot_, scanner_, config, Parallelism{1});
  BufferStore b = buffers();
  stage.run(b);
  ASSERT_EQ(b.get(buffer::kExploration).kind, PlanKind::kExploration);
  const double expected = b.get(buffer::kExploration).gain;
  // The scan observed every voxel of Q's body: all the configuration's weight, 1, is realised,
  // more than it was expected to see; nothing unknown is left to explore for.
  for (std::uint32_t v : unknown_) b.get(buffer::kMap).mutable_states()[v] = VoxelGrid::kFree;
  stage.run(b);
  const Plan& plan = b.get(buffer::kExploration);
  ASSERT_TRUE(plan.last_realised_gain);
  EXPECT_NEAR(*plan.last_realised_gain, 1.0, 1e-5);
  EXPECT_GT(*plan.last_realised_gain, expected);
  EXPECT_EQ(plan.kind, PlanKind::kNone);
  EXPECT_NE(plan.detail.find("no reachable exploration view gains more than"), std::string::npos)
      << plan.detail;
}

}  // namespace
}  // namespace insitu
