#include "stages/explore.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "kernels/ur_kinematics.h"
#include "stages/path_search.h"

namespace insitu {

ExploreStage::ExploreStage(const RobotConfig& robot, const ScannerConfig& scanner,
                           ExploreConfig config, Parallelism parallelism)
    : robot_(robot), X_FS_(scanner.X_FS), config_(config), parallelism_(parallelism) {
  gain_config_.fov_rad = scanner.fov_rad;
  gain_config_.min_range_m = scanner.min_range_m;
  gain_config_.max_range_m = scanner.max_range_m;
  gain_config_.prior_occupancy = config_.prior_occupancy;
}

void ExploreStage::run(BufferStore& buffers) {
  const Plan& plan = buffers.get(buffer::kPlan);
  const auto& configs = buffers.get(buffer::kViewConfigs).configs;
  const auto& roadmap = buffers.get(buffer::kRoadmap);
  const auto& map = buffers.get(buffer::kMap);
  const auto& robot = buffers.get(buffer::kRobotState);
  Plan& out = buffers.get(buffer::kExploration);
  out = Plan{};
  // What the last exploration view should have seen and did not.
  if (misses_.size() != map.size()) misses_.assign(map.size(), 0);
  for (std::uint32_t v : expected_)
    if (map.states()[v] == VoxelGrid::kUnknown && misses_[v] < 255) ++misses_[v];
  expected_.clear();
  if (plan.kind == PlanKind::kModeling) {
    out.detail = "a modeling view is reachable";
    return;
  }
  if (roadmap.robot_node < 0) {
    out.detail = plan.detail;
    return;
  }
  // Q_um, and the unknown configurations of the roadmap's L_u nearest the free view
  // configurations it could not connect: the C-space MER of Yu & Gupta (2004) aimed at the
  // connectivity the modeling views need, not only at the view configurations themselves.
  // With neither, nothing the modeling views need can be learnt: no further progress.
  targets_q_.clear();
  for (int i : plan.unknown_configs) targets_q_.push_back(configs[static_cast<std::size_t>(i)].q_rad);
  std::string about = std::to_string(targets_q_.size()) + " unknown view configurations";
  const SbicPrm& prm = *roadmap.prm;
  const std::size_t lu = prm.num_unknown_samples();
  if (!plan.unconnected_configs.empty() && lu > 0) {
    std::vector<std::pair<double, std::size_t>> by_distance(lu);
    std::vector<std::uint8_t> chosen(lu, 0);
    const std::size_t goals = std::min<std::size_t>(plan.unconnected_configs.size(), 16);
    for (std::size_t g = 0; g < goals; ++g) {
      const JointVector& goal = configs[static_cast<std::size_t>(plan.unconnected_configs[g])].q_rad;
      for (std::size_t i = 0; i < lu; ++i) {
        double d2 = 0;
        for (int j = 0; j < 6; ++j) d2 += std::pow(prm.unknown_sample(i)[j] - goal[j], 2);
        by_distance[i] = {d2, i};
      }
      const std::size_t k = std::min<std::size_t>(lu, config_.samples_per_goal);
      std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(k),
                        by_distance.end());
      for (std::size_t r = 0; r < k; ++r) chosen[by_distance[r].second] = 1;
    }
    std::size_t added = 0;
    for (std::size_t i = 0; i < lu; ++i) {
      if (!chosen[i]) continue;
      targets_q_.push_back(prm.unknown_sample(i));
      ++added;
    }
    about += " and " + std::to_string(added) + " unknown roadmap samples near " +
             std::to_string(goals) + " unconnected free ones";
  }
  if (targets_q_.empty()) {
    out.detail = "no unknown configuration left to explore for; " + plan.detail;
    return;
  }

  // The unknown voxels their bodies meet, each weighted by how many configurations meet it.
  voxels_.clear();
  std::array<Capsule, kNumArmCapsules> capsules;
  for (const JointVector& q : targets_q_) {
    arm_capsules(robot_, X_FS_, q, capsules.data());
    const std::size_t n = met_voxels(map, capsules.data(), config_.margin_m, VoxelGrid::kUnknown,
                                     met_.size(), met_.data());
    if (n > met_.size()) {
      met_.resize(n);
      met_voxels(map, capsules.data(), config_.margin_m, VoxelGrid::kUnknown, met_.size(),
                 met_.data());
    }
    voxels_.insert(voxels_.end(), met_.begin(), met_.begin() + static_cast<std::ptrdiff_t>(n));
  }
  std::sort(voxels_.begin(), voxels_.end());
  weights_.clear();
  std::size_t unique = 0;
  for (std::size_t i = 0; i < voxels_.size();) {
    std::size_t j = i;
    while (j < voxels_.size() && voxels_[j] == voxels_[i]) ++j;
    voxels_[unique++] = voxels_[i];
    weights_.push_back(static_cast<float>(static_cast<double>(j - i) *
                                          std::pow(config_.miss_discount, misses_[voxels_[i]])));
    i = j;
  }
  voxels_.resize(unique);

  // Candidates: the nodes the robot can reach, but not where it stands.
  nodes_ = roadmap.prm->component(roadmap.robot_node);
  nodes_.erase(std::remove(nodes_.begin(), nodes_.end(), roadmap.robot_node), nodes_.end());
  poses_.resize(nodes_.size());
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    poses_[i] = robot_.X_WB * forward_kinematics(robot_, roadmap.prm->node(nodes_[i])) * X_FS_;
  gains_.assign(nodes_.size(), 0.0);
  if (!nodes_.empty() && !voxels_.empty())
    gain_.compute(map, voxels_.size(), voxels_.data(), weights_.data(), poses_.size(),
                  poses_.data(), gain_config_, parallelism_, gains_.data());

  // Best first (ties: the smaller node id, as nodes_ is ascending); the first whose path is
  // still free in the current map.
  std::vector<std::size_t> order(nodes_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return gains_[a] > gains_[b]; });
  const double step_rad = roadmap.prm->config().max_step_rad;
  int stale_paths = 0;
  for (std::size_t rank = 0; rank < order.size(); ++rank) {
    const std::size_t k = order[rank];
    if (!(gains_[k] > config_.min_gain)) break;
    const PathResult found = roadmap.prm->shortest_path(roadmap.robot_node, nodes_[k]);
    if (!found) continue;
    std::vector<JointVector> path = path_from_robot(robot.q_rad, found.waypoints_rad);
    if (!path_is_free(std::vector<JointVector>(path.begin() + 1, path.end()), *roadmap.oracle,
                      step_rad)) {
      // An edge the map no longer calls free (a voxel seen free, later occupied).
      if (++stale_paths >= config_.max_stale_paths) break;
      continue;
    }
    // Remember which listed voxels this view should observe.
    for (std::size_t v = 0; v < voxels_.size(); ++v) {
      const float one = 1.0f;
      double p_see = 0;
      exploration_gain(map, 1, &voxels_[v], &one, 1, &poses_[k], gain_config_, Parallelism{1},
                       &p_see);
      if (p_see >= 0.5) expected_.push_back(voxels_[v]);
    }
    out.kind = PlanKind::kExploration;
    out.path_rad = std::move(path);
    out.length_rad = found.length_rad;
    out.goal_node = nodes_[k];
    out.goal_rad = roadmap.prm->node(nodes_[k]);
    out.gain = gains_[k];
    out.unknown_configs = plan.unknown_configs;
    char text[200];
    std::snprintf(text, sizeof text,
                  "exploration view at roadmap node %d, ranked %zu of the %zu nodes the arm can "
                  "reach (expected gain %.1f over %zu unknown voxels of ",
                  nodes_[k], rank + 1, nodes_.size(), gains_[k], voxels_.size());
    out.detail = text + about + "), as " + plan.detail;
    return;
  }
  const double best = order.empty() ? 0.0 : gains_[order.front()];
  char text[200];
  std::snprintf(text, sizeof text,
                "no reachable exploration view gains more than %.1f (best %.2f over %zu nodes, "
                "%zu unknown voxels of ",
                config_.min_gain, best, nodes_.size(), voxels_.size());
  out.detail = std::string(text) + about + ")" +
               (stale_paths > 0 ? "; " + std::to_string(stale_paths) +
                                      " paths to better nodes cross space the map now calls "
                                      "occupied or unknown"
                                : std::string()) +
               "; " + plan.detail;
}

}  // namespace insitu
