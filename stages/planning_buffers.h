#pragma once
/// @file
/// The buffers between the planning stages of one iteration (Torabi & Gupta 2012, section 4.3
/// and Fig. 5):
///
///   targets, map, visited_views --nbv--> views --view_configs--> view_configs
///   map, robot_state, view_configs --roadmap_update--> roadmap
///   views, view_configs, roadmap, robot_state --path_search--> plan
///   plan, view_configs, roadmap, map, robot_state --explore--> exploration

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kernels/arm_map_check.h"
#include "schemas/config_status.h"
#include "schemas/robot_config.h"
#include "schemas/view_tensor.h"
#include "stages/sbic_prm.h"

namespace insitu {

/// The modeling NBV's ranking, best first: for the paper's planner the viewpoints that see more
/// than the configured share of the targets (kernels/view_selection.h select_viewpoints); for the
/// others of stages/view_planner.h their own ranking.
struct ViewCandidates {
  std::vector<Viewpoint> views;
  /// The planner's score of each view (same size as views), for planners that rank by a score
  /// other than the votes (the volumetric gains); empty for the paper's planner.
  std::vector<double> scores;
  std::size_t targets = 0;       ///< the target count they were voted for by
  std::uint32_t best_votes = 0;  ///< votes of the best viewpoint, qualifying or not
};

/// The flat indices (ViewTensor::index) of the viewpoints already scanned from: the NBV does
/// not offer them again (their targets that are still there could not be seen from them).
struct VisitedViews {
  std::vector<std::size_t> flat_indices;  ///< sorted ascending
};

/// One modeling view configuration: an IK solution of a candidate viewpoint at one roll.
struct ViewConfig {
  int view = 0;         ///< index into ViewCandidates::views
  int roll = 0;         ///< roll index (kernels/view_configs.h)
  JointVector q_rad{};  ///< joint angles, radians
  ConfigCheck check;    ///< status against the map (with the arm's safety margin)
};

/// The view configurations of the candidates that view_configs examined, in candidate order
/// (candidate, roll, IK branch).
struct ViewConfigSet {
  std::vector<ViewConfig> configs;
  std::size_t views_examined = 0;  ///< candidates whose configurations are listed
};

/// How many of a ViewConfigSet's configurations have each status against the map.
struct ConfigStatusCounts {
  std::size_t free = 0, unknown = 0, in_collision = 0;
};
inline ConfigStatusCounts count_statuses(const ViewConfigSet& set) {
  ConfigStatusCounts n;
  for (const ViewConfig& c : set.configs) {
    n.free += c.check.status == ConfigStatus::kFree ? 1 : 0;
    n.unknown += c.check.status == ConfigStatus::kUnknown ? 1 : 0;
    n.in_collision += c.check.status == ConfigStatus::kCollision ? 1 : 0;
  }
  return n;
}

/// Where the robot is: its reported joint angles and the roadmap node it stands on (the goal
/// of the path it last executed; -1 before the roadmap exists or after a failed motion).
struct RobotState {
  JointVector q_rad{};
  /// The roadmap node the arm stands on (-1: none, e.g. the start or an aimed view).
  int node = -1;
  /// With node -1, the node the arm's last motion left the roadmap from (-1: none): the
  /// roadmap joins the arm's configuration to it by that motion's edge.
  int via_node = -1;
};

/// Where one run of the roadmap_update stage spent its time, ms.
struct RoadmapPhases {
  /// SBIC-PRM's build (the first run) or its incremental update: re-checking L_u, the unknown
  /// edges whose witness changed and the free ones near voxels that turned occupied.
  double prm_ms = 0.0;
  /// Adding the robot's configuration and the free view configurations as nodes, with the
  /// checks of their edges.
  double goal_nodes_ms = 0.0;
  /// The bridge samples toward free view configurations the robot cannot reach yet.
  double bridges_ms = 0.0;
  /// The tree searches toward those the roadmap still does not connect.
  double connect_ms = 0.0;
};

/// The SBIC-PRM roadmap, persistent across iterations (roadmap_update builds it on its first
/// run and updates it incrementally after).
struct Roadmap {
  std::shared_ptr<SbicPrm> prm;  // shared: buffers must be copyable (std::any)
  int robot_node = -1;   ///< the node of RobotState after this iteration's update
  /// The node of each entry of ViewConfigSet::configs (-1: not free, or not added).
  std::vector<int> view_config_nodes;
  RoadmapStats last;     ///< what the last build or update did
  RoadmapPhases phases;  ///< where the last run's time went
  /// robot_node is the node the arm escapes to (RoadmapStageConfig::escape_candidates): its
  /// configuration was not free with the safety margin.
  bool escaped = false;
  /// Free view configurations the last run's tree searches joined to the robot's component.
  int connected_goals = 0;
  /// For the first free view configurations the roadmap does not connect: the paths to them
  /// through free and unknown space that the arm would most likely take once that space is
  /// known (RoadmapStageConfig::connect_goals); never executed.
  std::vector<std::vector<JointVector>> likely_paths;
  bool built = false;
  /// The status oracle over the current map that the roadmap was updated with (owned by the
  /// roadmap_update stage), for checking a path again before it is executed.
  const ConfigOracle* oracle = nullptr;
};

enum class PlanKind : std::uint8_t { kNone = 0, kModeling = 1, kExploration = 2 };
const char* to_string(PlanKind kind);

/// A path to the next view: the configurations to move through (first = the reported current
/// configuration), straight lines in joint space between them, each checked free in the map.
struct Plan {
  PlanKind kind = PlanKind::kNone;
  std::vector<JointVector> path_rad;
  double length_rad = 0.0;
  int goal_node = -1;
  JointVector goal_rad{};
  /// Modeling: the viewpoint (index into ViewCandidates::views) and its votes.
  int view = -1;
  std::uint32_t votes = 0;
  std::size_t flat_index = 0;
  /// Exploration: the expected gain of the chosen view (kernels/exploration_gain.h).
  double gain = 0.0;
  /// Exploration: the roadmap node the path ends at or, for a view aimed from a node by a
  /// wrist motion (goal_node -1), the node it leaves the roadmap from.
  int via_node = -1;
  /// The explore stage's measure of the last exploration scan, made once its scan is in the
  /// map: the same weighted sum as its expected gain, over the listed voxels that are no
  /// longer unknown (set in the iteration after that scan, whatever this plan is).
  std::optional<double> last_realised_gain;
  /// Q_um: the indices (into ViewConfigSet::configs) of the unknown modeling view
  /// configurations met while walking the candidates.
  std::vector<int> unknown_configs;
  /// The free modeling view configurations the roadmap does not connect to the robot (indices
  /// into ViewConfigSet::configs).
  std::vector<int> unconnected_configs;
  std::string detail;  ///< a sentence: what was chosen, or why nothing was
};

}  // namespace insitu
