#pragma once
/// @file
/// ViewConfigStage ("view_configs"): the modeling view configurations of the candidate
/// viewpoints (Torabi & Gupta 2012, section 4.3): for each candidate, best first, the scanner
/// pose at num_rolls rolls, through the mount to the flange, every IK solution inside the joint
/// limits, and each one's SBIC-PRM status against the map (kernels/arm_map_check.h).
///
/// @stage view_configs
///   reads:  views (ViewCandidates), map (VoxelGrid)
///   writes: view_configs (ViewConfigSet)

#include <memory>
#include <string>
#include <vector>

#include "kernels/arm_map_check.h"
#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct ViewConfigStageConfig {
  /// Rolls sampled about the viewing axis (the field of view is a cone, so roll is free), >= 1.
  int num_rolls = 8;
  /// Candidates are walked best first until this many have a configuration that is not in
  /// collision, >= 1 (each gives up to 8 configurations a roll); the unreachable ones (out of the
  /// arm's reach, the far side of a large object) cost their IK only, the colliding ones their
  /// status checks.
  std::size_t max_views = 64;
  /// And at most this many configurations are examined in all.
  std::size_t max_configs = 32768;
  /// The arm's safety margin against the map, metres.
  ArmMapCheckConfig check;

  bool is_valid(std::string* error) const;
};

class ViewConfigStage final : public Stage {
 public:
  ViewConfigStage(const RobotConfig& robot, const Pose& X_FS, ViewConfigStageConfig config,
                  Parallelism parallelism);
  ~ViewConfigStage() override;

  std::string name() const override { return stage_name::kViewConfigs; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kViews, buffer::kMap);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kViewConfigs); }
  void run(BufferStore& buffers) override;

 private:
  static constexpr std::size_t kBatchViews = 32;

  RobotConfig robot_;
  Pose X_FS_;
  ViewConfigStageConfig config_;
  Parallelism parallelism_;
  std::unique_ptr<ArmMapChecker> checker_;  // over the "map" buffer, made on the first run
  const VoxelGrid* checked_map_ = nullptr;
  // Per viewpoint (flat index): 0 not tried yet, 1 has IK solutions, 2 has none. Reachability
  // does not depend on the map, so it is kept from run to run.
  std::vector<std::uint8_t> reachable_;
  std::vector<JointVector> scratch_q_;
  std::vector<int> scratch_roll_;
};

}  // namespace insitu
