#include "pipeline/planning.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>

#include "kernels/ur_kinematics.h"
#include "kernels/view_configs.h"
#include "schemas/error.h"
#include "schemas/view_tensor.h"

namespace insitu {
namespace {

PlanningConfig with_margin(PlanningConfig config) {
  config.view_configs.check.margin_m = config.margin_m;
  config.roadmap.check.margin_m = config.margin_m;
  config.explore.margin_m = config.margin_m;
  config.roadmap.prm.seed = config.seed;
  return config;
}

ViewConfigStageConfig fallback_view_configs(const PlanningConfig& config) {
  ViewConfigStageConfig out = config.view_configs;
  out.max_configs = config.fallback_max_configs;
  return out;
}

}  // namespace

std::size_t view_positions_in_reach(const Scene& scene, std::size_t enough) {
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  std::size_t found = 0;
  for (const Viewpoint& v : centre_facing_views(space, {})) {
    if (found >= enough) break;
    if (view_configurations(scene.robot, scene.scanner.X_FS, v.position_W, v.axis_W, 8, 0, nullptr,
                            nullptr) > 0)
      ++found;
  }
  return found;
}

void require_object_in_reach(const Scene& scene) {
  // Without the UR family's geometry there is no inverse kinematics to ask (the planners find no
  // view configuration at all); such an arm is not judged here.
  if (!has_ur_geometry(scene.robot.dh) || view_positions_in_reach(scene) > 0) return;
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  char radii[64];
  std::snprintf(radii, sizeof radii, "%.2f to %.2f m", space.radii_m().front(),
                space.radii_m().back());
  throw InputError(scene.file.string(), "/object_bbox",
                   "out of the arm's reach: from none of the " +
                       std::to_string(space.position_count()) +
                       " view positions around it (spheres of " + radii +
                       " about its centre) can the scanner look at its centre with the joints "
                       "within their limits");
}

std::vector<JointVector> home_region_configs(const RobotConfig& robot, const JointVector& home_rad,
                                             double arm_rad, double wrist_rad) {
  std::vector<JointVector> out;
  if (arm_rad <= 0 && wrist_rad <= 0) return {home_rad};
  const std::array<int, 6> levels = {5, 5, 5, 7, 7, 3};
  const std::array<double, 6> delta = {arm_rad, arm_rad, arm_rad, wrist_rad, wrist_rad, arm_rad};
  std::array<int, 6> at{};
  while (true) {
    JointVector q;
    for (int j = 0; j < 6; ++j) {
      const double t = 2.0 * at[j] / (levels[j] - 1) - 1.0;  // -1 .. 1
      q[j] = std::clamp(home_rad[j] + t * delta[j], robot.joint_limits[j].lo_rad,
                        robot.joint_limits[j].hi_rad);
    }
    out.push_back(q);
    int j = 0;
    while (j < 6 && ++at[j] == levels[j]) at[j++] = 0;
    if (j == 6) break;
  }
  return out;
}

std::vector<std::array<Capsule, kNumArmCapsules>> base_region_bodies(const RobotConfig& robot,
                                                                     const Pose& X_FS,
                                                                     double upper_arm_m) {
  std::vector<std::array<Capsule, kNumArmCapsules>> bodies;
  const JointLimit& j2 = robot.joint_limits[1];
  for (int a = 0; a < 72; ++a) {
    for (int b = 0; b <= 36; ++b) {
      JointVector q = robot.home_rad;
      q[0] = deg_to_rad(5.0 * a);
      q[1] = deg_to_rad(-180.0 + 10.0 * b);
      if (q[1] < j2.lo_rad || q[1] > j2.hi_rad) continue;
      std::array<Capsule, kNumArmCapsules> body;
      arm_capsules(robot, X_FS, q, body.data());
      Capsule& upper = body[kCapsuleUpperArm];
      const Eigen::Vector3d along = upper.b_W - upper.a_W;
      // Only the upper arm raised from the shoulder: below it lies the base's support.
      if (along.dot(robot.X_WB.linear().col(2)) < 0) continue;
      const double length = along.norm();
      if (length > upper_arm_m) upper.b_W = upper.a_W + along * (upper_arm_m / length);
      for (int c = kCapsuleForearm; c < kNumArmCapsules; ++c) body[c].radius_m = -1e3;
      bodies.push_back(body);
    }
  }
  return bodies;
}

Planning::Planning(const Scene& scene, PlanningConfig config, Parallelism parallelism)
    : config_(with_margin(config)),
      nbv_(make_view_planner(config.planner,
                             ViewPlannerSetup{.scanner = scene.scanner,
                                              .object_bbox = scene.object_bbox,
                                              .nbv = config.nbv,
                                              .parallelism = parallelism,
                                              .seed = config.seed})),
      view_configs_(scene.robot, scene.scanner.X_FS, with_margin(config).view_configs,
                    parallelism),
      fallback_view_configs_(scene.robot, scene.scanner.X_FS,
                             fallback_view_configs(with_margin(config)), parallelism),
      roadmap_(scene.robot, scene.scanner.X_FS, with_margin(config).roadmap, parallelism),
      path_search_(config.path_search),
      explore_(scene.robot, scene.scanner, with_margin(config).explore, parallelism),
      scheduler_(parallelism) {
  buffers_.emplace<VoxelGrid>("map", scene.workspace.box, scene.workspace.resolution_m);
  buffers_.emplace<TargetSet>("targets");
  buffers_.emplace<VisitedViews>("visited_views");
  buffers_.emplace<RobotState>("robot_state");
  buffers_.emplace<ViewCandidates>("views");
  buffers_.emplace<ViewConfigSet>("view_configs");
  buffers_.emplace<Roadmap>("roadmap");
  buffers_.emplace<Plan>("plan");
  buffers_.emplace<Plan>("exploration");
  graph_ = std::make_unique<StageGraph>(
      std::vector<Stage*>{&nbv_, &view_configs_, &roadmap_, &path_search_, &explore_},
      std::set<std::string>{"map", "targets", "visited_views", "robot_state"});
  fallback_graph_ = std::make_unique<StageGraph>(
      std::vector<Stage*>{&fallback_view_configs_, &roadmap_, &path_search_},
      std::set<std::string>{"map", "targets", "visited_views", "robot_state", "views"});
}

PlanStep Planning::plan(const VoxelGrid& map, const TargetSet& targets, const RobotState& robot) {
  // The map is copied into the planners' own buffer (a memcpy of one byte per voxel), so the
  // roadmap's checkers keep a stable map while perception goes on.
  auto& own_map = buffers_.get<VoxelGrid>("map");
  std::copy(map.states().begin(), map.states().end(), own_map.mutable_states().begin());
  // Only the targets still worth a view vote.
  TargetSet& own_targets = buffers_.get<TargetSet>("targets");
  own_targets = targets;
  std::vector<std::uint8_t> keep(targets.size());
  for (std::size_t i = 0; i < targets.size(); ++i)
    keep[i] = targets.attempts()[i] < config_.max_attempts ? 1 : 0;
  own_targets.keep_if(keep);
  buffers_.get<RobotState>("robot_state") = robot;

  PlanStep step;
  step.run = scheduler_.run(*graph_, buffers_);
  const auto nothing_to_do = [&] {
    return buffers_.get<Plan>("plan").kind != PlanKind::kModeling &&
           buffers_.get<Plan>("exploration").kind != PlanKind::kExploration;
  };
  // The second tier's bar is a share of all the targets; the votes count the active ones.
  const double fallback_share =
      own_targets.empty() ? 1.0
                          : config_.fallback_min_fraction * static_cast<double>(targets.size()) /
                                static_cast<double>(own_targets.size());
  if (step.run && nothing_to_do() && config_.fallback_min_fraction > 0 &&
      fallback_share < config_.nbv.min_fraction) {
    ViewCandidates& views = buffers_.get<ViewCandidates>("views");
    const std::string first_detail = buffers_.get<Plan>("exploration").detail;
    if (nbv_.planner().reselect(fallback_share, config_.fallback_max_candidates, &views)) {
      RunResult second = scheduler_.run(*fallback_graph_, buffers_);
      const double shift_ms =
          std::chrono::duration<double, std::milli>(second.epoch - step.run.epoch).count();
      for (StageTiming t : second.timings) {
        t.stage += 1;  // the index in graph_, where nbv comes first
        t.start_ms += shift_ms;
        t.end_ms += shift_ms;
        step.run.timings.push_back(std::move(t));
      }
      step.run.status = second.status;
      step.run.not_run = second.not_run;
      step.fallback = true;
      if (nothing_to_do()) {
        // The second tier does not explore: the exploration plan is still the first run's.
        Plan& none = buffers_.get<Plan>("exploration");
        char share[128];
        std::snprintf(share, sizeof share,
                      "; nor with the viewpoints that see more than %.1f%% of all the %zu "
                      "targets: ",
                      100.0 * config_.fallback_min_fraction, targets.size());
        none.detail = first_detail + share + buffers_.get<Plan>("plan").detail;
      }
    }
  }
  const Plan& modeling = buffers_.get<Plan>("plan");
  step.plan = modeling.kind == PlanKind::kModeling ? modeling : buffers_.get<Plan>("exploration");
  const Roadmap& roadmap = buffers_.get<Roadmap>("roadmap");
  step.roadmap = roadmap.last;
  step.roadmap_phases = roadmap.phases;
  step.roadmap_nodes = static_cast<std::size_t>(roadmap.prm->num_nodes());
  step.view_candidates = buffers_.get<ViewCandidates>("views").views.size();
  step.view_configs = buffers_.get<ViewConfigSet>("view_configs").configs.size();
  return step;
}

std::size_t Planning::active_targets(const TargetSet& targets) const {
  std::size_t n = 0;
  for (std::uint8_t a : targets.attempts()) n += a < config_.max_attempts ? 1 : 0;
  return n;
}

void Planning::visited(std::size_t flat_index) {
  auto& visited = buffers_.get<VisitedViews>("visited_views").flat_indices;
  visited.insert(std::upper_bound(visited.begin(), visited.end(), flat_index), flat_index);
}

}  // namespace insitu
