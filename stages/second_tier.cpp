#include "stages/second_tier.h"

#include "schemas/target_set.h"
#include "stages/planning_buffers.h"

namespace insitu {

bool plans_something(const Plan& modeling, const Plan& exploration) {
  return modeling.kind == PlanKind::kModeling || exploration.kind == PlanKind::kExploration;
}

double SecondTierStage::share_of_active(std::size_t all, std::size_t active) const {
  if (active == 0) return 1.0;
  return config_.min_fraction * static_cast<double>(all) / static_cast<double>(active);
}

void SecondTierStage::run(BufferStore& buffers) {
  SecondTier& tier = buffers.get(buffer::kSecondTier);
  tier = SecondTier{};
  const Plan& exploration = buffers.get(buffer::kExploration);
  if (plans_something(buffers.get(buffer::kPlan), exploration) || config_.min_fraction <= 0) return;
  const std::size_t all = buffers.get(buffer::kTargets).size();
  const double share = share_of_active(all, buffers.get(buffer::kActiveTargets).size());
  if (!(share < config_.first_tier_fraction)) return;
  if (!nbv_->planner().reselect(share, config_.max_candidates,
                                &buffers.get(buffer::kViews)))
    return;
  tier.active = true;
  tier.first_detail = exploration.detail;
  tier.all_targets = all;
  tier.min_fraction = config_.min_fraction;
}

}  // namespace insitu
