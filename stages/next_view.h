#pragma once
/// @file
/// NextViewStage ("next_view"): where the branches of an iteration's planning join. It takes the
/// modeling view if the first or the second tier found a reachable one, else the exploration
/// view, else nothing (no further progress is possible), and hands the path to the executor's
/// move stage. In the initial iteration no planner runs: the arm scans where it stands.
///
/// @stage next_view
///   reads:  iteration (IterationInput), plan (Plan), exploration (Plan),
///           second_tier (SecondTier); the last three optional (stage.h): not produced in the
///           initial iteration, or when the second tier is off
///   writes: path (PlannedPath), scan_origin (ScanOrigin: kind and viewpoint; the path length
///           is the record stage's), next_view (NextView)

#include <optional>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/executor_stages.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// What the loop tells an iteration before it runs (buffer "iteration").
struct IterationInput {
  /// The initial scan: no planning, no motion; the arm scans at its home configuration.
  bool initial = true;
};

/// The iteration's choice (buffer "next_view").
struct NextView {
  /// The chosen plan: kModeling, kExploration, or kNone (nothing to do; detail says why).
  /// Empty (kNone, no detail) in the initial iteration.
  Plan plan;
  bool initial = false;
  /// The second tier ran in this iteration (so a modeling view is one of its views).
  bool second_tier = false;
  /// The view came from the part tier (stages/part_tier.h).
  bool part_tier = false;
  /// The explore stage's realised gain of the last exploration scan (Plan::last_realised_gain).
  std::optional<double> last_realised_gain;
};

class NextViewStage final : public Stage {
 public:
  std::string name() const override { return stage_name::kNextView; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kIteration, buffer::kPlan, buffer::kExploration,
                        buffer::kSecondTier, buffer::kPartTier);
  }
  std::vector<std::string> optional_reads() const override {
    return buffer_names(buffer::kPlan, buffer::kExploration, buffer::kSecondTier,
                        buffer::kPartTier);
  }
  std::vector<std::string> writes() const override {
    return buffer_names(buffer::kPath, buffer::kScanOrigin, buffer::kNextView);
  }
  void run(BufferStore& buffers) override;
};

}  // namespace insitu
