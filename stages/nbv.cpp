#include "stages/nbv.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kernels/view_selection.h"
#include "schemas/target_set.h"
#include "schemas/voxel_grid.h"

namespace insitu {

const char* to_string(PlanKind kind) {
  switch (kind) {
    case PlanKind::kNone: return "none";
    case PlanKind::kModeling: return "modeling";
    case PlanKind::kExploration: return "exploration";
  }
  return "?";
}

bool NbvConfig::is_valid(std::string* error) const {
  for (double r : sphere_radii_m) {
    if (!(std::isfinite(r) && r > 0)) {
      *error = "sphere_radii_m: every radius must be finite and > 0";
      return false;
    }
  }
  if (!(min_fraction >= 0 && min_fraction < 1)) {
    *error = "min_fraction must be in [0, 1)";
    return false;
  }
  if (max_candidates < 1) {
    *error = "max_candidates must be >= 1";
    return false;
  }
  if (!(std::isfinite(occlusion_start_m) && occlusion_start_m >= 0)) {
    *error = "occlusion_start_m must be finite and >= 0";
    return false;
  }
  return true;
}

namespace {

NbvConfig checked(NbvConfig config) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("NbvConfig: " + error);
  return config;
}

ViewSpace make_space(const NbvConfig& config, const ScannerConfig& scanner, const Aabb& box) {
  if (config.sphere_radii_m.empty()) return ViewSpace::for_object(box, scanner);
  return ViewSpace(box.center(), config.sphere_radii_m);
}

}  // namespace

NbvStage::NbvStage(const ScannerConfig& scanner, const Aabb& object_bbox, NbvConfig config,
                   Parallelism parallelism)
    : config_(checked(std::move(config))),
      space_(make_space(config_, scanner, object_bbox)),
      vote_config_(ViewVoteConfig::for_scanner(scanner)),
      voter_(parallelism),
      tensor_(space_.sphere_count()) {
  vote_config_.unknown_occludes = config_.unknown_occludes;
  vote_config_.occlusion_start_m = std::min(config_.occlusion_start_m, 0.9 * scanner.min_range_m);
}

void NbvStage::run(BufferStore& buffers) {
  rank(buffers.get(buffer::kTargets), buffers.get(buffer::kMap),
       buffers.get(buffer::kVisitedViews).flat_indices,
       &buffers.get(buffer::kViews));
}

void NbvStage::reselect(double min_fraction, std::size_t max_count, ViewCandidates* out) const {
  out->views =
      select_viewpoints(tensor_, space_, out->targets,
                        ViewSelectConfig{.min_fraction = min_fraction, .max_count = max_count},
                        voter_.parallelism());
  out->scores.clear();
}

void NbvStage::rank(const TargetSet& targets, const VoxelGrid& map,
                    std::span<const std::size_t> visited, ViewCandidates* out_views) {
  ViewCandidates& out = *out_views;
  stats_ = voter_.vote(targets, map, space_, vote_config_, &tensor_);
  // A viewpoint already scanned from is not offered again: the targets it still has votes
  // from were not seen from there.
  for (std::size_t flat : visited) tensor_.mutable_votes()[flat] = 0;
  out.targets = targets.size();
  out.best_votes =
      targets.empty() ? 0 : best_viewpoint(tensor_, space_, voter_.parallelism()).votes;
  out.views = select_viewpoints(
      tensor_, space_, targets.size(),
      ViewSelectConfig{.min_fraction = config_.min_fraction, .max_count = config_.max_candidates},
      voter_.parallelism());
  out.scores.clear();
}

}  // namespace insitu
