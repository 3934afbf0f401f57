#pragma once
/// @file
/// The executor as stages of the iteration DAG: `move` executes the planned path, `scan` takes
/// the range image where the arm then stands. Both drive an Executor (stages/executor.h): the
/// simulator or a real arm's driver.

#include <optional>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/executor.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// The path the planners chose for this iteration (buffer "path"): configurations, radians,
/// the first the current reported one. Empty: stay where the arm is.
struct PlannedPath {
  std::vector<JointVector> waypoints_rad;
  /// No view to go to: the arm neither moves nor scans in this iteration.
  bool stop = false;
};

/// Whether `reported_rad` is within `tolerance_rad` of `expected_rad` on every joint (NaN is
/// beyond any tolerance).
bool within_tolerance(const JointVector& expected_rad, const JointVector& reported_rad,
                      double tolerance_rad);

/// @system MoveStage
/// reads:  "path"   (PlannedPath; skipped when it says stop)
/// writes: "motion" (MotionResult)
/// Times the path under `limits` (the arm's, at its speed scale: kernels/joint_trajectory.h)
/// and hands the executor the timed path.
class MoveStage final : public Stage {
 public:
  MoveStage(Executor& executor, const JointRateLimits& limits)
      : executor_(&executor), limits_(limits) {}
  std::string name() const override { return stage_name::kMove; }
  std::vector<std::string> reads() const override { return buffer_names(buffer::kPath); }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kMotion); }
  bool should_run(const BufferStore& buffers) const override {
    return !buffers.get(buffer::kPath).stop;
  }
  void run(BufferStore& buffers) override;

 private:
  Executor* executor_;
  JointRateLimits limits_;
};

/// @system ScanStage
/// reads:  "motion" (MotionResult), "path" (PlannedPath)
/// writes: "taken"  (Scan: as the executor gave it), its index from the ScanStage's own counter
///         "scan"   (Scan: the same as a dataset holds it, as_recorded() with `range_scale_m`,
///                  which is what perception reads, so that `process` of the run's dataset
///                  gives the same model)
/// A scan is taken only after a completed motion that ended where the path does (within
/// `tolerance_rad` on every joint): the stage is skipped otherwise, and the loop reports why.
class ScanStage final : public Stage {
 public:
  ScanStage(Executor& executor, int first_index, double tolerance_rad, double range_scale_m)
      : executor_(&executor),
        next_index_(first_index),
        tolerance_rad_(tolerance_rad),
        range_scale_m_(range_scale_m) {}
  std::string name() const override { return stage_name::kScan; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kMotion, buffer::kPath);
  }
  std::vector<std::string> writes() const override {
    return buffer_names(buffer::kTaken, buffer::kScan);
  }
  bool should_run(const BufferStore& buffers) const override;
  void run(BufferStore& buffers) override;
  /// After the arm's base moved: every scan's reported pose is taken as X_correction_W times
  /// what the executor reports (the station's registration, ScanLoop::set_station()), and the
  /// next scan alone carries `placement` (Scan::placement; nullopt: none).
  void set_station(const Pose& X_correction_W, std::optional<BasePlacement> placement) {
    X_correction_W_ = X_correction_W;
    moved_ = true;
    placement_ = std::move(placement);
  }

 private:
  Executor* executor_;
  Pose X_correction_W_ = Pose::Identity();
  bool moved_ = false;  // the base was moved: X_correction_W_ applies
  std::optional<BasePlacement> placement_;
  int next_index_;
  double tolerance_rad_;
  double range_scale_m_;
};

}  // namespace insitu
