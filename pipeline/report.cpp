#include "pipeline/report.h"

#include <algorithm>
#include <cmath>

#include "pipeline/stage_table.h"
#include "schemas/atomic_file.h"

namespace insitu {
namespace {

nlohmann::json vec_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json open_parts_json(const OpenParts& open) {
  nlohmann::json parts = nlohmann::json::array();
  for (const OpenPart& p : open.parts)
    parts.push_back({{"targets", p.members.size()},
                     {"given_up", p.given_up},
                     {"center", vec_json(p.center_W)},
                     {"min", vec_json(p.min_W)},
                     {"max", vec_json(p.max_W)},
                     {"normal", vec_json(p.normal_W)},
                     {"facing", p.facing},
                     {"reason", to_string(p.reason)},
                     {"viewpoints", p.views.viewpoints},
                     {"best_votes", p.views.best_votes},
                     {"configurations", p.views.configurations},
                     {"free", p.views.free},
                     {"unknown", p.views.unknown},
                     {"in_collision", p.views.in_collision},
                     {"unconnected", p.views.unconnected},
                     {"reachable_votes", p.views.reachable_votes},
                     {"detail", p.views.detail}});
  nlohmann::json uncovered = nlohmann::json::array();
  for (const UncoveredPart& u : open.uncovered) {
    nlohmann::json entry = {{"samples", u.samples},
                            {"share", u.share},
                            {"center", vec_json(u.center_W)},
                            {"facing", u.facing},
                            {"reason", to_string(u.reason)}};
    if (u.part >= 0) entry["part"] = u.part;
    uncovered.push_back(std::move(entry));
  }
  return {{"parts", parts},
          {"undiagnosed_parts", open.undiagnosed_parts},
          {"scattered_targets", open.scattered_targets},
          {"uncovered", uncovered},
          {"compute_ms", open.compute_ms}};
}

nlohmann::json base_json(const Pose& X_WB) {
  const Eigen::Vector3d x = X_WB.linear().col(0);
  return {{"xyz", vec_json(X_WB.translation())},
          {"yaw_deg", rad_to_deg(std::atan2(x.y(), x.x()))}};
}

nlohmann::json stations_json(const std::vector<StationRecord>& stations) {
  nlohmann::json out = nlohmann::json::array();
  for (const StationRecord& s : stations) {
    nlohmann::json entry = {{"station", s.station},
                            {"first_scan", s.first_scan},
                            {"scans", s.scans},
                            {"base_requested", base_json(s.X_WB_requested)},
                            {"base_reported", base_json(s.X_WB_reported)},
                            {"base_estimated", base_json(s.X_WB_estimated)}};
    if (s.X_WB_true) entry["base_true"] = base_json(*s.X_WB_true);
    if (!s.why.empty()) entry["why"] = s.why;
    if (!s.judged.empty()) {
      nlohmann::json judged = nlohmann::json::array();
      for (const StationJudgement& j : s.judged)
        judged.push_back({{"station", j.station},
                          {"best_free_votes", j.views.best_free_votes},
                          {"best_open_votes", j.views.best_open_votes},
                          {"free_viewpoints", j.views.free_viewpoints},
                          {"free", j.views.free},
                          {"unknown", j.views.unknown},
                          {"in_collision", j.views.in_collision},
                          {"home_clear", j.views.home_clear}});
      entry["judged"] = judged;
    }
    if (s.registration) {
      const StationSearch& r = *s.registration;
      entry["registration"] = {{"accepted", r.accepted},
                               {"detail", r.detail},
                               {"starts", r.starts},
                               {"converged", r.converged},
                               {"base_offset_m", r.base_offset_m},
                               {"base_yaw_deg", rad_to_deg(r.base_yaw_rad)}};
    }
    if (s.registration_error)
      entry["registration_error"] = {{"object_mm", s.registration_error->object_m * 1e3},
                                     {"rotation_deg",
                                      rad_to_deg(s.registration_error->rotation_rad)}};
    if (s.station > 0) {
      entry["return_path_rad"] = s.return_path_rad;
      entry["return_motion_s"] = s.return_motion_s;
      entry["relocation_s"] = s.relocation_s;
    }
    out.push_back(std::move(entry));
  }
  return out;
}

}  // namespace


const char* to_string(ScanKind kind) {
  switch (kind) {
    case ScanKind::kInitial: return "initial";
    case ScanKind::kModeling: return "modeling";
    case ScanKind::kExploration: return "exploration";
  }
  return "?";
}

const char* to_string(Termination termination) {
  switch (termination) {
    case Termination::kComplete: return "complete";
    case Termination::kNoProgress: return "no_progress";
    case Termination::kMaxScans: return "max_scans";
  }
  return "?";
}

namespace {

/// The median of `sorted` (ascending, not empty): the mean of the middle two for an even count.
double median_of_sorted(const std::vector<double>& sorted) {
  const std::size_t n = sorted.size();
  return n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
}

}  // namespace

RobotTime robot_time(const std::vector<ScanRecord>& scans) {
  RobotTime t;
  t.timed = !scans.empty();
  for (const ScanRecord& s : scans) {
    t.timed = t.timed && s.motion_s && s.scan_s;
    t.motion_s += s.motion_s.value_or(0.0);
    t.scan_s += s.scan_s.value_or(0.0);
  }
  return t;
}

nlohmann::ordered_json to_json(const RunReport& report) {
  using json = nlohmann::ordered_json;
  json scans = json::array();
  double total_path_rad = 0.0;
  int modeling = 0;
  int exploration = 0;
  // The worst registration error of the scans whose points joined the model (the model grew):
  // a scan that added nothing cannot have displaced any part of it.
  std::optional<double> worst_object_m, worst_rotation_rad;
  std::optional<double> worst_final_object_m, worst_final_rotation_rad;
  int model_points_before = 0;
  for (const ScanRecord& s : report.scans) {
    json joint_deg = json::array();
    for (double q : s.joint_rad) joint_deg.push_back(rad_to_deg(q));
    const auto pose_json = [](const Pose& X) {
      const Eigen::Vector3d t = X.translation();
      return json{{"xyz", {t.x(), t.y(), t.z()}}, {"quat_wxyz", quat_wxyz(X)}};
    };
    json record = {{"index", s.index},
                   {"kind", to_string(s.kind)},
                   {"joint_deg", joint_deg},
                   {"scanner_pose", pose_json(s.X_WS)},
                   {"model_pose", pose_json(s.model_X_WS)},
                   {"path_length_rad", s.path_length_rad},
                   {"targets", s.targets},
                   {"boundary_targets", s.boundary_targets},
                   {"model_points", s.model_points},
                   {"stage_ms", s.stage_ms}};
    if (s.motion_s) record["motion_s"] = *s.motion_s;
    if (s.scan_s) record["scan_s"] = *s.scan_s;
    if (s.coverage) record["coverage"] = *s.coverage;
    if (!s.registration.empty()) record["registration"] = s.registration;
    if (s.station > 0) record["station"] = s.station;
    const auto pose_error = [](const ScanRecord::PoseError& e) {
      return json{{"object_mm", e.object_m * 1e3}, {"rotation_deg", rad_to_deg(e.rotation_rad)}};
    };
    if (s.reported_error) record["reported_error"] = pose_error(*s.reported_error);
    if (s.registration_error) record["registration_error"] = pose_error(*s.registration_error);
    if (s.final_error) record["final_error"] = pose_error(*s.final_error);
    if (s.registration_error && s.model_points > model_points_before) {
      worst_object_m = std::max(worst_object_m.value_or(0.0), s.registration_error->object_m);
      worst_rotation_rad =
          std::max(worst_rotation_rad.value_or(0.0), s.registration_error->rotation_rad);
    }
    if (s.final_error && s.model_points > model_points_before) {
      worst_final_object_m = std::max(worst_final_object_m.value_or(0.0), s.final_error->object_m);
      worst_final_rotation_rad =
          std::max(worst_final_rotation_rad.value_or(0.0), s.final_error->rotation_rad);
    }
    model_points_before = s.model_points;
    if (s.view_votes) record["view_votes"] = *s.view_votes;
    if (s.view_targets) record["view_targets"] = *s.view_targets;
    if (s.view_tier) record["view_tier"] = *s.view_tier;
    if (s.view_gain) record["view_gain"] = *s.view_gain;
    if (s.exploration_gain) record["exploration_gain"] = *s.exploration_gain;
    if (s.exploration_realised_gain)
      record["exploration_realised_gain"] = *s.exploration_realised_gain;
    if (!s.why.empty()) record["why"] = s.why;
    scans.push_back(std::move(record));
    total_path_rad += s.path_length_rad;
    modeling += s.kind == ScanKind::kModeling ? 1 : 0;
    exploration += s.kind == ScanKind::kExploration ? 1 : 0;
  }
  json compute = json::object();
  if (!report.compute_ms.empty()) {
    std::vector<double> sorted = report.compute_ms;
    std::sort(sorted.begin(), sorted.end());
    compute = {{"iterations", sorted.size()},
               {"median_ms", median_of_sorted(sorted)},
               {"max_ms", sorted.back()}};
  }
  json roadmap = json::object();
  if (!report.roadmap_ms.empty()) {
    // The median and maximum over the updates (every entry but the first, the build).
    const auto summarise = [&](const char* median_key, const char* max_key, auto&& ms_of) {
      std::vector<double> updates;
      for (std::size_t i = 1; i < report.roadmap_ms.size(); ++i) updates.push_back(ms_of(i));
      if (updates.empty()) return;
      std::sort(updates.begin(), updates.end());
      roadmap[median_key] = median_of_sorted(updates);
      if (max_key != nullptr) roadmap[max_key] = updates.back();
    };
    roadmap["build_ms"] = report.roadmap_ms.front();
    roadmap["updates"] = report.roadmap_ms.size() - 1;
    summarise("update_median_ms", "update_max_ms", [&](std::size_t i) { return report.roadmap_ms[i]; });
    if (report.roadmap_phases.size() == report.roadmap_ms.size()) {
      const std::vector<RoadmapPhases>& phases = report.roadmap_phases;
      roadmap["sbic_build_ms"] = phases.front().prm_ms;
      summarise("sbic_update_median_ms", "sbic_update_max_ms", [&](std::size_t i) { return phases[i].prm_ms; });
      summarise("goal_nodes_median_ms", nullptr, [&](std::size_t i) { return phases[i].goal_nodes_ms; });
      summarise("bridges_median_ms", nullptr, [&](std::size_t i) { return phases[i].bridges_ms; });
    }
  }
  json faults = json::array();
  for (const FaultRecord& f : report.faults)
    faults.push_back({{"kind", f.kind}, {"scan", f.scan}, {"action", f.action}, {"detail", f.detail}});
  json totals = {{"scans", report.scans.size()},
                 {"modeling_scans", modeling},
                 {"exploration_scans", exploration},
                 {"wall_s", report.wall_s},
                 {"path_length_rad", total_path_rad},
                 {"compute", compute},
                 {"roadmap", roadmap}};
  if (const RobotTime robot = robot_time(report.scans); robot.timed) {
    totals["motion_s"] = robot.motion_s;
    totals["scan_s"] = robot.scan_s;
    totals["robot_time_s"] = robot.motion_s + robot.scan_s;
  }
  if (worst_object_m)
    totals["max_registration_error"] = {{"object_mm", *worst_object_m * 1e3},
                                        {"rotation_deg", rad_to_deg(*worst_rotation_rad)}};
  if (worst_final_object_m)
    totals["max_final_error"] = {{"object_mm", *worst_final_object_m * 1e3},
                                 {"rotation_deg", rad_to_deg(*worst_final_rotation_rad)}};
  json out = {{"scene", report.scene},
              {"planner", report.planner},
              {"seed", report.seed},
              {"termination", to_string(report.termination)},
              {"termination_detail", report.termination_detail},
              {"scans", scans},
              {"safety",
               {{"collisions", report.safety.collisions},
                {"min_clearance_m", report.safety.min_clearance_m},
                {"checked_configurations", report.checked_configurations}}},
              {"totals", totals},
              {"table1", table1_json(table1(report))},
              {"faults", faults}};
  if (report.resumed_scans) out["resumed_scans"] = *report.resumed_scans;
  if (report.baseline) out["baseline"] = true;
  out["targets_rule"] = report.targets_rule;
  if (report.open_parts) out["open_parts"] = open_parts_json(*report.open_parts);
  if (!report.stations.empty()) {
    out["stations"] = stations_json(report.stations);
    if (!report.stations_detail.empty()) out["stations_detail"] = report.stations_detail;
  }
  if (report.min_view_fraction) out["min_view_fraction"] = *report.min_view_fraction;
  if (report.second_tier_fraction) out["second_tier_fraction"] = *report.second_tier_fraction;
  return out;
}

void write_report(const std::filesystem::path& file, const RunReport& report) {
  write_file_atomically(file, to_json(report).dump(2) + "\n");
}

}  // namespace insitu
