#pragma once
/// @file
/// Planning: the view and path planners of an iteration (Torabi & Gupta 2012, section 4.3,
/// Fig. 5) as stages of the iteration's graph (pipeline/scan_loop.h), in program order:
///
///   (nbv -> view_configs) || roadmap_update; then roadmap_goals -> path_search -> explore
///       -> second_tier
///       -> [second_tier_view_configs -> second_tier_roadmap_update -> second_tier_path_search]
///       -> next_view -> simplify
///
/// nbv ranks the viewpoints (with the planner PlanningConfig::planner names,
/// stages/view_planner.h) for the targets still worth a view (active_targets); view_configs
/// turns the candidates into arm configurations with their map status; roadmap_update updates
/// SBIC-PRM against the map (beside the vote: it needs only the map) and roadmap_goals adds the
/// robot and the free view configurations as nodes; path_search takes the first reachable
/// modeling view; explore, when there is none, picks the MER exploration view.
/// The bracketed branch is the second tier of the 15% rule (stages/second_tier.h), which runs
/// only when the first tier found nothing to do; next_view joins the branches, and simplify
/// shortens the path it chose (stages/path_simplify.h). None of them
/// runs in the initial iteration (IterationInput). The roadmap persists from call to call.

#include <memory>
#include <vector>

#include "kernels/free_region.h"
#include "kernels/parallel.h"
#include "schemas/scene.h"
#include "stages/explore.h"
#include "stages/nbv.h"
#include "stages/next_view.h"
#include "stages/part_tier.h"
#include "stages/path_search.h"
#include "stages/planning_buffers.h"
#include "stages/roadmap_stage.h"
#include "stages/second_tier.h"
#include "stages/stage.h"
#include "stages/view_config_stage.h"
#include "stages/path_simplify.h"
#include "stages/view_planner.h"

namespace insitu {

struct PlanningConfig {
  /// The view planner of the "nbv" stage, a name of view_planner_names().
  std::string planner = "torabi";
  NbvConfig nbv;
  ViewConfigStageConfig view_configs;
  RoadmapStageConfig roadmap;
  PathSearchConfig path_search;
  ExploreConfig explore;
  /// The arm's safety margin against the map, metres: every status check uses it.
  double margin_m = 0.03;
  /// Half-widths of the joint box around home whose swept body is assumed free at the start
  /// (home_region_configs()).
  double home_region_arm_rad = deg_to_rad(15.0);
  double home_region_wrist_rad = deg_to_rad(90.0);
  /// The voxel size, metres, at which the freed cubes of that grid's bodies bridge the gaps
  /// between them; a finer map frees each body with a wider margin (home_region_margin(),
  /// kernels/free_region.h), so that the region's configurations stay free.
  double home_region_dense_cell_m = 0.02;
  /// How much of the upper arm base_region_bodies() sweeps, metres.
  double base_region_upper_arm_m = 0.2;
  /// Targets with this many attempts (TargetSet::attempts) no longer vote and no longer count
  /// against completion: two views meant to see them did not (stages/attempts.h).
  int max_attempts = 2;
  /// The second tier's bar, a share of all the targets (SecondTierConfig::min_fraction); 0 (or
  /// a bar not below NbvConfig::min_fraction) turns it off. Only planners with such a share
  /// (the paper's) have a second tier.
  double fallback_min_fraction = 0.03;
  /// The second tier's caps in place of NbvConfig::max_candidates and
  /// ViewConfigStageConfig::max_configs: its candidates are many more, most of them near or
  /// inside the object with every configuration in collision.
  std::size_t fallback_max_candidates = 262144;
  std::size_t fallback_max_configs = 262144;
  /// The view rule's part tier (stages/part_tier.h), after the second tier; --no-part-tier.
  PartTierConfig part_tier;
  /// Shortening the chosen path before it is executed (stages/path_simplify.h); its seed is
  /// `seed`.
  PathSimplifyConfig simplify;
  std::uint64_t seed = 1;
};

/// `config` with the paper's exploration alone (Algorithm 3; `--exploration paper`): the
/// explore stage's additions off (paper_exploration(), stages/explore.h) and the roadmap's
/// tree searches and likely paths off (RoadmapStageConfig::connect_goals 0).
PlanningConfig with_paper_exploration(PlanningConfig config);

class Planning {
 public:
  Planning(const Scene& scene, PlanningConfig config, Parallelism parallelism);

  /// Creates the buffers the planning stages use in `buffers`: all but the map and the targets
  /// (perception's). Those read before they are written in an iteration are carried from one
  /// iteration to the next: carried_buffers().
  void emplace_buffers(BufferStore& buffers) const;
  /// The planning stages, in program order (the file comment), ending with simplify.
  std::vector<Stage*> stages();
  /// What the planning stages read from before the iteration (graph inputs).
  static std::vector<std::string> carried_buffers();
  /// The stages that say whether and how the active targets can be viewed, without
  /// exploration or a second tier: the NBV (ungated), the roadmap update, view configurations
  /// (with the second tier's cap, fallback_max_configs: a part's best viewpoints may all be in
  /// collision, and the first tier's cap would stop before the free ones), the roadmap's goals
  /// and the path search (ScanLoop::views_of()).
  std::vector<Stage*> view_search_stages();
  /// The NBV (ungated) and the view configurations with fallback_max_configs: what a base
  /// station is judged by before the arm stands there (pipeline/stations.h; no roadmap yet).
  std::vector<Stage*> station_search_stages();

  const PlanningConfig& config() const { return config_; }
  const ViewSpace& view_space() const { return nbv_.space(); }

 private:
  PlanningConfig config_;
  ViewPlannerStage nbv_;
  GatedStage planned_nbv_;  ///< nbv_, but not in the initial iteration
  ViewConfigStage view_configs_;
  RoadmapStage roadmap_;
  GatedStage planned_roadmap_;  ///< roadmap_.prm_stage(), but not in the initial iteration
  PathSearchStage path_search_;
  ExploreStage explore_;
  SecondTierStage second_tier_;
  /// The second tier's view configurations: view_configs_ with fallback_max_configs.
  ViewConfigStage fallback_view_configs_;
  GatedStage second_view_configs_;
  GatedStage second_roadmap_;  ///< roadmap_ once more, with the second tier's configurations
  GatedStage second_path_search_;
  PartTierStage part_tier_;
  NextViewStage next_view_;
  PathSimplifyStage simplify_;
};

}  // namespace insitu
