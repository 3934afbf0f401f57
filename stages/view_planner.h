#pragma once
/// @file
/// View planners: what ranks the candidate viewpoints of an iteration (`scan --planner NAME`),
/// behind one interface, and the stage that runs the chosen one.
///
/// Every planner ranks viewpoints of the same viewpoint space V (schemas/view_tensor.h) and
/// writes them best first to ViewCandidates; the rest of the loop (view configurations,
/// SBIC-PRM, path search, exploration, termination) is the same for all, so a comparison is
/// one of view planning alone. The registered planners:
///   torabi             the paper's modeling NBV (stages/nbv.h), the default
///   random             a seeded random ranking of the centre-facing views (stages/random_planner.h)
///   occlusion-aware, unobserved-voxel, rear-side-voxel, rear-side-entropy, proximity-count,
///   average-entropy    volumetric information gain (stages/volumetric_planners.h)
///
/// @stage nbv (ViewPlannerStage, whichever planner it runs)
///   reads:  targets (TargetSet), map (VoxelGrid), visited_views (VisitedViews)
///   writes: views (ViewCandidates)

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/scanner_config.h"
#include "schemas/scene.h"
#include "schemas/target_set.h"
#include "schemas/view_tensor.h"
#include "schemas/voxel_grid.h"
#include "stages/buffer_keys.h"
#include "stages/nbv.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// What every planner is built from.
struct ViewPlannerSetup {
  ScannerConfig scanner;
  Aabb object_bbox;
  /// The paper's NBV settings; sphere_radii_m also fixes V for every other planner.
  NbvConfig nbv;
  Parallelism parallelism;
  std::uint64_t seed = 1;  ///< for planners that draw random numbers
};

class ViewPlanner {
 public:
  virtual ~ViewPlanner() = default;
  /// Ranks viewpoints for the current `targets` and `map`; the viewpoints in `visited` (flat
  /// indices, sorted) are never offered. Writes out->views best first (out->scores alongside
  /// when the planner has a score), out->targets and out->best_votes. An empty list means that
  /// the planner has no modeling view to offer (the loop explores instead).
  virtual void rank(const TargetSet& targets, const VoxelGrid& map,
                    std::span<const std::size_t> visited, ViewCandidates* out) = 0;
  virtual const ViewSpace& space() const = 0;
  /// The last rank()'s candidates again with a lower share of the targets to see (the second
  /// tier of PlanningConfig::fallback_min_fraction), at most max_count of them; false, with
  /// `out` untouched, for a planner that has no such share.
  virtual bool reselect(double /*min_fraction*/, std::size_t /*max_count*/,
                        ViewCandidates* /*out*/) {
    return false;
  }
};

/// The registered planner names, in the order of the file comment.
std::vector<std::string> view_planner_names();

/// A new planner by name. @throws std::invalid_argument for a name that is not registered.
std::unique_ptr<ViewPlanner> make_view_planner(const std::string& name,
                                               const ViewPlannerSetup& setup);

/// V for a setup: NbvStage's (spheres on the object box centre, nbv.sphere_radii_m or the
/// defaults of schemas/view_tensor.h).
ViewSpace view_space_for(const ViewPlannerSetup& setup);

/// The centre-facing views of V: for every position (s, ip, jp) the orientation bin whose axis
/// points at the spheres' centre, (io, jo) = (31 - ip, (jp + 16) mod 32) (the antipode of the
/// position's bin centre, so exactly at the centre), in position order, visited ones left out.
std::vector<Viewpoint> centre_facing_views(const ViewSpace& space,
                                           std::span<const std::size_t> visited);

/// How many positions of the modeling view space around the object box (ViewSpace::for_object,
/// the spheres the NBV planners use) the arm can put its scanner at, looking at the box's centre
/// (centre_facing_views()): an inverse-kinematics solution within the joint limits for one of 8
/// rolls (obstacles and the arm's own body are not considered). It stops counting at `enough`.
/// 0 means the box is out of the arm's reach: no modeling view can ever be taken.
std::size_t view_positions_in_reach(const Scene& scene, std::size_t enough = 1);

/// Bad input when view_positions_in_reach(scene) is 0 (`scan` and `compare` check it first), for
/// an arm of the UR family (has_ur_geometry(); other DH tables have no inverse kinematics here
/// and are not judged).
/// @throws InputError(scene.file, "/object_bbox", "out of the arm's reach: ...").
void require_object_in_reach(const Scene& scene);

/// Runs a ViewPlanner as the stage "nbv".
///   reads:  TARGETS (TargetSet: those to plan for; "targets" unless given), map (VoxelGrid),
///           visited_views (VisitedViews)
///   writes: views (ViewCandidates)
class ViewPlannerStage final : public Stage {
 public:
  explicit ViewPlannerStage(std::unique_ptr<ViewPlanner> planner,
                            BufferKey<TargetSet> targets_buffer = buffer::kTargets);

  std::string name() const override { return stage_name::kNbv; }
  std::vector<std::string> reads() const override {
    return buffer_names(targets_buffer_, buffer::kMap, buffer::kVisitedViews);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kViews); }
  void run(BufferStore& buffers) override;

  const ViewSpace& space() const { return planner_->space(); }
  ViewPlanner& planner() { return *planner_; }

 private:
  std::unique_ptr<ViewPlanner> planner_;
  BufferKey<TargetSet> targets_buffer_;
};

}  // namespace insitu
