#pragma once
/// @file
/// ExploreStage ("explore"): the MER exploration view of the paper (Torabi & Gupta 2012,
/// section 4.2, Algorithm 3). When no modeling view is reachable, every node of the roadmap
/// component the robot stands in is scored by the expected number of the unknown voxels of the
/// unknown modeling view configurations Q_um that a scan from there would observe
/// (kernels/exploration_gain.h gives the formula); the best node is the exploration view, if
/// its gain clears a threshold.
///
/// @stage explore
///   reads:  plan (Plan), view_configs (ViewConfigSet), roadmap (Roadmap), map (VoxelGrid),
///           robot_state (RobotState)
///   writes: exploration (Plan)

#include <cstdint>
#include <string>
#include <vector>

#include "kernels/exploration_gain.h"
#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "schemas/scanner_config.h"
#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct ExploreConfig {
  /// The arm's margin when listing the voxels Q_um's bodies meet, metres (the roadmap's).
  double margin_m = 0.03;
  /// p_occ of kernels/exploration_gain.h.
  double prior_occupancy = 0.1;
  /// "No further progress": the best node's expected gain must exceed this (voxels weighted by
  /// how many configurations of Q_um each one blocks).
  double min_gain = 1.0;
  /// The unknown roadmap samples nearest each unconnected free view configuration that are
  /// explored for it.
  std::size_t samples_per_goal = 16;
  /// Best nodes tried at most whose roadmap path the current map no longer calls free.
  int max_stale_paths = 64;
  /// A listed voxel that a chosen exploration view was expected to see (P_see >= 0.5) but that
  /// stayed unknown is, most likely, hidden by the arm itself (which the gain does not model):
  /// its weight is multiplied by this after each such miss, in [0, 1].
  double miss_discount = 0.5;
};

class ExploreStage final : public Stage {
 public:
  ExploreStage(const RobotConfig& robot, const ScannerConfig& scanner, ExploreConfig config,
               Parallelism parallelism);

  std::string name() const override { return stage_name::kExplore; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kPlan, buffer::kViewConfigs, buffer::kRoadmap, buffer::kMap,
                        buffer::kRobotState);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kExploration); }
  void run(BufferStore& buffers) override;

 private:
  RobotConfig robot_;
  Pose X_FS_;
  ExploreConfig config_;
  ExplorationGainConfig gain_config_;
  Parallelism parallelism_;
  ExplorationGain gain_;
  // Scratch, reused from run to run.
  std::vector<JointVector> targets_q_;
  std::vector<std::uint32_t> met_;
  std::vector<std::uint32_t> voxels_;
  std::vector<float> weights_;
  std::vector<int> nodes_;
  std::vector<Pose> poses_;
  std::vector<double> gains_;
  // The voxels the last chosen view was expected to see, and each voxel's misses so far.
  std::vector<std::uint32_t> expected_;
  std::vector<std::uint8_t> misses_;
};

}  // namespace insitu
