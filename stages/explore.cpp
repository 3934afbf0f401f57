#include "stages/explore.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "kernels/ur_kinematics.h"
#include "kernels/wrist_aim.h"
#include "stages/path_search.h"
#include "stages/tree_connect.h"

namespace insitu {

ExploreConfig paper_exploration(ExploreConfig config) {
  config.aim_clusters = 0;
  config.focused = false;
  config.min_realised_fraction = 0.0;
  config.max_unpaid_scans = 0;
  config.repeat_distance_m = -1.0;
  return config;
}

ExploreStage::ExploreStage(const RobotConfig& robot, const ScannerConfig& scanner,
                           ExploreConfig config, Parallelism parallelism)
    : robot_(robot),
      X_FS_(scanner.X_FS),
      config_(config),
      gain_config_(ExplorationGainConfig::for_scanner(scanner, config.prior_occupancy)),
      parallelism_(parallelism) {}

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
  // What the last exploration scan realised of its expected gain.
  if (!last_voxels_.empty()) {
    double realised = 0.0;
    for (std::size_t i = 0; i < last_voxels_.size(); ++i)
      if (map.states()[last_voxels_[i]] != VoxelGrid::kUnknown) realised += last_weights_[i];
    out.last_realised_gain = realised;
    if (realised < config_.min_realised_fraction * last_expected_) {
      banned_.push_back(last_goal_);
      ++unpaid_;
    } else {
      unpaid_ = 0;
    }
    last_voxels_.clear();
    last_weights_.clear();
  }
  if (plan.kind == PlanKind::kModeling) {
    out.detail = "a modeling view is reachable";
    unpaid_ = 0;  // the targets, and so what exploration is for, change with the scan
    return;
  }
  if (config_.max_unpaid_scans > 0 && unpaid_ >= config_.max_unpaid_scans) {
    char text[160];
    std::snprintf(text, sizeof text,
                  "exploration stopped paying: each of the last %d exploration scans observed "
                  "less than %.0f%% of what it was expected to; ",
                  unpaid_, 100.0 * config_.min_realised_fraction);
    out.detail = text + plan.detail;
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
  target_group_.clear();
  group_weight_.clear();
  const auto add_target = [&](const JointVector& q, bool new_group, double weight) {
    if (new_group || group_weight_.empty()) group_weight_.push_back(weight);
    targets_q_.push_back(q);
    target_group_.push_back(static_cast<int>(group_weight_.size()) - 1);
  };
  for (int i : plan.unknown_configs)
    add_target(configs[static_cast<std::size_t>(i)].q_rad, true, 1.0);
  std::string about = std::to_string(targets_q_.size()) + " unknown view configurations";
  const SbicPrm& prm = *roadmap.prm;
  const std::size_t lu = prm.num_unknown_samples();
  if (!plan.unconnected_configs.empty() && lu > 0) {
    std::vector<std::pair<double, std::size_t>> by_distance(lu);
    std::vector<std::uint8_t> chosen(lu, 0);
    const std::size_t goals = std::min<std::size_t>(plan.unconnected_configs.size(), 16);
    for (std::size_t g = 0; g < goals; ++g) {
      const JointVector& goal =
          configs[static_cast<std::size_t>(plan.unconnected_configs[g])].q_rad;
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
      add_target(prm.unknown_sample(i), true, 1.0);
      ++added;
    }
    about += " and " + std::to_string(added) + " unknown roadmap samples near " +
             std::to_string(goals) + " unconnected free ones";
  }
  // The paths the arm would most likely take to the first unconnected free view
  // configurations once the space they cross is known (the roadmap stage's optimistic tree
  // searches): their unknown configurations are what keeps those views unreachable.
  if (!roadmap.likely_paths.empty()) {
    std::size_t on_paths = 0;
    for (const std::vector<JointVector>& path : roadmap.likely_paths) {
      // Its configurations at steps of at most path_step_rad on every joint, its ends included.
      bool first = true;
      const auto add_if_unknown = [&](const JointVector& q) {
        if (roadmap.oracle->check(q).status != ConfigStatus::kUnknown) return true;
        add_target(q, first, config_.path_weight);
        first = false;
        ++on_paths;
        return true;
      };
      add_if_unknown(path.front());
      for_each_path_step(path, config_.path_step_rad, add_if_unknown);
    }
    about += " and " + std::to_string(on_paths) +
             " unknown configurations on the likely paths to " +
             std::to_string(roadmap.likely_paths.size()) + " of the unconnected free ones";
  }
  if (targets_q_.empty()) {
    out.detail = "no unknown configuration left to explore for; " + plan.detail;
    return;
  }

  // The unknown voxels their bodies meet, each weighted by how many configurations meet it.
  voxels_.clear();
  std::array<Capsule, kNumArmCapsules> capsules;
  for (std::size_t t = 0; t < targets_q_.size(); ++t) {
    const JointVector& q = targets_q_[t];
    arm_capsules(robot_, X_FS_, q, capsules.data());
    const std::size_t n = met_voxels(map, capsules.data(), config_.margin_m, VoxelGrid::kUnknown,
                                     met_.size(), met_.data());
    if (n > met_.size()) {
      met_.resize(n);
      met_voxels(map, capsules.data(), config_.margin_m, VoxelGrid::kUnknown, met_.size(),
                 met_.data());
    }
    // Paper: each configuration counts each of its voxels once. Focused: a group (one
    // configuration, or one likely path) counts its weight in all, spread over the unknown
    // voxels its bodies meet, so the gain is the expected number of configurations resolved
    // and a scan that completes a few beats one that thins many.
    group_voxels_.insert(group_voxels_.end(), met_.begin(),
                         met_.begin() + static_cast<std::ptrdiff_t>(n));
    const int group = target_group_[t];
    if (t + 1 < targets_q_.size() && target_group_[t + 1] == group) continue;
    std::sort(group_voxels_.begin(), group_voxels_.end());
    group_voxels_.erase(std::unique(group_voxels_.begin(), group_voxels_.end()),
                        group_voxels_.end());
    const double weight = group_weight_[static_cast<std::size_t>(group)];
    const double count = static_cast<double>(std::max<std::size_t>(group_voxels_.size(), 1));
    const float share = static_cast<float>(config_.focused ? weight / count : 1.0);
    for (std::uint32_t v : group_voxels_) pairs_.emplace_back(v, share);
    group_voxels_.clear();
  }
  std::sort(pairs_.begin(), pairs_.end());
  weights_.clear();
  for (std::size_t i = 0; i < pairs_.size();) {
    std::size_t j = i;
    double sum = 0;
    for (; j < pairs_.size() && pairs_[j].first == pairs_[i].first; ++j) sum += pairs_[j].second;
    voxels_.push_back(pairs_[i].first);
    weights_.push_back(
        static_cast<float>(sum * std::pow(config_.miss_discount, misses_[pairs_[i].first])));
    i = j;
  }
  pairs_.clear();

  const double min_gain = config_.focused ? config_.min_focused_gain : config_.min_gain;
  // Candidates: the nodes the robot can reach, but not where it stands; then, aimed at the
  // heaviest clusters of the listed voxels, the wrist turned at the nearest of those nodes.
  nodes_ = roadmap.prm->component(roadmap.robot_node);
  nodes_.erase(std::remove(nodes_.begin(), nodes_.end(), roadmap.robot_node), nodes_.end());
  candidates_.clear();
  poses_.clear();
  for (int node : nodes_) {
    candidates_.push_back({node, roadmap.prm->node(node), false});
    poses_.push_back(scanner_pose(candidates_.back().q_rad));
  }
  const std::size_t aimed = add_aimed_candidates(map, robot.q_rad);
  gains_.assign(candidates_.size(), 0.0);
  if (!candidates_.empty() && !voxels_.empty())
    gain_.compute(map, voxels_.size(), voxels_.data(), weights_.data(), poses_.size(),
                  poses_.data(), gain_config_, parallelism_, gains_.data());

  // Best first (ties: the earlier candidate: nodes by ascending id, then the aimed views); the
  // first not banned whose path is still free in the current map.
  std::vector<std::size_t> order(candidates_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return gains_[a] > gains_[b]; });
  const double step_rad = roadmap.prm->config().max_step_rad;
  int stale_paths = 0;
  std::size_t skipped = 0;
  for (std::size_t rank = 0; rank < order.size(); ++rank) {
    const std::size_t k = order[rank];
    const Candidate& c = candidates_[k];
    if (!(gains_[k] > min_gain)) break;
    if (is_banned(c.q_rad, poses_[k])) {
      ++skipped;
      continue;
    }
    const PathResult found = roadmap.prm->shortest_path(roadmap.robot_node, c.node);
    if (!found) continue;
    std::vector<JointVector> path = path_from_robot(robot.q_rad, found.waypoints_rad);
    if (c.aimed) path.push_back(c.q_rad);
    if (!path_is_free(std::vector<JointVector>(path.begin() + 1, path.end()), *roadmap.oracle,
                      step_rad)) {
      // An edge the map no longer calls free (a voxel seen free, later occupied), or a wrist
      // motion through space the map does not call free.
      if (++stale_paths >= config_.max_stale_paths) break;
      continue;
    }
    // Remember which listed voxels this view should observe, and what it is expected to gain.
    for (std::size_t v = 0; v < voxels_.size(); ++v) {
      const float one = 1.0f;
      double p_see = 0;
      exploration_gain(map, 1, &voxels_[v], &one, 1, &poses_[k], gain_config_, Parallelism{1},
                       &p_see);
      if (p_see >= 0.5) expected_.push_back(voxels_[v]);
    }
    last_voxels_ = voxels_;
    last_weights_ = weights_;
    last_expected_ = gains_[k];
    last_goal_ = c.q_rad;
    taken_.push_back(poses_[k]);
    out.kind = PlanKind::kExploration;
    out.length_rad = found.length_rad + (c.aimed ? joint_distance(path[path.size() - 2],
                                                                  c.q_rad)
                                                 : 0.0);
    out.path_rad = std::move(path);
    out.goal_node = c.aimed ? -1 : c.node;
    out.via_node = c.node;
    out.goal_rad = c.q_rad;
    out.gain = gains_[k];
    out.unknown_configs = plan.unknown_configs;
    const Eigen::Vector3d o = poses_[k].translation();
    char text[320];
    std::snprintf(text, sizeof text,
                  "exploration view %s roadmap node %d, scanner at (%.2f, %.2f, %.2f); the "
                  "best of %zu candidate views (%zu reachable nodes, %zu aimed)%s: expected gain "
                  "%.1f over %zu unknown voxels of ",
                  c.aimed ? "aimed at unknown space by turning the wrist at" : "at", c.node,
                  o.x(), o.y(), o.z(), candidates_.size(), nodes_.size(), aimed,
                  skipped > 0 ? (", " + std::to_string(skipped) +
                                 " better ones skipped: earlier views, or views that did not pay")
                                    .c_str()
                              : "",
                  gains_[k], voxels_.size());
    out.detail = text + about + "; as " + plan.detail;
    return;
  }
  const double best = order.empty() ? 0.0 : gains_[order.front()];
  char text[240];
  std::snprintf(text, sizeof text,
                "no reachable exploration view gains more than %.1f (best %.2f over %zu "
                "candidate views, %zu unknown voxels of ",
                min_gain, best, candidates_.size(), voxels_.size());
  out.detail = std::string(text) + about + ")" +
               (stale_paths > 0 ? "; " + std::to_string(stale_paths) +
                                      " paths to better views cross space the map now calls "
                                      "occupied or unknown"
                                : std::string()) +
               (skipped > 0 ? "; " + std::to_string(skipped) +
                                  " better views are earlier views, or views that did not pay, "
                                  "and are not taken again"
                            : std::string()) +
               "; " + plan.detail;
}

bool ExploreStage::is_banned(const JointVector& q_rad, const Pose& X_WS) const {
  for (const JointVector& b : banned_)
    if (joint_distance(b, q_rad) <= config_.ban_radius_rad) return true;
  if (config_.repeat_distance_m < 0) return false;
  const double min_cos = std::cos(config_.repeat_angle_rad);
  for (const Pose& t : taken_)
    if ((t.translation() - X_WS.translation()).norm() <= config_.repeat_distance_m &&
        t.linear().col(2).dot(X_WS.linear().col(2)) >= min_cos)
      return true;
  return false;
}

Pose ExploreStage::scanner_pose(const JointVector& q_rad) const {
  return robot_.X_WB * forward_kinematics(robot_, q_rad) * X_FS_;
}

std::size_t ExploreStage::add_aimed_candidates(const VoxelGrid& map, const JointVector& robot_q) {
  if (config_.aim_clusters == 0 || config_.aim_nodes == 0 || voxels_.empty() || nodes_.empty())
    return 0;
  // Clusters: the listed voxels by blocks of 8^3, their weights summed, at the weighted mean
  // of their centres; the heaviest first (ties: the lower block key).
  struct Cluster {
    double weight = 0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  };
  std::map<std::uint64_t, Cluster> blocks;
  for (std::size_t i = 0; i < voxels_.size(); ++i) {
    const Eigen::Vector3i ijk = map.voxel_of_index(voxels_[i]);
    const std::uint64_t key = (static_cast<std::uint64_t>(ijk.z() / 8) << 40) |
                              (static_cast<std::uint64_t>(ijk.y() / 8) << 20) |
                              static_cast<std::uint64_t>(ijk.x() / 8);
    Cluster& cluster = blocks[key];
    cluster.weight += weights_[i];
    cluster.sum += weights_[i] * map.center_W(ijk);
  }
  std::vector<std::pair<std::uint64_t, Cluster>> clusters(blocks.begin(), blocks.end());
  std::stable_sort(clusters.begin(), clusters.end(), [](const auto& a, const auto& b) {
    return a.second.weight > b.second.weight;
  });
  // The reachable nodes nearest the robot in joint space first: short motions. Entry i of
  // nodes_ is candidate i, whose pose poses_[i] already holds.
  std::vector<std::pair<double, std::size_t>> by_distance;
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    by_distance.emplace_back(joint_distance(robot_q, candidates_[i].q_rad), i);
  std::sort(by_distance.begin(), by_distance.end());
  std::size_t added = 0;
  const std::size_t n_clusters = std::min(clusters.size(), config_.aim_clusters);
  for (std::size_t c = 0; c < n_clusters; ++c) {
    const Cluster& cluster = clusters[c].second;
    if (!(cluster.weight > 0)) break;
    const Eigen::Vector3d p_W = cluster.sum / cluster.weight;
    std::size_t taken = 0;
    for (const auto& [distance, i] : by_distance) {
      const double range = (p_W - poses_[i].translation()).norm();
      if (range < config_.aim_min_range_m || range > config_.aim_max_range_m) continue;
      JointVector q = candidates_[i].q_rad;
      if (!aim_wrist(robot_, X_FS_, p_W, &q)) continue;
      bool within = true;
      for (int j = 0; j < 6; ++j)
        within = within && q[j] >= robot_.joint_limits[j].lo_rad &&
                 q[j] <= robot_.joint_limits[j].hi_rad;
      if (!within) continue;
      candidates_.push_back({nodes_[i], q, true});
      poses_.push_back(scanner_pose(q));
      ++added;
      if (++taken >= config_.aim_nodes) break;
    }
  }
  return added;
}

}  // namespace insitu
