#include "pipeline/planning.h"

#include "schemas/dataset.h"
#include "stages/buffer_keys.h"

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

/// The path search's config with the scene's arm limits and scan time (its view order weighs
/// views by robot time).
PathSearchConfig timed_path_search(PathSearchConfig config, const Scene& scene) {
  config.limits = scene.robot.scaled_rate_limits();
  config.scan_time_s = scene.scanner.scan_time_s;
  return config;
}

bool planned(const BufferStore& buffers) { return !buffers.get(buffer::kIteration).initial; }

bool second_tier_active(const BufferStore& buffers) {
  return buffers.get(buffer::kSecondTier).active;
}

}  // namespace

PlanningConfig with_paper_exploration(PlanningConfig config) {
  config.explore = paper_exploration(config.explore);
  config.roadmap.connect_goals = 0;
  return config;
}

Planning::Planning(const Scene& scene, PlanningConfig config, Parallelism parallelism)
    : config_(with_margin(config)),
      nbv_(make_view_planner(config.planner,
                             ViewPlannerSetup{.scanner = scene.scanner,
                                              .object_bbox = scene.object_bbox,
                                              .nbv = config.nbv,
                                              .parallelism = parallelism,
                                              .seed = config.seed}),
           buffer::kActiveTargets),
      planned_nbv_(stage_name::kNbv, nbv_, buffer_names(buffer::kIteration), planned),
      view_configs_(scene.robot, scene.scanner.X_FS, config_.view_configs, parallelism),
      roadmap_(scene.robot, scene.scanner.X_FS, config_.roadmap, parallelism),
      planned_roadmap_(stage_name::kRoadmapUpdate, roadmap_.prm_stage(),
                       buffer_names(buffer::kIteration), planned),
      path_search_(timed_path_search(config.path_search, scene)),
      explore_(scene.robot, scene.scanner, config_.explore, parallelism),
      second_tier_(nbv_, SecondTierConfig{.min_fraction = config.fallback_min_fraction,
                                          .first_tier_fraction = config.nbv.min_fraction,
                                          .max_candidates = config.fallback_max_candidates}),
      fallback_view_configs_(scene.robot, scene.scanner.X_FS, fallback_view_configs(config_),
                             parallelism),
      second_view_configs_(stage_name::kSecondTierViewConfigs, fallback_view_configs_,
                           buffer_names(buffer::kSecondTier), second_tier_active),
      second_roadmap_(stage_name::kSecondTierRoadmapUpdate, roadmap_,
                      buffer_names(buffer::kSecondTier), second_tier_active),
      second_path_search_(stage_name::kSecondTierPathSearch, path_search_,
                          buffer_names(buffer::kSecondTier), second_tier_active),
      part_tier_(nbv_, fallback_view_configs_, roadmap_.goals_stage(), path_search_,
                 config.part_tier),
      simplify_(scene.robot, PathSimplifyConfig{.enabled = config.simplify.enabled,
                                                .seed = config.seed}) {}

void Planning::emplace_buffers(BufferStore& buffers) const {
  buffers.emplace(buffer::kActiveTargets);
  buffers.emplace(buffer::kVisitedViews);
  buffers.emplace(buffer::kRobotState);
  buffers.emplace(buffer::kIteration);
  buffers.emplace(buffer::kViews);
  buffers.emplace(buffer::kViewConfigs);
  buffers.emplace(buffer::kRoadmap);
  buffers.emplace(buffer::kPlan);
  buffers.emplace(buffer::kExploration);
  buffers.emplace(buffer::kSecondTier);
  buffers.emplace(buffer::kPartTier);
  buffers.emplace(buffer::kPath);
  buffers.emplace(buffer::kScanOrigin);
  buffers.emplace(buffer::kNextView);
}

std::vector<Stage*> Planning::stages() {
  return {&planned_nbv_,          &planned_roadmap_,    &view_configs_,
          &roadmap_.goals_stage(), &path_search_,        &explore_,
          &second_tier_,           &second_view_configs_, &second_roadmap_,
          &second_path_search_,    &part_tier_,          &next_view_,
          &simplify_};
}

std::vector<Stage*> Planning::view_search_stages() {
  return {&nbv_, &roadmap_.prm_stage(), &fallback_view_configs_, &roadmap_.goals_stage(),
          &path_search_};
}

std::vector<Stage*> Planning::station_search_stages() {
  return {&nbv_, &fallback_view_configs_};
}

std::vector<std::string> Planning::carried_buffers() {
  return buffer_names(buffer::kIteration, buffer::kRobotState, buffer::kActiveTargets,
                      buffer::kVisitedViews, buffer::kMap, buffer::kTargets);
}

}  // namespace insitu
