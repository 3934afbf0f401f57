#pragma once
/// @file
/// RoadmapStage ("roadmap_update"): SBIC-PRM's roadmap over the workspace map (Torabi & Gupta
/// 2012, section 4.1; stages/sbic_prm.h). The first run builds it; every later run re-checks,
/// incrementally, what the last scan may have changed. Then the robot's configuration and the
/// free modeling view configurations become nodes ("if it finds one, q_vm is added to the
/// roadmap", section 4.3), so that path_search is a pure query.
///
/// @stage roadmap_update
///   reads:  map (VoxelGrid), robot_state (RobotState), view_configs (ViewConfigSet)
///   writes: roadmap (Roadmap)

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "kernels/arm_map_check.h"
#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "stages/planning_buffers.h"
#include "stages/sbic_prm.h"
#include "stages/stage.h"

namespace insitu {

/// ConfigOracle over the map: the status of the arm's capsules (with the safety margin) from
/// an ArmMapChecker; a witness changed when its voxel is no longer unknown.
class MapOracle final : public ConfigOracle {
 public:
  /// `checker` must outlive the oracle and be refreshed after every map update.
  MapOracle(const ArmMapChecker& checker, const RobotConfig& robot, const Pose& X_FS)
      : checker_(checker), robot_(robot), X_FS_(X_FS) {}
  ConfigCheck check(const JointVector& q_rad) const override {
    return checker_.check(robot_, X_FS_, q_rad);
  }
  bool witness_changed(const ConfigCheck& check) const override;
  const VoxelGrid& map() const { return checker_.map(); }
  const RobotConfig* robot() const { return &robot_; }
  const Pose& X_FS() const { return X_FS_; }

 private:
  const ArmMapChecker& checker_;
  const RobotConfig& robot_;
  Pose X_FS_;
};

struct RoadmapStageConfig {
  SbicPrmConfig prm;
  ArmMapCheckConfig check;
  /// Free view configurations added as nodes per run, at most (best candidates first).
  std::size_t max_goal_nodes = 48;
  /// Extra samples drawn uniformly in the box around the robot's first configuration
  /// (local_box_rad per joint, half-widths), added at the first build: the assumed initial
  /// free region, where uniform samples over all of C-space would almost never fall.
  int local_samples = 600;
  std::array<double, 6> local_box_rad = {0.26, 0.26, 0.26, 1.57, 1.57, 0.26};
  /// For each free view configuration the roadmap does not connect to the robot (up to
  /// bridge_goals of them a run), bridge_samples samples along the straight line from the
  /// robot's node to it, each joint perturbed by N(0, bridge_sigma_rad): where a path to it is
  /// most likely to run once the space there is known.
  int bridge_goals = 8;
  int bridge_samples = 12;
  double bridge_sigma_rad = 0.17;
};

class RoadmapStage final : public Stage {
 public:
  RoadmapStage(const RobotConfig& robot, const Pose& X_FS, RoadmapStageConfig config,
               Parallelism parallelism);
  ~RoadmapStage() override;

  std::string name() const override { return "roadmap_update"; }
  std::vector<std::string> reads() const override { return {"map", "robot_state", "view_configs"}; }
  std::vector<std::string> writes() const override { return {"roadmap"}; }
  void run(BufferStore& buffers) override;

  /// The oracle of the last run (valid while the map buffer lives), for path validation.
  const ConfigOracle* oracle() const { return oracle_.get(); }

 private:
  std::vector<JointVector> local_samples(const JointVector& centre_rad) const;

  RobotConfig robot_;
  Pose X_FS_;
  RoadmapStageConfig config_;
  Parallelism parallelism_;
  std::unique_ptr<ArmMapChecker> checker_;
  std::unique_ptr<MapOracle> oracle_;
  const VoxelGrid* checked_map_ = nullptr;
  std::uint64_t runs_ = 0;
};

}  // namespace insitu
