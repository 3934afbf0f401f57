#pragma once
/// @file
/// PathSearchStage ("path_search"): the modeling view the robot can reach (Torabi & Gupta 2012,
/// section 4.3). Walks the candidate viewpoints best first and, for each, its view
/// configurations; the first free configuration the roadmap connects to the robot's node is the
/// goal, and the shortest roadmap path to it, checked again against the current map, is the
/// plan. Unknown configurations met on the way are Q_um, for the exploration planner.
///
/// @stage path_search
///   reads:  views (ViewCandidates), view_configs (ViewConfigSet), roadmap (Roadmap),
///           robot_state (RobotState)
///   writes: plan (Plan)

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// Calls fn(q) for every configuration along `path_rad` (straight joint-space segments, steps
/// of at most max_step_rad on every joint), the first one excluded, each segment's end included;
/// stops early when fn returns false. Returns whether it went to the end.
template <class Fn>
bool for_each_path_step(const std::vector<JointVector>& path_rad, double max_step_rad, Fn&& fn) {
  for (std::size_t i = 1; i < path_rad.size(); ++i) {
    const JointVector& a = path_rad[i - 1];
    const JointVector& b = path_rad[i];
    double longest = 0;
    for (int j = 0; j < 6; ++j) longest = std::max(longest, std::abs(b[j] - a[j]));
    const int steps = std::max(1, static_cast<int>(std::ceil(longest / max_step_rad)));
    for (int s = 1; s <= steps; ++s) {
      const double t = static_cast<double>(s) / steps;
      JointVector q;
      for (int j = 0; j < 6; ++j) q[j] = a[j] + (b[j] - a[j]) * t;
      if (!fn(q)) return false;
    }
  }
  return true;
}

/// Whether every configuration along `path_rad` (straight joint-space segments, steps of at
/// most max_step_rad on every joint, both ends included) is free for `oracle`.
bool path_is_free(const std::vector<JointVector>& path_rad, const ConfigOracle& oracle,
                  double max_step_rad);

/// The plan's path from the robot's reported configuration along the roadmap path `nodes`: the
/// reported configuration first (it differs from the node's by the joint noise), then the
/// nodes' configurations.
std::vector<JointVector> path_from_robot(const JointVector& reported_rad,
                                         const std::vector<JointVector>& waypoints_rad);

/// Which reachable modeling view path_search takes.
enum class ViewOrder : std::uint8_t {
  /// The paper's: the candidate with the most votes that the arm can reach (Torabi & Gupta
  /// 2012, section 4.3).
  kPaper,
  /// The most votes per second of robot time: among the first max_weighed reachable view
  /// configurations (walked in the paper's order, so all of them clear the 15% rule), the one
  /// with the largest utility
  ///
  ///     u = votes / (T_move + T_scan),
  ///
  /// votes the targets the viewpoint was voted for by, T_move the time of the roadmap path to it
  /// under the arm's limits (kernels/joint_trajectory.h; before the simplify stage shortens it,
  /// so an upper bound of what the arm will take), T_scan the scanner's scan time. Ties go to
  /// the earlier one (more votes). A near view that sees fewer targets wins over a far one when
  /// it gathers them faster.
  kTravel,
};

/// "paper" or "travel"; false for another name.
bool view_order_from_name(const std::string& name, ViewOrder* out);
const char* to_string(ViewOrder order);

struct PathSearchConfig {
  /// Q_um is capped at this many configurations (the best candidates' first).
  std::size_t max_unknown_configs = 256;
  ViewOrder order = ViewOrder::kPaper;
  /// kTravel: how many reachable view configurations are weighed, >= 1.
  std::size_t max_weighed = 16;
  /// kTravel: the arm's limits at its speed scale (RobotConfig::scaled_rate_limits()) and the
  /// scanner's scan time, seconds.
  JointRateLimits limits = RobotConfig::default_rate_limits();
  double scan_time_s = 1.0;
};

class PathSearchStage final : public Stage {
 public:
  explicit PathSearchStage(PathSearchConfig config = {}) : config_(config) {}

  std::string name() const override { return stage_name::kPathSearch; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kViews, buffer::kViewConfigs, buffer::kRoadmap,
                        buffer::kRobotState);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kPlan); }
  void run(BufferStore& buffers) override;

 private:
  PathSearchConfig config_;
};

}  // namespace insitu
