#include "stages/next_view.h"

#include <cstdio>

#include "schemas/dataset.h"
#include "stages/part_tier.h"
#include "stages/second_tier.h"

namespace insitu {

void NextViewStage::run(BufferStore& buffers) {
  NextView& next = buffers.get(buffer::kNextView);
  PlannedPath& path = buffers.get(buffer::kPath);
  ScanOrigin& origin = buffers.get(buffer::kScanOrigin);
  next = NextView{};
  origin = ScanOrigin{};
  if (buffers.get(buffer::kIteration).initial) {
    next.initial = true;
    path = PlannedPath{};  // an empty path: the arm does not move
    origin.kind = "initial";
    return;
  }
  const Plan& modeling = buffers.get(buffer::kPlan);
  const SecondTier& tier = buffers.get(buffer::kSecondTier);
  next.second_tier = tier.active;
  const PartTier* part =
      buffers.contains(buffer::kPartTier.name) ? &buffers.get(buffer::kPartTier) : nullptr;
  next.part_tier = part != nullptr && part->active;
  const Plan& exploration = buffers.get(buffer::kExploration);
  next.last_realised_gain = exploration.last_realised_gain;
  next.plan = modeling.kind == PlanKind::kModeling ? modeling : exploration;
  if (tier.active && next.plan.kind == PlanKind::kNone) {
    // The second tier does not explore: the exploration plan is still the first tier's.
    char share[128];
    std::snprintf(share, sizeof share,
                  "; nor with the viewpoints that see more than %.1f%% of all the %zu targets: ",
                  100.0 * tier.min_fraction, tier.all_targets);
    next.plan.detail = tier.first_detail + share + modeling.detail;
  }
  if (next.part_tier) {
    next.second_tier = false;
    next.plan.detail += "; part tier: for a part of " + std::to_string(part->part_targets) +
                        " targets, the largest with a reachable view (" +
                        std::to_string(part->parts_tried) + " parts tried)";
  }
  path.waypoints_rad = next.plan.path_rad;
  path.stop = next.plan.kind == PlanKind::kNone;
  origin.kind = next.plan.kind == PlanKind::kModeling ? "modeling" : "exploration";
  if (next.plan.kind == PlanKind::kModeling) origin.view_flat_index = next.plan.flat_index;
}

}  // namespace insitu
