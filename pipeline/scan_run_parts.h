#pragma once
/// @file
/// Parts of `insitu scan`'s loop (pipeline/scan_run.cpp) that stand on their own: the checks of
/// its options and output folder, the executor a run drives with the safety of its paths, an
/// iteration's compute time, and what the simulator's truth says of each scan.

#include <algorithm>
#include <filesystem>
#include <string>
#include <system_error>
#include <memory>
#include <optional>
#include <vector>

#include "pipeline/external_executor.h"
#include "pipeline/perception.h"
#include "pipeline/report.h"
#include "pipeline/scan_run.h"
#include "pipeline/scheduler.h"
#include "pipeline/sim/clearance.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/error.h"
#include "schemas/scene.h"
#include "stages/view_planner.h"
#include "stages/path_search.h"
#include "stages/stage_names.h"

namespace insitu {

/// Bad options are bad input (exit 2), found before anything is written.
inline void check_scan_options(const ScanOptions& options, const Scene& scene) {
  if (options.max_scans < 1) throw InputError("--max-scans", "--max-scans", "must be at least 1");
  const std::vector<std::string> planners = view_planner_names();
  if (std::find(planners.begin(), planners.end(), options.planner) == planners.end())
    throw InputError("", "--planner", "no planner named '" + options.planner + "'");
  if (options.modeling_stop_scans && *options.modeling_stop_scans < 0)
    throw InputError("", "--modeling-stop-scans", "must be at least 0 (0: never)");
  if (!(options.modeling_stop_fraction >= 0.0 && options.modeling_stop_fraction < 1.0))
    throw InputError("", "--modeling-stop-fraction", "must be in [0, 1)");
  if (!(options.min_view_fraction >= 0.0 && options.min_view_fraction < 1.0))
    throw InputError("", "--min-view-fraction", "must be in [0, 1)");
  if (!(options.second_tier_fraction >= 0.0 &&
        (options.second_tier_fraction == 0.0 ||
         options.second_tier_fraction < options.min_view_fraction)))
    throw InputError("", "--second-tier-fraction",
                     "must be 0 (off) or in (0, --min-view-fraction)");
  if (options.part_tier && options.planner != "torabi")
    throw InputError("", "--part-tier",
                     "applies to --planner torabi only (the paper's planner), not '" +
                         options.planner + "'");
  const ScanOptions defaults;
  const bool own_share = options.min_view_fraction != defaults.min_view_fraction;
  const bool own_second = options.second_tier_fraction != defaults.second_tier_fraction;
  if (options.planner != "torabi" && (own_share || own_second))
    throw InputError("", own_share ? "--min-view-fraction" : "--second-tier-fraction",
                     "applies to --planner torabi only (the paper's planner), not '" +
                         options.planner + "'");
  require_object_in_reach(scene);
}

inline std::filesystem::path prepare_out_dir(const std::filesystem::path& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir))
    throw InputError(out_dir.string(), "--out",
                     "cannot create the output folder" + (ec ? ": " + ec.message() : std::string()));
  return out_dir;
}

/// Safety along paths an external executor ran: the commanded path against the true scene, at
/// the same resolution the simulator checks its own motion (contract §4).
class PathSafety {
 public:
  explicit PathSafety(const Scene& scene) : clearance_(scene) {}
  void add(const std::vector<JointVector>& path_rad) {
    for_each_path_step(path_rad, kStepRad, [&](const JointVector& q) {
      const double d = clearance_.min_distance_m(q);
      safety_.min_clearance_m = std::min(safety_.min_clearance_m, d);
      safety_.collisions += d <= 0 ? 1 : 0;
      ++safety_.checked_configurations;
      return true;
    });
  }
  const SimSafety& safety() const { return safety_; }

 private:
  static constexpr double kStepRad = kPi / 180.0;
  TrueClearance clearance_;
  SimSafety safety_;
};

/// The arm and scanner a run drives: the built-in simulator, or a real arm's driver (whose
/// commanded paths are checked against the scene's shapes, where it has any).
struct RunExecutor {
  RunExecutor(const ScanOptions& options, const Scene& scene) {
    if (options.executor_command.empty()) {
      sim = std::make_unique<SimExecutor>(scene, options.seed);
      executor = sim.get();
      return;
    }
    external = std::make_unique<ExternalExecutor>(
        options.executor_command, scene.scanner,
        ExternalExecutorConfig{.timeout_s = options.executor_timeout_s});
    executor = external.get();
    if (!scene.objects.empty() || !scene.obstacles.empty()) path_safety.emplace(scene);
  }
  SimSafety safety() const {
    return sim ? sim->safety() : path_safety ? path_safety->safety() : SimSafety{};
  }

  std::unique_ptr<SimExecutor> sim;
  std::unique_ptr<ExternalExecutor> external;
  std::optional<PathSafety> path_safety;
  Executor* executor = nullptr;
};

/// The error of `X_used` (the scanner pose a scan was placed at) against the true pose, relative
/// to E_0 (the initial scan's world-to-model map, X_used_0 X_true_0^-1), at the point c_W: see
/// ScanRecord::PoseError.
inline ScanRecord::PoseError relative_pose_error(const Pose& X_used, const Pose& X_true,
                                          const Pose& E_0, const Eigen::Vector3d& c_W) {
  const Pose relative = X_used * X_true.inverse() * E_0.inverse();
  return {(relative * c_W - c_W).norm(), Eigen::AngleAxisd(relative.linear()).angle()};
}

/// An iteration's compute, ms: the wall time of its run but for the robot's own (the motion
/// and the scan, which nothing runs beside). Its stages overlap where the data allow, so this
/// is less than the sum of their stage_ms.
inline double compute_wall_ms(const RunResult& run) {
  if (run.timings.empty()) return 0.0;
  double start_ms = run.timings.front().start_ms, end_ms = run.timings.front().end_ms;
  double robot_ms = 0.0;
  for (const StageTiming& t : run.timings) {
    start_ms = std::min(start_ms, t.start_ms);
    end_ms = std::max(end_ms, t.end_ms);
    if (!is_compute_stage(t.name)) robot_ms += t.wall_ms;
  }
  return end_ms - start_ms - robot_ms;
}

/// Where the simulator knows the truth: each scan's pose errors, relative to the initial scan
/// (whose reported pose defines the model's frame), and the model's coverage.
class TruthObserver {
 public:
  TruthObserver(const Scene& scene, const SimExecutor* sim, Parallelism parallelism)
      : scene_(scene), sim_(sim) {
    if (scene.objects.empty()) return;
    const World& world = sim ? sim->world() : own_world_.emplace(scene);
    evaluator_.emplace(scene, world, EvaluateConfig{}, parallelism);
  }
  ModelEvaluator* evaluator() { return evaluator_ ? &*evaluator_ : nullptr; }
  const World* world() const { return sim_ ? &sim_->world() : own_world_ ? &*own_world_ : nullptr; }

  /// After scan `entry` was perceived (reported at `X_reported`); `earlier` are the entries of
  /// the scans before it, whose final errors the multi-view refinement may have changed.
  /// `with_poses`: the live simulator's truth is known (not for replayed scans).
  void observe(const Pose& X_reported, const Perception& perception, bool with_poses,
               ScanRecord* entry, std::vector<ScanRecord>* earlier) {
    if (sim_ && with_poses) {
      const Pose X_true = sim_->scanner_pose(sim_->true_configuration());
      const Pose& X_used = perception.registered_X_WS();
      if (!E_0_) E_0_ = X_used * X_true.inverse();
      const Eigen::Vector3d c_W = scene_.object_bbox.center();
      entry->reported_error = relative_pose_error(X_reported, X_true, *E_0_, c_W);
      entry->registration_error = relative_pose_error(X_used, X_true, *E_0_, c_W);
      true_X_WS_.resize(static_cast<std::size_t>(entry->index) + 1);
      true_X_WS_[static_cast<std::size_t>(entry->index)] = X_true;
      // The multi-view refinement (if on) has moved the earlier views too: their final errors.
      const MultiViewRefinement& views = perception.views();
      for (std::size_t k = 0; k < views.size(); ++k) {
        const auto i = static_cast<std::size_t>(views.scan_index(k));
        if (i >= true_X_WS_.size() || !true_X_WS_[i]) continue;
        ScanRecord& record = i == static_cast<std::size_t>(entry->index) ? *entry : earlier->at(i);
        record.final_error = relative_pose_error(views.pose(k), *true_X_WS_[i], *E_0_, c_W);
      }
    }
    if (evaluator_) entry->coverage = evaluator_->evaluate(perception.model()).coverage;
  }

 private:
  const Scene& scene_;
  const SimExecutor* sim_;
  std::optional<World> own_world_;
  std::optional<ModelEvaluator> evaluator_;
  std::optional<Pose> E_0_;
  std::vector<std::optional<Pose>> true_X_WS_;  // by scan index
};


}  // namespace insitu
