#include "stages/next_view.h"

#include <cstdio>

#include "schemas/dataset.h"
#include "stages/second_tier.h"

namespace insitu {

void NextViewStage::run(BufferStore& buffers) {
  NextView& next = buffers.get<NextView>("next_view");
  PlannedPath& path = buffers.get<PlannedPath>("path");
  ScanOrigin& origin = buffers.get<ScanOrigin>("scan_origin");
  next = NextView{};
  origin = ScanOrigin{};
  if (buffers.get<IterationInput>("iteration").initial) {
    next.initial = true;
    path = PlannedPath{};  // an empty path: the arm does not move
    origin.kind = "initial";
    return;
  }
  const Plan& modeling = buffers.get<Plan>("plan");
  const SecondTier& tier = buffers.get<SecondTier>("second_tier");
  next.second_tier = tier.active;
  next.plan = modeling.kind == PlanKind::kModeling ? modeling : buffers.get<Plan>("exploration");
  if (tier.active && next.plan.kind == PlanKind::kNone) {
    // The second tier does not explore: the exploration plan is still the first tier's.
    char share[128];
    std::snprintf(share, sizeof share,
                  "; nor with the viewpoints that see more than %.1f%% of all the %zu targets: ",
                  100.0 * tier.min_fraction, tier.all_targets);
    next.plan.detail = tier.first_detail + share + modeling.detail;
  }
  path.waypoints_rad = next.plan.path_rad;
  path.stop = next.plan.kind == PlanKind::kNone;
  origin.kind = next.plan.kind == PlanKind::kModeling ? "modeling" : "exploration";
  if (next.plan.kind == PlanKind::kModeling) origin.view_flat_index = next.plan.flat_index;
}

}  // namespace insitu
