#pragma once
/// @file
/// PartTierStage ("part_tier"): the third tier of the view rule (not in the paper), for the
/// parts of a large object that the 15% rule and its second tier pass over.
///
/// Both tiers weigh a view by its share of all the targets (still planned for, or all), so on a
/// large object a side that one view sees well can be too small for either: at the end of the
/// chair's runs the seat's underside was such a part (a free, connected view saw 156 of its 302
/// targets, the second tier asked for 191 of all 6,363). When neither tier nor exploration
/// plans anything (the loop would stop, no_progress), the targets still planned for are grouped
/// into parts (kernels/link_groups.h: single linkage at PartTierConfig::link_m among targets
/// facing the same way, the groups of report.json's open_parts), and for each part, largest
/// first, the first tier's machinery runs over its targets alone: the NBV with the 15% rule
/// (more than 15% of the part), view configurations (the second tier's cap), the roadmap's goals
/// and the path search. The first part with a reachable view gives the plan.
///
/// It ends by itself: every view it takes is visited (not offered again) and counts attempts on
/// the targets it aimed at, which are given up after PlanningConfig::max_attempts, and the
/// modeling stop ends a run whose scans stop growing the model. Like the second tier it does not
/// explore.
///
/// @stage part_tier
///   reads:  plan (Plan), exploration (Plan), active_targets (TargetSet), and what the stages
///           it runs read (map, visited_views, robot_state, roadmap, view_configs)
///   writes: active_targets (restored: each part's targets are set there while its stages run),
///           views, view_configs, roadmap, plan (the part's, when one is reachable), part_tier

#include <cstddef>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

class TargetSet;

/// Runs `stages` in order with the active targets (buffer "active_targets") set to `targets`,
/// then puts the active targets back: what the planner finds for those targets alone. Used by
/// PartTierStage and by the end of a run's diagnosis (ScanLoop::views_of()).
void run_for_targets(BufferStore& buffers, const TargetSet& targets,
                     const std::vector<Stage*>& stages);

struct PartTierConfig {
  /// Off by default (`scan --part-tier` turns it on): README, "The part tier", has what it
  /// gains and costs.
  bool enabled = false;
  double link_m = 0.04;         ///< the parts' single-linkage distance, metres (> 0)
  std::size_t min_targets = 10; ///< smaller parts are not planned for
  std::size_t max_parts = 10;   ///< the largest this many are tried, in order
};

/// Whether the part tier planned this iteration's view (buffer "part_tier").
struct PartTier {
  bool active = false;
  std::size_t part_targets = 0;  ///< targets of the part the view was planned for
  std::size_t parts_tried = 0;
  std::string first_detail;      ///< why the tiers before found nothing
};

class PartTierStage final : public Stage {
 public:
  /// The stages it runs for each part, in this order; they must outlive it.
  PartTierStage(Stage& nbv, Stage& view_configs, Stage& roadmap_goals, Stage& path_search,
                PartTierConfig config)
      : nbv_(&nbv),
        view_configs_(&view_configs),
        goals_(&roadmap_goals),
        path_search_(&path_search),
        config_(config) {}

  std::string name() const override { return stage_name::kPartTier; }
  std::vector<std::string> reads() const override;
  std::vector<std::string> writes() const override;
  void run(BufferStore& buffers) override;

 private:
  Stage* nbv_;
  Stage* view_configs_;
  Stage* goals_;
  Stage* path_search_;
  PartTierConfig config_;
};

}  // namespace insitu
