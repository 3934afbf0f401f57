#pragma once
/// @file
/// RoadmapStage ("roadmap_update"): SBIC-PRM's roadmap over the workspace map (Torabi & Gupta
/// 2012, section 4.1; stages/sbic_prm.h). The first run builds it; every later run re-checks,
/// incrementally, what the last scan may have changed. Then the robot's configuration and the
/// free modeling view configurations become nodes ("if it finds one, q_vm is added to the
/// roadmap", section 4.3), so that path_search is a pure query.
///
/// @stage roadmap_update (or its halves: roadmap_update, then roadmap_goals)
///   reads:  map (VoxelGrid), robot_state (RobotState), view_configs (ViewConfigSet)
///   writes: roadmap (Roadmap)

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kernels/arm_map_check.h"
#include "kernels/parallel.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"
#include "stages/sbic_prm.h"
#include "stages/stage.h"
#include "stages/stage_names.h"
#include "stages/tree_connect.h"

namespace insitu {

/// ConfigOracle over the map: the status of the arm's capsules (with the safety margin) from
/// an ArmMapChecker; a witness changed when its voxel is no longer unknown.
///
/// Cells (ConfigOracle): cubes of kCellVoxels^3 voxels of the map, numbered x fastest over
/// the grid's cell dims. A configuration's cells are those its counted capsules' bounding boxes
/// (inflated by radius + margin + one voxel) overlap inside the grid: every voxel the body meets
/// lies in one. blocked_cells() is what set_blocked_cells() was last given.
class MapOracle final : public ConfigOracle {
 public:
  /// Cell edge in voxels: coarse enough that an edge's cell list stays short (tens of ids).
  static constexpr int kCellVoxels = 16;

  /// `checker` must outlive the oracle and be refreshed after every map update.
  MapOracle(const ArmMapChecker& checker, const RobotConfig& robot, const Pose& X_FS);
  ConfigCheck check(const JointVector& q_rad) const override {
    return checker_.check(robot_, X_FS_, q_rad);
  }
  bool witness_changed(const ConfigCheck& check) const override;
  ConfigCheck check_with_cells(const JointVector& q_rad,
                               std::vector<std::uint32_t>* cells) const override;
  /// check_with_cells(), without the full check when none of the body's inflated capsule boxes
  /// holds a voxel that note_turned_occupied() found turned occupied (then kFree).
  ConfigCheck recheck_with_cells(const JointVector& q_rad,
                                 std::vector<std::uint32_t>* cells) const override;
  const std::vector<std::uint32_t>& blocked_cells() const override { return blocked_; }
  /// The cells of the map voxels `was` (a previous copy of map().states(), same size) held
  /// free and the map now holds occupied, ascending; empty if the sizes differ.
  std::vector<std::uint32_t> cells_turned_occupied(std::span<const std::uint8_t> was) const;
  /// Notes the voxels that turned from free (in `was`) to occupied (now): blocked_cells()
  /// becomes their cells, and recheck_with_cells() counts them in a body's boxes.
  void note_turned_occupied(std::span<const std::uint8_t> was);
  const VoxelGrid& map() const { return checker_.map(); }
  const RobotConfig* robot() const { return &robot_; }
  const Pose& X_FS() const { return X_FS_; }

 private:
  std::uint32_t cell_of_voxel(const Eigen::Vector3i& ijk) const {
    const Eigen::Vector3i c = ijk / kCellVoxels;
    return static_cast<std::uint32_t>(c.x() + cell_dims_.x() * (c.y() + cell_dims_.y() * c.z()));
  }

  /// Appends the cells of the voxel box [lo, hi].
  void append_cells(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi,
                    std::vector<std::uint32_t>* cells) const;
  /// How many voxels of the box [lo, hi] turned occupied (note_turned_occupied()).
  std::uint32_t turned_in(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi) const;
  std::size_t sum_index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(sum_dims_.x()) *
               (static_cast<std::size_t>(y) + static_cast<std::size_t>(sum_dims_.y()) * z);
  }

  const ArmMapChecker& checker_;
  const RobotConfig& robot_;
  Pose X_FS_;
  Eigen::Vector3i cell_dims_ = Eigen::Vector3i::Zero();
  std::vector<std::uint32_t> blocked_;
  /// Summed-volume table of the voxels that turned occupied, (dims + 1)^3 entries; empty when
  /// none did.
  std::vector<std::uint32_t> turned_sum_;
  Eigen::Vector3i sum_dims_ = Eigen::Vector3i::Zero();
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
  /// Then, for the free view configurations the roadmap still does not connect that come before
  /// the first connected one in the planner's order (up to connect_goals of them a run): the
  /// likely path to it from the robot's node, found by a tree search through free and unknown
  /// configurations (stages/tree_connect.h, through_unknown) and kept from run to run while
  /// no part of it is known to collide. If it is known free by now, or a tree search within
  /// the known-free space finds another path, the path joins the roadmap
  /// (SbicPrm::add_path()); otherwise it is left in Roadmap::likely_paths for exploration to
  /// aim at. 0: off, the paper's roadmap alone.
  int connect_goals = 4;
  TreeConnectConfig connect;
  /// When the arm's own configuration is not free with the safety margin (the last scan saw a
  /// surface within the margin of its body), it may still leave: the nearest of this many
  /// roadmap nodes (joint-space L2) to which the straight motion is free for the arm's body
  /// without the margin becomes its node, the motion being the first of the next path. The
  /// body itself stands in space that is free (it is there), so this asks only that the map
  /// know no obstacle along the way. 0: off (the run stops: no path can start).
  int escape_candidates = 20;
};

/// The whole update as one stage: update_prm(), then add_goals(). An iteration's graph runs the
/// two halves as two stages (prm_stage(), goals_stage()), so that SBIC-PRM's update, which
/// needs only the map, runs beside the NBV vote, which needs only the targets.
class RoadmapStage final : public Stage {
 public:
  RoadmapStage(const RobotConfig& robot, const Pose& X_FS, RoadmapStageConfig config,
               Parallelism parallelism);
  ~RoadmapStage() override;

  std::string name() const override { return stage_name::kRoadmapUpdate; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kMap, buffer::kRobotState, buffer::kViewConfigs);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kRoadmap); }
  void run(BufferStore& buffers) override;

  /// SBIC-PRM's build (first call) or incremental update against the map: reads map,
  /// robot_state (the first build's local samples); writes roadmap (prm, oracle,
  /// phases.prm_ms, last).
  void update_prm(BufferStore& buffers);
  /// The robot's node, the free view configurations as nodes and the bridge samples toward
  /// those not connected yet: reads roadmap, robot_state, view_configs, map (the escape of
  /// RoadmapStageConfig::escape_candidates); writes roadmap.
  void add_goals(BufferStore& buffers);
  /// update_prm() as the stage "roadmap_update" and add_goals() as "roadmap_goals".
  Stage& prm_stage() { return prm_stage_; }
  Stage& goals_stage() { return goals_stage_; }

  /// The oracle of the last run (valid while the map buffer lives), for path validation.
  const ConfigOracle* oracle() const { return oracle_.get(); }

 private:
  std::vector<JointVector> local_samples(const JointVector& centre_rad) const;
  /// The tree searches of RoadmapStageConfig::connect_goals.
  void connect_goals(const ViewConfigSet& view_configs, Roadmap& roadmap);
  /// The arm's node has no edge (it stands where the roadmap has no nearby sample, e.g. at an
  /// aimed view after a resume rebuilt the roadmap): a tree search within the known-free
  /// space to the nearest connected nodes joins it (part of connect_goals).
  void join_isolated_robot(Roadmap& roadmap);
  /// RoadmapStageConfig::escape_candidates: the node the arm can leave to, or -1.
  int escape_node(const VoxelGrid& map, const JointVector& q_rad, const SbicPrm& prm) const;

  RobotConfig robot_;
  Pose X_FS_;
  RoadmapStageConfig config_;
  Parallelism parallelism_;
  std::unique_ptr<ArmMapChecker> checker_;
  std::unique_ptr<MapOracle> oracle_;
  const VoxelGrid* checked_map_ = nullptr;
  /// The map's states at the last run, to find the voxels that turned occupied since.
  std::vector<std::uint8_t> previous_states_;
  std::uint64_t runs_ = 0;

  class Half final : public Stage {
   public:
    Half(RoadmapStage& owner, bool goals) : owner_(&owner), goals_(goals) {}
    std::string name() const override {
      return goals_ ? stage_name::kRoadmapGoals : stage_name::kRoadmapUpdate;
    }
    std::vector<std::string> reads() const override {
      if (goals_)
        return buffer_names(buffer::kRoadmap, buffer::kRobotState, buffer::kViewConfigs,
                            buffer::kMap);
      return buffer_names(buffer::kMap, buffer::kRobotState);
    }
    std::vector<std::string> writes() const override { return buffer_names(buffer::kRoadmap); }
    void run(BufferStore& buffers) override {
      goals_ ? owner_->add_goals(buffers) : owner_->update_prm(buffers);
    }

   private:
    RoadmapStage* owner_;
    bool goals_;
  };
  Half prm_stage_{*this, false};
  Half goals_stage_{*this, true};
};

}  // namespace insitu
