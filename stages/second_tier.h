#pragma once
/// @file
/// SecondTierStage ("second_tier"): the second tier of the paper's 15% rule, the branch of the
/// iteration that runs when the first tier found nothing to do.
///
/// The first tier takes the viewpoints that see more than NbvConfig::min_fraction of the targets
/// still planned for. When none of them has a reachable view configuration and no exploration
/// view can make one reachable (the loop would stop, no_progress), the same votes are ranked
/// once more with the viewpoints that see more than SecondTierConfig::min_fraction of ALL the
/// targets, those given up after their attempts included: a smaller view is still progress, so
/// the parts of a large object that the first tier's views cannot reach are modelled instead of
/// being left. The second tier ends by itself: its bar is a share of all the targets, so it does
/// not fall as targets are given up, and it takes only views reachable now (the graph gives it
/// view configurations, a roadmap update and a path search, but no exploration).
///
/// @stage second_tier
///   reads:  plan (Plan), exploration (Plan), targets (TargetSet: all),
///           active_targets (TargetSet: those the first tier voted for), views (ViewCandidates)
///   writes: views (the second tier's candidates, in place, when it applies),
///           second_tier (SecondTier)
/// The second tier's own stages (GatedStage, stages/stage.h) run when second_tier.active.

#include <cstddef>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"
#include "stages/view_planner.h"

namespace insitu {

struct SecondTierConfig {
  /// The second tier's bar, a share of all the targets; 0 turns the second tier off.
  double min_fraction = 0.03;
  /// The first tier's bar (NbvConfig::min_fraction, a share of the active targets): a second
  /// tier whose bar, as a share of the active targets, is not below it would add nothing.
  double first_tier_fraction = 0.15;
  /// The second tier's cap in place of NbvConfig::max_candidates: its candidates are many more,
  /// most of them near or inside the object with every configuration in collision.
  std::size_t max_candidates = 262144;
};

/// Whether the second tier applies in this iteration (buffer "second_tier").
struct SecondTier {
  bool active = false;
  /// Why the first tier found nothing (its exploration plan's detail), when active.
  std::string first_detail;
  std::size_t all_targets = 0;  ///< the target count the bar is a share of
  double min_fraction = 0.0;    ///< SecondTierConfig::min_fraction
};

class SecondTierStage final : public Stage {
 public:
  /// `nbv` is the first tier's stage, whose planner ranks the same votes again; it must outlive
  /// this stage.
  SecondTierStage(ViewPlannerStage& nbv, SecondTierConfig config) : nbv_(&nbv), config_(config) {}

  std::string name() const override { return stage_name::kSecondTier; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kPlan, buffer::kExploration, buffer::kTargets,
                        buffer::kActiveTargets, buffer::kViews);
  }
  std::vector<std::string> writes() const override {
    return buffer_names(buffer::kViews, buffer::kSecondTier);
  }
  void run(BufferStore& buffers) override;

  /// The second tier's bar as a share of the `active` targets, for `all` targets in all
  /// (1 when there are no active targets: no viewpoint can clear it).
  double share_of_active(std::size_t all, std::size_t active) const;

 private:
  ViewPlannerStage* nbv_;
  SecondTierConfig config_;
};

/// Whether the planners of an iteration found something to do: a reachable modeling view, or
/// an exploration view.
bool plans_something(const Plan& modeling, const Plan& exploration);

}  // namespace insitu
