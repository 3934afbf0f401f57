#pragma once
/// @file
/// PathSimplifyStage ("simplify"): shortens the chosen roadmap path before the arm moves along
/// it. A roadmap path zig-zags through the nodes SBIC-PRM happened to sample; the arm, resting
/// at every waypoint (kernels/joint_trajectory.h), pays for each detour and each stop.
///
/// OMPL's ompl::geometric::PathSimplifier does the work: reduceVertices() (drop a waypoint
/// when its neighbours connect directly), then shortcutPath() (connect two points along the
/// path, not only waypoints), then collapseCloseVertices(). Its space is the joint space
/// (a 6-dimensional RealVectorStateSpace within the joint limits) and its validity is the
/// three-state map check (stages/sbic_prm_planner.h's ThreeStateValidityChecker over the
/// roadmap's ConfigOracle): an unknown configuration is not valid, so no shortcut crosses
/// unknown space. A motion is checked as the path search checks one (path_is_free(): straight
/// joint-space steps of at most the roadmap's max_step_rad on every joint). The simplifier's
/// random choices come from a seed of the run's seed and the path itself, so a path is always
/// simplified the same way, whatever ran before.
///
/// The simplified path is checked again, whole, against the map before it replaces the
/// roadmap's (a defence against a simplifier that accepted what path_is_free() would not); if
/// the check fails, or the result is not shorter, the roadmap's path is kept. The ends never
/// change: the first waypoint is the arm's reported configuration, the last the view's.
///
/// @stage simplify
///   reads:  path (PlannedPath), roadmap (Roadmap: its oracle over the current map)
///   writes: path (PlannedPath)

#include <cstdint>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/executor_stages.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct PathSimplifyConfig {
  /// Off: the roadmap's path is executed as it is (the paper's behaviour).
  bool enabled = true;
  std::uint64_t seed = 1;
};

/// What one simplification did (for the report and the tests).
struct SimplifyResult {
  std::vector<JointVector> path_rad;
  double length_before_rad = 0.0;   ///< joint-space L2 length of the input
  double length_after_rad = 0.0;    ///< of path_rad
  bool simplified = false;          ///< path_rad is not the input
};

/// Simplifies `path_rad` (first entry the arm's configuration, checked free by the caller's
/// planner) within the configurations `oracle` calls free, checking motions at steps of at most
/// `max_step_rad` on every joint. Deterministic in (seed, path_rad).
SimplifyResult simplify_path(const std::vector<JointVector>& path_rad, const RobotConfig& robot,
                             const ConfigOracle& oracle, double max_step_rad, std::uint64_t seed);

class PathSimplifyStage final : public Stage {
 public:
  PathSimplifyStage(const RobotConfig& robot, PathSimplifyConfig config)
      : robot_(robot), config_(config) {}
  std::string name() const override { return stage_name::kSimplify; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kPath, buffer::kRoadmap);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kPath); }
  /// Not with simplification off, and not for a path with nothing to shorten (fewer than three
  /// waypoints, or none at all: the initial iteration, or no view left).
  bool should_run(const BufferStore& buffers) const override;
  void run(BufferStore& buffers) override;

 private:
  RobotConfig robot_;
  PathSimplifyConfig config_;
};

}  // namespace insitu
