#pragma once
/// @file
/// Planning: the view and path planners of one iteration (Torabi & Gupta 2012, section 4.3,
/// Fig. 5), as one DAG run over the perception's current map and targets:
///
///   nbv -> view_configs -> roadmap_update -> path_search -> explore
///
/// nbv ranks the viewpoints (with the planner PlanningConfig::planner names, stages/view_planner.h); view_configs turns the candidates into arm configurations with
/// their map status; roadmap_update updates SBIC-PRM and adds the robot and the free view
/// configurations as nodes; path_search takes the first reachable modeling view; explore, when
/// there is none, picks the MER exploration view. The roadmap persists from call to call.

#include <array>
#include <memory>
#include <vector>

#include "kernels/arm_geometry.h"

#include "kernels/parallel.h"
#include "pipeline/dag.h"
#include "pipeline/scheduler.h"
#include "schemas/scene.h"
#include "schemas/target_set.h"
#include "schemas/voxel_grid.h"
#include "stages/explore.h"
#include "stages/nbv.h"
#include "stages/view_planner.h"
#include "stages/path_search.h"
#include "stages/planning_buffers.h"
#include "stages/roadmap_stage.h"
#include "stages/stage.h"
#include "stages/view_config_stage.h"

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
  /// How much of the upper arm base_region_bodies() sweeps, metres.
  double base_region_upper_arm_m = 0.2;
  /// Targets with this many attempts (TargetSet::attempts) no longer vote and no longer count
  /// against completion: two views meant to see them did not.
  int max_attempts = 2;
  /// The second tier of the paper's 15% rule (NbvConfig::min_fraction, a share of the targets
  /// still planned for). When no viewpoint that sees more than that share has a reachable view
  /// configuration, and no exploration view can make one reachable (the loop would stop,
  /// no_progress), the planners run once more on the same votes with the viewpoints that see
  /// more than this share of ALL the targets, those given up after max_attempts included: a
  /// smaller view is still progress. A large object's parts that the 15% views cannot reach
  /// (the chair's legs, its seat's edges, the back rest's sides) are then modelled instead of
  /// being left while the 15% views aim at targets the arm cannot reach.
  /// The second tier ends by itself: its bar is a share of all the targets, so it does not fall
  /// as targets are given up (a share of the active ones kept the table taking ever smaller
  /// views until max_scans), and it takes only views reachable now: it does not explore for
  /// its unknown configurations (exploring for them kept the chair exploring until max_scans at
  /// seed 3). With it (0.03) the chair ends at 0.68 / 0.82 / 0.71 coverage at seeds 1 / 2 / 3
  /// (0.59 / 0.62 / 0.63 without). 0 (or a bar not below min_fraction's) turns it off; only
  /// planners with such a share (the paper's) have the second tier.
  double fallback_min_fraction = 0.03;
  /// The second tier's caps in place of NbvConfig::max_candidates and
  /// ViewConfigStageConfig::max_configs: its candidates are many more, most of them near or
  /// inside the object with every configuration in collision.
  std::size_t fallback_max_candidates = 262144;
  std::size_t fallback_max_configs = 262144;
  std::uint64_t seed = 1;
};

/// The configurations whose bodies make up the robot's assumed initial free region (the paper's
/// "small initial free area around" the home configuration, section 4.3): a grid over the box
/// home +- arm_rad on joints 1-3 and 6 and home +- wrist_rad on joints 4 and 5 (five values on
/// joints 1-3, seven on 4-5, three on 6), clamped to the joint limits. In the workspace this is
/// the arm's body near home plus a ball around the wrist, in which the scanner may turn to look
/// around (the wrist links are short). Both 0 give home alone.
std::vector<JointVector> home_region_configs(const RobotConfig& robot, const JointVector& home_rad,
                                             double arm_rad, double wrist_rad);

/// The robot's own base region, also assumed free at the start: the shoulder housing and the
/// first `upper_arm_m` of the upper arm swept over every joint-1 angle and every joint-2 angle
/// that raises the upper arm above the shoulder (5 and 10 degree steps; below it lies the
/// base's support), i.e. the space next to the base that the arm needs to
/// turn at all and that its scanner can hardly ever see. Capsule sets for
/// Perception::assume_free (the other capsules empty).
std::vector<std::array<Capsule, kNumArmCapsules>> base_region_bodies(const RobotConfig& robot,
                                                                     const Pose& X_FS,
                                                                     double upper_arm_m);

/// How many positions of the modeling view space around the object box (ViewSpace::for_object,
/// the spheres the NBV planners use) the arm can put its scanner at, looking at the box's centre
/// (the centre-facing views of stages/view_planner.h):
/// an inverse-kinematics solution within the joint limits for one of 8 rolls (obstacles and the
/// arm's own body are not considered). It stops counting at `enough`. 0 means the box is out of
/// the arm's reach: no modeling view can ever be taken.
std::size_t view_positions_in_reach(const Scene& scene, std::size_t enough = 1);

/// Bad input when view_positions_in_reach(scene) is 0 (`scan` and `compare` check it first), for
/// an arm of the UR family (has_ur_geometry(); other DH tables have no inverse kinematics here
/// and are not judged).
/// @throws InputError(scene.file, "/object_bbox", "out of the arm's reach: ...").
void require_object_in_reach(const Scene& scene);

/// What one plan() decided.
struct PlanStep {
  Plan plan;  ///< kModeling, kExploration, or kNone (no further progress possible)
  /// The stages that ran: the first run's, then those of the second tier's run, if any (its
  /// times shifted onto the first run's epoch).
  RunResult run;
  /// Whether the second tier ran (PlanningConfig::fallback_min_fraction).
  bool fallback = false;
  RoadmapStats roadmap;
  RoadmapPhases roadmap_phases;
  std::size_t roadmap_nodes = 0;
  std::size_t view_candidates = 0;
  std::size_t view_configs = 0;
};

class Planning {
 public:
  Planning(const Scene& scene, PlanningConfig config, Parallelism parallelism);

  /// Plans the next view from the current map and targets with the robot at `robot`.
  PlanStep plan(const VoxelGrid& map, const TargetSet& targets, const RobotState& robot);
  /// The targets still worth planning for: those with fewer than max_attempts attempts.
  std::size_t active_targets(const TargetSet& targets) const;
  /// Records that a modeling scan was taken from `flat_index`'s viewpoint.
  void visited(std::size_t flat_index);

  const ViewSpace& view_space() const { return nbv_.space(); }
  const Roadmap& roadmap() const { return buffers_.get<Roadmap>("roadmap"); }
  const ViewCandidates& views() const { return buffers_.get<ViewCandidates>("views"); }

 private:
  PlanningConfig config_;
  ViewPlannerStage nbv_;
  ViewConfigStage view_configs_;
  /// The second tier's view configurations: view_configs_ with fallback_max_configs.
  ViewConfigStage fallback_view_configs_;
  RoadmapStage roadmap_;
  PathSearchStage path_search_;
  ExploreStage explore_;
  BufferStore buffers_;
  std::unique_ptr<StageGraph> graph_;
  /// For the second tier: fallback_view_configs_ and the same roadmap and path search, without
  /// nbv (the candidates reselected) and without explore.
  std::unique_ptr<StageGraph> fallback_graph_;
  Scheduler scheduler_;
};

}  // namespace insitu
