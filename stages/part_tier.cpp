#include "stages/part_tier.h"

#include <algorithm>

#include "kernels/link_groups.h"
#include "schemas/target_set.h"
#include "stages/planning_buffers.h"
#include "stages/second_tier.h"

namespace insitu {

void run_for_targets(BufferStore& buffers, const TargetSet& targets,
                     const std::vector<Stage*>& stages) {
  TargetSet& active = buffers.get(buffer::kActiveTargets);
  TargetSet kept = std::move(active);
  active = targets;
  for (Stage* s : stages) s->run(buffers);
  buffers.get(buffer::kActiveTargets) = std::move(kept);
}

std::vector<std::string> PartTierStage::reads() const {
  std::vector<std::string> out =
      buffer_names(buffer::kPlan, buffer::kExploration, buffer::kActiveTargets);
  for (const Stage* s : {nbv_, view_configs_, goals_, path_search_})
    for (const std::string& name : s->reads())
      if (std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
  return out;
}

std::vector<std::string> PartTierStage::writes() const {
  return buffer_names(buffer::kActiveTargets, buffer::kViews, buffer::kViewConfigs,
                      buffer::kRoadmap, buffer::kPlan, buffer::kPartTier);
}

void PartTierStage::run(BufferStore& buffers) {
  PartTier& tier = buffers.get(buffer::kPartTier);
  tier = PartTier{};
  if (!config_.enabled) return;
  const Plan& exploration = buffers.get(buffer::kExploration);
  if (plans_something(buffers.get(buffer::kPlan), exploration)) return;
  const Plan before = buffers.get(buffer::kPlan);
  const TargetSet all = buffers.get(buffer::kActiveTargets);
  const std::vector<std::vector<std::uint32_t>> groups =
      link_groups(all.position_W().cast<double>(), config_.link_m,
                  facings(all.normal_W().cast<double>()));
  for (const std::vector<std::uint32_t>& part : groups) {
    if (part.size() < config_.min_targets || tier.parts_tried >= config_.max_parts) break;
    ++tier.parts_tried;
    run_for_targets(buffers, all.subset(part), {nbv_, view_configs_, goals_, path_search_});
    if (buffers.get(buffer::kPlan).kind == PlanKind::kModeling) {
      tier.active = true;
      tier.part_targets = part.size();
      break;
    }
  }
  tier.first_detail = before.detail;
  // Nothing reachable: the plan is the tiers' before, which says why they found nothing.
  if (!tier.active) buffers.get(buffer::kPlan) = before;
}

}  // namespace insitu
