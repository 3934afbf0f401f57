#pragma once
/// @file
/// The executor as stages of the iteration DAG: `move` executes the planned path, `scan` takes
/// the range image where the arm then stands. Both drive an Executor (stages/executor.h): the
/// simulator or a real arm's driver.

#include <string>
#include <vector>

#include "stages/executor.h"
#include "stages/stage.h"

namespace insitu {

/// The path the planners chose for this iteration (buffer "path"): configurations, radians,
/// the first the current reported one. Empty: stay where the arm is.
struct PlannedPath {
  std::vector<JointVector> waypoints_rad;
};

/// @system MoveStage
/// reads:  "path"   (PlannedPath)
/// writes: "motion" (MotionResult)
class MoveStage final : public Stage {
 public:
  explicit MoveStage(Executor& executor) : executor_(&executor) {}
  std::string name() const override { return "move"; }
  std::vector<std::string> reads() const override { return {"path"}; }
  std::vector<std::string> writes() const override { return {"motion"}; }
  void run(BufferStore& buffers) override;

 private:
  Executor* executor_;
};

/// @system ScanStage
/// reads:  "motion" (MotionResult: a scan is taken only after a completed motion)
/// writes: "scan"   (Scan), its index from the ScanStage's own counter
class ScanStage final : public Stage {
 public:
  explicit ScanStage(Executor& executor, int first_index = 0)
      : executor_(&executor), next_index_(first_index) {}
  std::string name() const override { return "scan"; }
  std::vector<std::string> reads() const override { return {"motion"}; }
  std::vector<std::string> writes() const override { return {"scan"}; }
  void run(BufferStore& buffers) override;

 private:
  Executor* executor_;
  int next_index_;
};

}  // namespace insitu
