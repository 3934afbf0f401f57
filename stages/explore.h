#pragma once
/// @file
/// ExploreStage ("explore"): the MER exploration view of the paper (Torabi & Gupta 2012,
/// section 4.2, Algorithm 3). When no modeling view is reachable, every node of the roadmap
/// component the robot stands in is scored by the expected number of the unknown voxels of the
/// unknown modeling view configurations Q_um that a scan from there would observe
/// (kernels/exploration_gain.h gives the formula); the best node is the exploration view, if
/// its gain clears a threshold.
///
/// Past the paper (ExploreConfig; paper_exploration() turns it all off, `--exploration paper`):
///  - Q_um's configurations are joined by the unknown configurations along the roadmap's
///    likely paths to the free view configurations it cannot connect (Roadmap::likely_paths):
///    what keeps a free modeling view unreachable is the unknown space between;
///  - focused weights: each configuration (and each likely path, as path_weight of them)
///    counts once in all, spread over its unknown voxels, so the gain is the expected number
///    of configurations resolved rather than of voxels observed;
///  - besides the nodes, views aimed at the heaviest clusters of those voxels by turning the
///    wrist at nearby reachable nodes (kernels/wrist_aim.h);
///  - after each exploration scan the stage measures what it realised (the same weighted sum
///    over the listed voxels no longer unknown; Plan::last_realised_gain, report.json's
///    exploration_realised_gain); a view that realised less than min_realised_fraction of its
///    expected gain is not chosen again, and max_unpaid_scans such scans in a row (no
///    modeling scan between) end exploration: no further progress, with the reason;
///  - no exploration view is taken twice (repeat_distance_m, repeat_angle_rad).
/// A listed voxel that a chosen view was expected to see and that stayed unknown (most likely
/// hidden by the arm itself, which the gain does not model) loses weight (miss_discount).
/// Unknown space is never free for motion: every path is checked in the map before it is
/// executed, the aimed views' wrist motions included.
///
/// @stage explore
///   reads:  plan (Plan), view_configs (ViewConfigSet), roadmap (Roadmap), map (VoxelGrid),
///           robot_state (RobotState)
///   writes: exploration (Plan; with last_realised_gain whatever the plan)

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
  /// The same with `focused` weights (a share of one configuration).
  double min_focused_gain = 0.05;
  /// The unknown roadmap samples nearest each unconnected free view configuration that are
  /// explored for it.
  std::size_t samples_per_goal = 16;
  /// Best nodes tried at most whose roadmap path the current map no longer calls free.
  int max_stale_paths = 64;
  /// A listed voxel that a chosen exploration view was expected to see (P_see >= 0.5) but that
  /// stayed unknown is, most likely, hidden by the arm itself (which the gain does not model):
  /// its weight is multiplied by this after each such miss, in [0, 1].
  double miss_discount = 0.5;
  /// The unknown configurations along the roadmap's likely paths (Roadmap::likely_paths), at
  /// steps of at most path_step_rad on every joint, join Q_um's configurations.
  double path_step_rad = 0.1;
  /// With `focused` weights, what one such path counts, in configurations of Q_um: its end is
  /// free already, so knowing the path gives a modeling view.
  double path_weight = 8.0;
  /// Aimed views: for each of the aim_clusters heaviest clusters of the listed voxels (blocks
  /// of 8^3 voxels, at their weighted centre), the aim_nodes reachable nodes nearest the robot
  /// in joint space whose scanner is aim_min_range_m to aim_max_range_m from the cluster, with
  /// the wrist turned to look at it (kernels/wrist_aim.h), join the candidates; the path is
  /// the roadmap's to the node and then the wrist motion, checked like any other. 0: the
  /// roadmap's nodes alone (the paper's candidates).
  std::size_t aim_clusters = 4;
  std::size_t aim_nodes = 24;
  double aim_min_range_m = 0.25;
  double aim_max_range_m = 1.2;
  /// An exploration scan that observed less than this share of its expected gain did not pay:
  /// its view (and any within ban_radius_rad of it, joint-space L2) is not chosen again.
  double min_realised_fraction = 0.2;
  double ban_radius_rad = 0.05;
  /// No exploration view is taken again: a candidate whose scanner is within repeat_distance_m
  /// of an earlier exploration view's and looks within repeat_angle_rad of its direction is
  /// skipped (it would see what that scan saw). Off: repeat_distance_m < 0.
  double repeat_distance_m = 0.05;
  double repeat_angle_rad = deg_to_rad(15.0);
  /// After this many exploration scans in a row that did not pay (no modeling scan between),
  /// exploration stops: no further progress. 0: never.
  int max_unpaid_scans = 4;
  /// The voxels' weights: false, the paper's (each configuration of Q_um counts each unknown
  /// voxel its body meets once: the gain is the expected number of those voxels observed);
  /// true, each configuration counts 1 spread evenly over its unknown voxels (the gain is the
  /// expected share of the configurations resolved, so nearly resolved ones come first).
  bool focused = true;
};

/// `config` with everything past the paper's Algorithm 3 off: no aimed views, the paper's
/// weights, no bans or repeat rule, and no stop when exploration stops paying. The likely
/// paths are the roadmap's (pipeline/planning.h's with_paper_exploration() turns off both).
ExploreConfig paper_exploration(ExploreConfig config);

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
  struct Candidate {
    int node = -1;         ///< the roadmap node reached (aimed: left from)
    JointVector q_rad{};   ///< the view's configuration
    bool aimed = false;
  };
  /// Appends the aimed views of ExploreConfig::aim_clusters to candidates_ and their scanner
  /// poses to poses_ (which hold the node candidates' already); returns how many.
  std::size_t add_aimed_candidates(const VoxelGrid& map, const JointVector& robot_q);
  /// The scanner frame in the world at q_rad.
  Pose scanner_pose(const JointVector& q_rad) const;
  /// Banned (min_realised_fraction), or a repeat of an earlier exploration view.
  bool is_banned(const JointVector& q_rad, const Pose& X_WS) const;

  std::vector<Candidate> candidates_;
  std::vector<std::pair<std::uint32_t, float>> pairs_;
  std::vector<int> target_group_;
  std::vector<double> group_weight_;
  std::vector<std::uint32_t> group_voxels_;
  // The voxels the last chosen view was expected to see, and each voxel's misses so far.
  std::vector<std::uint32_t> expected_;
  std::vector<std::uint8_t> misses_;
  // The last chosen view's listed voxels and weights, expected gain and configuration; the
  // views that did not pay; the exploration scans in a row that did not.
  std::vector<std::uint32_t> last_voxels_;
  std::vector<float> last_weights_;
  double last_expected_ = 0.0;
  JointVector last_goal_{};
  std::vector<JointVector> banned_;
  std::vector<Pose> taken_;
  int unpaid_ = 0;
};

}  // namespace insitu
