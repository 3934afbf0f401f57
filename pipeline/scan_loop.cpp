#include "pipeline/scan_loop.h"

#include <algorithm>
#include <set>

#include "kernels/arm_map_check.h"
#include "stages/sbic_prm.h"

namespace insitu {
namespace {

std::set<std::string> inputs(std::initializer_list<std::vector<std::string>> lists) {
  std::set<std::string> out;
  for (const auto& list : lists) out.insert(list.begin(), list.end());
  return out;
}

}  // namespace

bool ran_stage(const RunResult& run, const std::string& name) {
  return std::any_of(run.timings.begin(), run.timings.end(),
                     [&](const StageTiming& t) { return t.name == name; });
}

ScanLoop::ScanLoop(const Scene& scene, Executor& executor, DatasetWriter& dataset,
                   const ScanLoopConfig& config, Parallelism parallelism)
    : config_(config),
      parallelism_(parallelism),
      perception_(scene.scanner, scene.workspace, scene.object_bbox, &scene.robot, parallelism,
                  config.pose_sigma, config.refine_poses, config.boundary_targets, &buffers_),
      planning_(std::make_unique<Planning>(scene, config.planning, parallelism)),
      move_(executor, scene.robot.scaled_rate_limits()),
      scan_(executor, config.first_index, config.tolerance_rad, dataset.dataset().range_scale_m),
      record_(dataset),
      attempts_(scene.scanner, AttemptsConfig{.max_attempts = config.planning.max_attempts,
                                              .view_space_size = planning_->view_space().size(),
                                              .object_bbox = scene.object_bbox}),
      scheduler_(config.serial_stages ? Parallelism{1} : parallelism) {
  planning_->emplace_buffers(buffers_);
  buffers_.emplace(buffer::kMotion);
  buffers_.emplace(buffer::kTaken);
  buffers_.emplace(buffer::kRecorded);
  build_iteration();

  std::vector<Stage*> replayed = perception_.stages();
  replayed.push_back(&attempts_);
  replay_ = std::make_unique<StageGraph>(
      std::move(replayed),
      inputs({Perception::carried_buffers(),
              buffer_names(buffer::kTaken, buffer::kScanOrigin, buffer::kVisitedViews)}));
  mesh_ = std::make_unique<StageGraph>(perception_.final_stages(), Perception::final_inputs());
}

void ScanLoop::build_iteration() {
  std::vector<Stage*> stages = planning_->stages();
  stages.insert(stages.end(), {&move_, &scan_, &record_});
  const std::vector<Stage*> perceive = perception_.stages();
  stages.insert(stages.end(), perceive.begin(), perceive.end());
  stages.push_back(&attempts_);
  iteration_ = std::make_unique<StageGraph>(
      std::move(stages), inputs({Planning::carried_buffers(), Perception::carried_buffers()}));
}

void ScanLoop::move_base(const Scene& scene) {
  planning_ = std::make_unique<Planning>(scene, config_.planning, parallelism_);
  // Every planning buffer anew: what they held (views, configurations, the roadmap, the views
  // visited) was of the other base. The active targets are all of them again (attempts 0).
  planning_->emplace_buffers(buffers_);
  perception_.set_robot_base(scene.robot.X_WB);
  TargetSet& targets = buffers_.get(buffer::kTargets);
  std::fill(targets.mutable_attempts().begin(), targets.mutable_attempts().end(), 0);
  buffers_.get(buffer::kActiveTargets) = targets;
  build_iteration();
}

StationViews ScanLoop::views_from(const Scene& scene, const JointVector& home_rad) {
  Planning there(scene, config_.planning, parallelism_);
  BufferStore store;
  there.emplace_buffers(store);
  const VoxelGrid& map = store.emplace(buffer::kMap, buffers_.get(buffer::kMap));
  // At the other base every target gets its attempts again (move_base()).
  TargetSet all = buffers_.get(buffer::kTargets);
  std::fill(all.mutable_attempts().begin(), all.mutable_attempts().end(), 0);
  StationViews out = station_views(store, all, there.station_search_stages());
  out.home_clear =
      config_status(map, scene.robot, scene.scanner.X_FS, home_rad,
                    ArmMapCheckConfig{.margin_m = there.config().margin_m})
          .status != ConfigStatus::kCollision;
  return out;
}

std::vector<JointVector> ScanLoop::path_to(const JointVector& goal_rad, const RobotState& robot,
                                           bool refresh_roadmap) {
  if (refresh_roadmap) views_of(TargetSet{}, robot);
  const Roadmap& roadmap = buffers_.get(buffer::kRoadmap);
  if (!roadmap.prm || roadmap.robot_node < 0) return {};
  const SbicPrm& prm = *roadmap.prm;
  int goal = -1;
  for (int node : prm.component(roadmap.robot_node))
    if (prm.node(node) == goal_rad) goal = node;
  if (goal < 0) return {};
  const PathResult path = prm.shortest_path(roadmap.robot_node, goal);
  if (!path) return {};
  std::vector<JointVector> out{robot.q_rad};
  for (const JointVector& q : path.waypoints_rad)
    if (q != out.back()) out.push_back(q);
  return out;
}

RunResult ScanLoop::iterate(bool initial, const RobotState& robot) {
  buffers_.get(buffer::kIteration).initial = initial;
  buffers_.get(buffer::kRobotState) = robot;
  return scheduler_.run(*iteration_, buffers_);
}

RunResult ScanLoop::replay(const Scan& scan, const ScanOrigin& origin) {
  buffers_.get(buffer::kScan) = scan;
  buffers_.get(buffer::kTaken) = scan;
  buffers_.get(buffer::kScanOrigin) = origin;
  return scheduler_.run(*replay_, buffers_);
}

RunResult ScanLoop::mesh() {
  perception_.update_surface_poses();
  return scheduler_.run(*mesh_, buffers_);
}

PartViews ScanLoop::views_of(const TargetSet& part, const RobotState& robot) {
  buffers_.get(buffer::kIteration).initial = false;
  buffers_.get(buffer::kRobotState) = robot;
  run_for_targets(buffers_, part, planning_->view_search_stages());

  PartViews out;
  const ViewCandidates& views = buffers_.get(buffer::kViews);
  out.viewpoints = views.views.size();
  out.best_votes = views.best_votes;
  const ViewConfigSet& configs = buffers_.get(buffer::kViewConfigs);
  out.configurations = configs.configs.size();
  const ConfigStatusCounts counts = count_statuses(configs);
  out.free = counts.free;
  out.unknown = counts.unknown;
  out.in_collision = counts.in_collision;
  const Plan& plan = buffers_.get(buffer::kPlan);
  out.unconnected = plan.unconnected_configs.size();
  out.reachable = plan.kind == PlanKind::kModeling;
  if (out.reachable) out.reachable_votes = plan.votes;
  out.detail = plan.detail;
  return out;
}

}  // namespace insitu
