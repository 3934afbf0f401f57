#include "stages/path_search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "kernels/joint_trajectory.h"

namespace insitu {

bool path_is_free(const std::vector<JointVector>& path_rad, const ConfigOracle& oracle,
                  double max_step_rad) {
  if (path_rad.empty()) return true;
  if (oracle.check(path_rad.front()).status != ConfigStatus::kFree) return false;
  return for_each_path_step(path_rad, max_step_rad, [&](const JointVector& q) {
    return oracle.check(q).status == ConfigStatus::kFree;
  });
}

std::vector<JointVector> path_from_robot(const JointVector& reported_rad,
                                         const std::vector<JointVector>& waypoints_rad) {
  std::vector<JointVector> path;
  path.reserve(waypoints_rad.size() + 1);
  path.push_back(reported_rad);
  for (const JointVector& q : waypoints_rad)
    if (q != path.back()) path.push_back(q);
  return path;
}

bool view_order_from_name(const std::string& name, ViewOrder* out) {
  if (name == "paper") *out = ViewOrder::kPaper;
  else if (name == "travel") *out = ViewOrder::kTravel;
  else return false;
  return true;
}

const char* to_string(ViewOrder order) {
  return order == ViewOrder::kPaper ? "paper" : "travel";
}

void PathSearchStage::run(BufferStore& buffers) {
  const auto& views = buffers.get(buffer::kViews);
  const auto& configs = buffers.get(buffer::kViewConfigs).configs;
  const auto& roadmap = buffers.get(buffer::kRoadmap);
  const auto& robot = buffers.get(buffer::kRobotState);
  Plan& plan = buffers.get(buffer::kPlan);
  plan = Plan{};

  if (views.views.empty()) {
    plan.detail = "no viewpoint sees more than the required share of the " +
                  std::to_string(views.targets) + " targets (the best sees " +
                  std::to_string(views.best_votes) + ")";
    return;
  }
  if (roadmap.robot_node < 0) {
    plan.detail = "the robot's configuration is not free in the map, so no path can start";
    return;
  }
  const double step_rad = roadmap.prm->config().max_step_rad;
  int free_unconnected = 0;
  int rejected = 0;
  int unknown = 0;
  // kTravel: the reachable configurations weighed so far, and the best of them.
  std::size_t weighed = 0;
  double best_utility = -1.0, best_time_s = 0.0;
  for (std::size_t i = 0; i < configs.size(); ++i) {
    const ViewConfig& c = configs[i];
    if (c.check.status == ConfigStatus::kUnknown) {
      ++unknown;
      // Q_um as the paper's order meets it: the unknown configurations before the first
      // reachable one.
      if (weighed == 0 && plan.unknown_configs.size() < config_.max_unknown_configs)
        plan.unknown_configs.push_back(static_cast<int>(i));
      continue;
    }
    const int node = roadmap.view_config_nodes[i];
    if (c.check.status != ConfigStatus::kFree || node < 0) continue;
    const PathResult found = roadmap.prm->shortest_path(roadmap.robot_node, node);
    if (!found) {
      ++free_unconnected;
      plan.unconnected_configs.push_back(static_cast<int>(i));
      continue;
    }
    std::vector<JointVector> path = path_from_robot(robot.q_rad, found.waypoints_rad);
    // The roadmap's edges were checked when they were made; the map may have changed since.
    if (!path_is_free(std::vector<JointVector>(path.begin() + 1, path.end()), *roadmap.oracle,
                      step_rad)) {
      ++rejected;
      continue;
    }
    const Viewpoint& v = views.views[static_cast<std::size_t>(c.view)];
    const double time_s = config_.order == ViewOrder::kTravel
                              ? waypoint_times_s(path, config_.limits).back() + config_.scan_time_s
                              : 0.0;
    const double utility = time_s > 0 ? v.votes / time_s : 0.0;
    ++weighed;
    if (config_.order == ViewOrder::kPaper || utility > best_utility) {
      best_utility = utility;
      best_time_s = time_s;
      plan.kind = PlanKind::kModeling;
      plan.path_rad = std::move(path);
      plan.length_rad = found.length_rad;
      plan.goal_node = node;
      plan.goal_rad = c.q_rad;
      plan.view = c.view;
      plan.votes = v.votes;
      plan.flat_index = v.flat_index;
    }
    if (config_.order == ViewOrder::kPaper || weighed >= config_.max_weighed) break;
  }
  if (plan.kind == PlanKind::kModeling) {
    plan.detail = "modeling viewpoint " + std::to_string(plan.view + 1) + " of " +
                  std::to_string(views.views.size()) + " (" + std::to_string(plan.votes) + " of " +
                  std::to_string(views.targets) + " targets";
    if (config_.order == ViewOrder::kTravel) {
      char text[120];
      std::snprintf(text, sizeof text,
                    "; %.1f targets per second of robot time, %.1f s, the best of %zu reachable",
                    best_utility, best_time_s, weighed);
      plan.detail += text;
    }
    plan.detail += ")";
    return;
  }
  const auto examined = buffers.get(buffer::kViewConfigs).views_examined;
  plan.detail = "no modeling view configuration of the " + std::to_string(examined) + " of " +
                std::to_string(views.views.size()) + " candidates examined is free and connected (" +
                std::to_string(configs.size()) + " configurations: " + std::to_string(unknown) +
                " unknown, " + std::to_string(free_unconnected) + " free but unconnected, " +
                std::to_string(rejected) + " with a path the map no longer calls free)";
}

}  // namespace insitu
