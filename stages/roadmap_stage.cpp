#include "stages/roadmap_stage.h"

#include <algorithm>
#include <random>

#include "schemas/voxel_grid.h"

namespace insitu {

bool MapOracle::witness_changed(const ConfigCheck& check) const {
  if (check.witness == ConfigCheck::kOutsideGrid) return false;  // outside stays unknown
  if (check.witness < 0) return true;
  const std::uint8_t now = checker_.map().states()[static_cast<std::size_t>(check.witness)];
  const std::uint8_t then =
      check.status == ConfigStatus::kCollision ? VoxelGrid::kOccupied : VoxelGrid::kUnknown;
  return now != then;
}

RoadmapStage::RoadmapStage(const RobotConfig& robot, const Pose& X_FS, RoadmapStageConfig config,
                           Parallelism parallelism)
    : robot_(robot), X_FS_(X_FS), config_(config), parallelism_(parallelism) {}

RoadmapStage::~RoadmapStage() = default;

std::vector<JointVector> RoadmapStage::local_samples(const JointVector& centre_rad) const {
  std::mt19937_64 rng(config_.prm.seed ^ 0x6c6f63616cULL);  // "local": a stream of its own
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<JointVector> samples(static_cast<std::size_t>(std::max(0, config_.local_samples)));
  for (JointVector& q : samples)
    for (int j = 0; j < 6; ++j) q[j] = centre_rad[j] + unit(rng) * config_.local_box_rad[j];
  return samples;
}

void RoadmapStage::run(BufferStore& buffers) {
  const auto& map = buffers.get<VoxelGrid>("map");
  const auto& robot_state = buffers.get<RobotState>("robot_state");
  const auto& view_configs = buffers.get<ViewConfigSet>("view_configs");
  auto& roadmap = buffers.get<Roadmap>("roadmap");

  if (!checker_ || checked_map_ != &map) {
    checker_ = std::make_unique<ArmMapChecker>(map, config_.check, parallelism_);
    oracle_ = std::make_unique<MapOracle>(*checker_, robot_, X_FS_);
    checked_map_ = &map;
  } else {
    checker_->refresh(parallelism_);
  }
  if (!roadmap.built) {
    roadmap.prm = std::make_shared<SbicPrm>(robot_, config_.prm);
    roadmap.last = roadmap.prm->build(*oracle_, parallelism_);
    roadmap.last += roadmap.prm->add_samples(local_samples(robot_state.q_rad), *oracle_,
                                             parallelism_);
    roadmap.built = true;
  } else {
    roadmap.last = roadmap.prm->update(*oracle_, parallelism_);
  }
  SbicPrm& prm = *roadmap.prm;
  roadmap.oracle = oracle_.get();

  // The robot stands on the node it last moved to; otherwise (the start, a failed motion) its
  // reported configuration joins the roadmap if the map calls it free.
  roadmap.robot_node = robot_state.node;
  RoadmapStats added_stats;
  if (roadmap.robot_node < 0 || roadmap.robot_node >= prm.num_nodes()) {
    roadmap.robot_node = prm.add_node(robot_state.q_rad, *oracle_, parallelism_, &added_stats);
    roadmap.last += added_stats;
  }

  roadmap.view_config_nodes.assign(view_configs.configs.size(), -1);
  std::size_t added = 0;
  for (std::size_t i = 0; i < view_configs.configs.size() && added < config_.max_goal_nodes; ++i) {
    const ViewConfig& c = view_configs.configs[i];
    if (c.check.status != ConfigStatus::kFree) continue;
    roadmap.view_config_nodes[i] = prm.add_node(c.q_rad, *oracle_, parallelism_, &added_stats);
    roadmap.last += added_stats;
    ++added;
  }

  // Bridge samples toward the free view configurations the robot cannot reach yet.
  if (roadmap.robot_node >= 0 && config_.bridge_goals > 0) {
    const std::vector<int> reachable = prm.component(roadmap.robot_node);
    std::vector<JointVector> bridges;
    std::mt19937_64 rng(config_.prm.seed ^ (0x627269646765ULL + static_cast<std::uint64_t>(runs_)));
    std::normal_distribution<double> noise(0.0, config_.bridge_sigma_rad);
    std::uniform_real_distribution<double> along(0.0, 1.0);
    int goals = 0;
    const JointVector& from = prm.node(roadmap.robot_node);
    for (std::size_t i = 0; i < view_configs.configs.size() && goals < config_.bridge_goals; ++i) {
      const int node = roadmap.view_config_nodes[i];
      if (node < 0 || std::binary_search(reachable.begin(), reachable.end(), node)) continue;
      ++goals;
      const JointVector& to = prm.node(node);
      for (int b = 0; b < config_.bridge_samples; ++b) {
        const double t = along(rng);
        JointVector q;
        for (int j = 0; j < 6; ++j) q[j] = from[j] + t * (to[j] - from[j]) + noise(rng);
        bridges.push_back(q);
      }
    }
    if (!bridges.empty()) roadmap.last += prm.add_samples(bridges, *oracle_, parallelism_);
  }
  ++runs_;
}

}  // namespace insitu
