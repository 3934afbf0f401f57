#include "pipeline/scan_loop.h"

#include <algorithm>
#include <set>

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
    : perception_(scene.scanner, scene.workspace, scene.object_bbox, &scene.robot, parallelism,
                  config.pose_sigma, config.refine_poses, config.boundary_targets, &buffers_),
      planning_(scene, config.planning, parallelism),
      move_(executor, scene.robot.scaled_rate_limits()),
      scan_(executor, config.first_index, config.tolerance_rad, dataset.dataset().range_scale_m),
      record_(dataset),
      attempts_(scene.scanner, AttemptsConfig{.max_attempts = config.planning.max_attempts,
                                              .view_space_size = planning_.view_space().size(),
                                              .object_bbox = scene.object_bbox}),
      scheduler_(config.serial_stages ? Parallelism{1} : parallelism) {
  planning_.emplace_buffers(buffers_);
  buffers_.emplace(buffer::kMotion);
  buffers_.emplace(buffer::kTaken);
  buffers_.emplace(buffer::kRecorded);

  std::vector<Stage*> stages = planning_.stages();
  stages.insert(stages.end(), {&move_, &scan_, &record_});
  const std::vector<Stage*> perceive = perception_.stages();
  stages.insert(stages.end(), perceive.begin(), perceive.end());
  stages.push_back(&attempts_);
  iteration_ = std::make_unique<StageGraph>(
      std::move(stages), inputs({Planning::carried_buffers(), Perception::carried_buffers()}));

  std::vector<Stage*> replayed = perception_.stages();
  replayed.push_back(&attempts_);
  replay_ = std::make_unique<StageGraph>(
      std::move(replayed),
      inputs({Perception::carried_buffers(),
              buffer_names(buffer::kTaken, buffer::kScanOrigin, buffer::kVisitedViews)}));
  mesh_ = std::make_unique<StageGraph>(std::vector<Stage*>{&perception_.mesh_stage()},
                                       std::set<std::string>{std::string(buffer::kModel.name)});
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

RunResult ScanLoop::mesh() { return scheduler_.run(*mesh_, buffers_); }

PartViews ScanLoop::views_of(const TargetSet& part, const RobotState& robot) {
  buffers_.get(buffer::kIteration).initial = false;
  buffers_.get(buffer::kRobotState) = robot;
  run_for_targets(buffers_, part, planning_.view_search_stages());

  PartViews out;
  const ViewCandidates& views = buffers_.get(buffer::kViews);
  out.viewpoints = views.views.size();
  out.best_votes = views.best_votes;
  const ViewConfigSet& configs = buffers_.get(buffer::kViewConfigs);
  out.configurations = configs.configs.size();
  for (const ViewConfig& c : configs.configs) {
    out.free += c.check.status == ConfigStatus::kFree ? 1 : 0;
    out.unknown += c.check.status == ConfigStatus::kUnknown ? 1 : 0;
    out.in_collision += c.check.status == ConfigStatus::kCollision ? 1 : 0;
  }
  const Plan& plan = buffers_.get(buffer::kPlan);
  out.unconnected = plan.unconnected_configs.size();
  out.reachable = plan.kind == PlanKind::kModeling;
  if (out.reachable) out.reachable_votes = plan.votes;
  out.detail = plan.detail;
  return out;
}

}  // namespace insitu
