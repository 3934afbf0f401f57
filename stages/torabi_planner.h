#pragma once
/// @file
/// The paper's planner ("torabi", the default): NbvStage's vote and ranking (stages/nbv.h)
/// behind the ViewPlanner interface.

#include <memory>

#include "stages/nbv.h"
#include "stages/view_planner.h"

namespace insitu {

class TorabiPlanner final : public ViewPlanner {
 public:
  explicit TorabiPlanner(const ViewPlannerSetup& setup)
      : nbv_(setup.scanner, setup.object_bbox, setup.nbv, setup.parallelism) {}
  void rank(const TargetSet& targets, const VoxelGrid& map, std::span<const std::size_t> visited,
            ViewCandidates* out) override {
    nbv_.rank(targets, map, visited, out);
  }
  const ViewSpace& space() const override { return nbv_.space(); }
  bool reselect(double min_fraction, std::size_t max_count, ViewCandidates* out) override {
    nbv_.reselect(min_fraction, max_count, out);
    return true;
  }
  const NbvStage& nbv() const { return nbv_; }

 private:
  NbvStage nbv_;
};

inline std::unique_ptr<ViewPlanner> make_torabi_planner(const ViewPlannerSetup& setup) {
  return std::make_unique<TorabiPlanner>(setup);
}

}  // namespace insitu
