#include "pipeline/stations.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "kernels/ur_kinematics.h"
#include "stages/buffer_keys.h"
#include "stages/part_tier.h"
#include "stages/planning_buffers.h"

namespace insitu {

StationViews station_views(BufferStore& store, const TargetSet& targets,
                           const std::vector<Stage*>& stages) {
  run_for_targets(store, targets, stages);
  StationViews out;
  out.targets = targets.size();
  const ViewCandidates& views = store.get(buffer::kViews);
  const ViewConfigSet& configs = store.get(buffer::kViewConfigs);
  out.viewpoints = views.views.size();
  out.configurations = configs.configs.size();
  const ConfigStatusCounts counts = count_statuses(configs);
  out.free = counts.free;
  out.unknown = counts.unknown;
  out.in_collision = counts.in_collision;
  // Per viewpoint: 2 with a free configuration, 1 with an unknown one (and none free).
  std::vector<std::uint8_t> open(views.views.size(), 0);
  for (const ViewConfig& c : configs.configs) {
    std::uint8_t& o = open[static_cast<std::size_t>(c.view)];
    if (c.check.status == ConfigStatus::kFree) o = 2;
    if (c.check.status == ConfigStatus::kUnknown) o = std::max<std::uint8_t>(o, 1);
  }
  for (std::size_t v = 0; v < open.size(); ++v) {
    if (open[v] == 0) continue;
    out.best_open_votes = std::max(out.best_open_votes, views.views[v].votes);
    if (open[v] < 2) continue;
    ++out.free_viewpoints;
    out.best_free_votes = std::max(out.best_free_votes, views.views[v].votes);
  }
  return out;
}

namespace {

/// The clear station with the most votes by `votes` (ties: the lower number), or null.
template <class Votes>
const StationJudgement* best_by(const std::vector<StationJudgement>& judged, Votes votes) {
  const StationJudgement* best = nullptr;
  for (const StationJudgement& j : judged)
    if (j.views.home_clear && (!best || votes(j.views) > votes(best->views))) best = &j;
  return best;
}

}  // namespace

StationChoice choose_station(std::vector<StationJudgement> judged, std::uint32_t min_votes) {
  StationChoice out;
  const auto free_votes = [](const StationViews& v) { return v.best_free_votes; };
  const auto open_votes = [](const StationViews& v) { return v.best_open_votes; };
  const StationJudgement* by_free = best_by(judged, free_votes);
  const StationJudgement* by_open = best_by(judged, open_votes);
  const auto targets_left = [](const StationJudgement& j) {
    return " of the " + std::to_string(j.views.targets) + " targets left";
  };
  if (by_free && by_free->views.best_free_votes >= min_votes) {
    out.station = by_free->station;
    out.detail = "station " + std::to_string(by_free->station) + ": a free view there sees " +
                 std::to_string(by_free->views.best_free_votes) + targets_left(*by_free) + " (" +
                 std::to_string(by_free->views.free_viewpoints) + " viewpoints with a free view)";
  } else if (by_open && by_open->views.best_open_votes >= min_votes) {
    out.station = by_open->station;
    out.detail = "station " + std::to_string(by_open->station) + ": no station has a free view "
                 "that sees enough, but a view there in space still unknown sees " +
                 std::to_string(by_open->views.best_open_votes) + targets_left(*by_open) +
                 " (the arm explores there first)";
  } else if (by_open) {
    out.detail = "no station's views, free or in unknown space, see enough of the targets left "
                 "(best: station " + std::to_string(by_open->station) + ", " +
                 std::to_string(by_open->views.best_open_votes) + " targets; at least " +
                 std::to_string(min_votes) + " wanted)";
  } else {
    out.detail = judged.empty() ? "no station left to move to"
                                : "at every station left the arm's home body meets the map";
  }
  out.judged = std::move(judged);
  return out;
}

std::size_t model_points_in_view(const PointSet& model, const ScannerConfig& scanner,
                                 const Pose& X_WS, std::size_t max_points) {
  if (model.empty() || !model.has_normals()) return 0;
  const std::size_t step =
      std::max<std::size_t>(1, model.size() / std::max<std::size_t>(1, max_points));
  const Eigen::Vector3d eye = X_WS.translation();
  const Eigen::Vector3d axis = X_WS.linear().col(2);
  const double cos_half = std::cos(0.5 * scanner.fov_rad);
  const double cos_breakdown = std::cos(scanner.breakdown_angle_rad);
  std::size_t seen = 0;
  for (std::size_t i = 0; i < model.size(); i += step) {
    const auto k = static_cast<Eigen::Index>(i);
    const Eigen::Vector3d p = model.xyz().col(k).cast<double>();
    const Eigen::Vector3d n = model.normals().col(k).cast<double>();
    const Eigen::Vector3d to_eye = eye - p;
    const double range = to_eye.norm();
    if (range < scanner.min_range_m || range > scanner.max_range_m || range == 0.0) continue;
    const Eigen::Vector3d d = -to_eye / range;  // from the scanner to the point
    if (d.dot(axis) < cos_half || n.dot(-d) < cos_breakdown) continue;
    ++seen;
  }
  return seen;
}

std::vector<JointVector> station_scan_configs(const RobotConfig& robot,
                                              const ScannerConfig& scanner,
                                              const PointSet& model, const JointVector& home_rad,
                                              double wrist_rad, std::size_t count) {
  struct Candidate {
    JointVector q;
    std::size_t seen;
    Eigen::Vector3d axis;
  };
  std::vector<Candidate> candidates;
  const double step = deg_to_rad(30.0);
  const int turns = static_cast<int>(std::floor(wrist_rad / step + 1e-9));
  for (int a = -turns; a <= turns; ++a)
    for (int b = -turns; b <= turns; ++b) {
      JointVector q = home_rad;
      q[3] += a * step;
      q[4] += b * step;
      const auto within = [&](int j) {
        return q[j] >= robot.joint_limits[j].lo_rad && q[j] <= robot.joint_limits[j].hi_rad;
      };
      const bool inside = within(3) && within(4);
      if (!inside) continue;
      const Pose X_WS = robot.X_WB * forward_kinematics(robot, q) * scanner.X_FS;
      candidates.push_back({q, model_points_in_view(model, scanner, X_WS), X_WS.linear().col(2)});
    }
  // The most seen first; equal counts keep the grid's order (stable), so the choice is the
  // same on every platform.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& x, const Candidate& y) { return x.seen > y.seen; });
  std::vector<JointVector> out;
  std::vector<Eigen::Vector3d> axes;
  const double min_cos = std::cos(deg_to_rad(20.0));
  for (const Candidate& c : candidates) {
    if (out.size() >= count) break;
    if (std::any_of(axes.begin(), axes.end(),
                    [&](const Eigen::Vector3d& a) { return a.dot(c.axis) > min_cos; }))
      continue;
    out.push_back(c.q);
    axes.push_back(c.axis);
  }
  if (out.empty()) out.push_back(home_rad);
  return out;
}

}  // namespace insitu
