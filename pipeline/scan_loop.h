#pragma once
/// @file
/// ScanLoop: one iteration of the live loop as one graph of stages over one buffer store, run by
/// one scheduler, the robot's executor stages among them (Torabi & Gupta 2012, Fig. 5). In
/// program order (pipeline/dag.h):
///
///   planning (pipeline/planning.h):
///     (nbv -> view_configs) || roadmap_update; roadmap_goals -> path_search -> explore
///     -> second_tier -> [the second tier's view_configs, roadmap_update, path_search]
///     -> next_view -> simplify
///   executor (stages/executor_stages.h, stages/record_stage.h):
///     move -> scan -> record
///   perception (pipeline/perception.h):
///     ingest -> register [-> refine] -> (map_update || integrate || surface_scans) -> targets
///   attempts (stages/attempts.h)
///
/// The planners read the map and the targets as the previous iteration left them (map_update
/// and targets, later in the program, wait for them), so nbv and the roadmap's update, which
/// need different inputs, run side by side, and so do record and perception, and map_update and
/// integrate. A stage with nothing to work on is skipped (pipeline/scheduler.h): in the initial
/// iteration every planner (the arm scans where it stands); when no view is left, the motion
/// and everything after it; after a motion that failed or ended elsewhere, the scan and
/// everything after it. The loop (pipeline/scan_run.cpp) decides between iterations whether to
/// go on.

#include <memory>
#include <optional>
#include <vector>

#include "kernels/parallel.h"
#include "pipeline/dag.h"
#include "pipeline/open_parts.h"
#include "pipeline/perception.h"
#include "pipeline/planning.h"
#include "pipeline/stations.h"
#include "pipeline/scheduler.h"
#include "schemas/dataset.h"
#include "schemas/pose_sigma.h"
#include "schemas/scene.h"
#include "stages/attempts.h"
#include "stages/buffer_keys.h"
#include "stages/executor.h"
#include "stages/executor_stages.h"
#include "stages/record_stage.h"

namespace insitu {

struct ScanLoopConfig {
  PlanningConfig planning;
  /// The index of the first scan this loop takes (the number of scans already recorded).
  int first_index = 0;
  /// A motion whose reported end is farther than this from the commanded one on some joint
  /// takes no scan (ScanStage). The default is `scan`'s --executor-tolerance-deg's.
  double tolerance_rad = deg_to_rad(1.0);
  /// Perception's (pipeline/perception.h).
  std::optional<PoseSigma> pose_sigma;
  bool refine_poses = false;
  bool boundary_targets = true;
  /// One stage at a time (a scheduler of one worker), each stage's kernels still on all the
  /// threads: to measure what running independent stages side by side saves. Same buffers.
  bool serial_stages = false;
};

class ScanLoop {
 public:
  /// `executor` and `dataset` must outlive the loop; the scans it takes are appended to
  /// `dataset`, whose range scale is what perception sees them at.
  ScanLoop(const Scene& scene, Executor& executor, DatasetWriter& dataset,
           const ScanLoopConfig& config, Parallelism parallelism);

  /// One iteration with the robot at `robot` (its reported configuration and the roadmap node
  /// it stands on): the initial one (no planning, no motion) when `initial`.
  RunResult iterate(bool initial, const RobotState& robot);
  /// Re-processes a recorded scan (`--resume`): the perception stages and attempts, with
  /// `origin` as the scan's recorded origin, on the same store and scheduler.
  RunResult replay(const Scan& scan, const ScanOrigin& origin);
  /// Meshes the final model and fuses its surface (the "mesh" and "surface" stages).
  RunResult mesh();
  /// Whether `part` (targets) can be viewed from where the robot stands, as the planner
  /// would find it now: the NBV over those targets alone, their view configurations against
  /// the map, the roadmap and the path search (Planning::view_search_stages()); nothing moves.
  /// For the end of a run (pipeline/open_parts.h): the roadmap is updated as in an iteration.
  PartViews views_of(const TargetSet& part, const RobotState& robot);

  /// The arm's base has moved to another station: `scene` is the run's scene with the base
  /// (robot.X_WB) where it now stands as far as insitu knows. The planners are made anew for
  /// it (an empty roadmap, no view visited, no exploration view given up), the map's body
  /// filter follows it, and every target's attempts start again from 0 (they were made from
  /// the other base). The map, the model and the targets stay: they are in the world frame.
  void move_base(const Scene& scene);
  /// Every scan from now on is reported through X_correction_W (the station's registration),
  /// and the next one carries `placement` (ScanStage::set_station()).
  void set_station(const Pose& X_correction_W, std::optional<BasePlacement> placement) {
    scan_.set_station(X_correction_W, std::move(placement));
  }
  /// The arm's way from `robot` to `goal_rad`, a roadmap node (the station's home: the robot's
  /// first node there), along the roadmap's free edges; its first entry robot.q_rad; empty
  /// when the roadmap does not join them. `refresh_roadmap`: update the roadmap against the
  /// map first (a scan was taken since planning last ran), as views_of() does.
  std::vector<JointVector> path_to(const JointVector& goal_rad, const RobotState& robot,
                                   bool refresh_roadmap);
  /// How well the arm at the base of `scene` could see the targets now, before it is moved
  /// there (pipeline/stations.h): the NBV over all of them (their attempts start again there)
  /// and their view configurations at that base against the map, on a store of its own (this
  /// loop's buffers are only read); and whether its body at `home_rad` there meets the map.
  StationViews views_from(const Scene& scene, const JointVector& home_rad);

  /// The iteration's graph (the file comment).
  const StageGraph& graph() const { return *iteration_; }
  Perception& perception() { return perception_; }
  const Perception& perception() const { return perception_; }
  const Planning& planning() const { return *planning_; }
  /// The last iteration's choice, motion and scan (as the executor gave it).
  const NextView& next_view() const { return buffers_.get(buffer::kNextView); }
  /// The path the arm was sent along: next_view()'s, simplified.
  const PlannedPath& path() const { return buffers_.get(buffer::kPath); }
  const MotionResult& motion() const { return buffers_.get(buffer::kMotion); }
  const Scan& taken() const { return buffers_.get(buffer::kTaken); }
  const ViewCandidates& views() const { return buffers_.get(buffer::kViews); }
  const Roadmap& roadmap() const { return buffers_.get(buffer::kRoadmap); }
  /// The targets still worth planning for (fewer than max_attempts attempts).
  std::size_t active_targets() const { return buffers_.get(buffer::kActiveTargets).size(); }

 private:
  void build_iteration();

  BufferStore buffers_;  // first: the stages' owners below emplace into it
  ScanLoopConfig config_;
  Parallelism parallelism_;
  Perception perception_;
  std::unique_ptr<Planning> planning_;  // made anew when the base moves (move_base())
  MoveStage move_;
  ScanStage scan_;
  RecordStage record_;
  AttemptsStage attempts_;
  std::unique_ptr<StageGraph> iteration_;
  std::unique_ptr<StageGraph> replay_;
  std::unique_ptr<StageGraph> mesh_;
  Scheduler scheduler_;
};

/// Whether `run` ran the stage named `name` (it was neither skipped nor left unrun).
bool ran_stage(const RunResult& run, const std::string& name);

}  // namespace insitu
