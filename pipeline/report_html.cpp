#include "pipeline/report_html.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/html.h"
#include "pipeline/plots.h"
#include "pipeline/report_pictures.h"
#include "pipeline/web_assets.h"
#include "schemas/atomic_file.h"
#include "schemas/png_io.h"
#include "stages/stage_names.h"

namespace insitu {
namespace {

// The stage plot's colour of each stage of kStages (stages/stage_names.h), in its order; names
// that are not there follow in name order with kMoreStageColours.
constexpr std::string_view kStageColours[] = {
    // scan, move, record, ingest, register, refine, map_update, integrate, surface_scans
    "#9e9e9e", "#c7c7c7", "#dbdb8d", "#1f77b4", "#aec7e8", "#17becf", "#2ca02c", "#98df8a",
    "#b5cf6b",
    // targets, attempts, nbv, view_configs, roadmap_update, roadmap_goals
    "#d62728", "#ff9896", "#ff7f0e", "#ffbb78", "#9467bd", "#b39ddb",
    // path_search, explore, second_tier, its view_configs, roadmap_update, path_search,
    // part_tier
    "#c5b0d5", "#8c564b", "#ffd27f", "#ffe4b5", "#d1c4e9", "#e1d5f0", "#bcbd22",
    // next_view, simplify, mesh, surface
    "#c49c94", "#dcc6c0", "#e377c2", "#f7b6d2"};
static_assert(std::size(kStageColours) == kNumStages, "a colour for each stage of kStages");
constexpr std::array<std::string_view, 6> kMoreStageColours{"#7f7f7f", "#bcbd22", "#17becf",
                                                            "#f7b6d2", "#c49c94", "#9edae5"};

template <class T>
std::string base64_of(const std::vector<T>& values) {
  return base64(std::string_view(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T)));
}

std::string png_data_uri(const Rgb8Image& image) {
  const std::vector<std::uint8_t> png = encode_png_rgb8(image);
  return "data:image/png;base64," + base64_of(png);
}

// ---- plots ----

/// The stage_ms names of the run: those of kStages in its order, then the others by name.
std::vector<std::string> stage_names(const RunReport& report) {
  std::set<std::string> seen;
  for (const ScanRecord& scan : report.scans)
    for (const auto& [name, ms] : scan.stage_ms) seen.insert(name);
  std::vector<std::string> names;
  for (const StageInfo& stage : kStages)
    if (seen.erase(std::string(stage.name))) names.emplace_back(stage.name);
  names.insert(names.end(), seen.begin(), seen.end());
  return names;
}

std::string stage_colour(const std::string& name, std::size_t order) {
  const std::size_t k = stage_order(name);
  return std::string(k < kNumStages ? kStageColours[k] : kMoreStageColours[order % kMoreStageColours.size()]);
}

PlotAxis scan_axis(const RunReport& report) {
  return count_axis(0, report.scans.empty() ? 1 : static_cast<double>(report.scans.back().index));
}

std::string scan_line_plot(const RunReport& report, const std::string& id, const std::string& title,
                           const std::string& y_label, std::vector<std::pair<double, double>> points,
                           const std::string& colour, const PlotAxis& y) {
  return line_plot_svg({id, title, "scan", y_label, scan_axis(report), y}, {{"", colour, std::move(points)}});
}

std::string stage_plot(const RunReport& report) {
  const std::vector<std::string> names = stage_names(report);
  double hi = 1;
  std::vector<StackedBar> bars;
  for (const ScanRecord& scan : report.scans) {
    double total = 0;
    StackedBar bar{static_cast<double>(scan.index), {}};
    for (const auto& [name, ms] : scan.stage_ms) total += ms;
    hi = std::max(hi, total / 1000.0);
    for (std::size_t k = 0; k < names.size(); ++k)
      if (const auto it = scan.stage_ms.find(names[k]); it != scan.stage_ms.end())
        bar.segments.push_back({it->second / 1000.0, stage_colour(names[k], k),
                                "scan " + std::to_string(scan.index) + ": " + names[k] + ' ' + fixed(it->second, 1) + " ms"});
    bars.push_back(std::move(bar));
  }
  std::vector<LegendEntry> legend;
  for (std::size_t k = 0; k < names.size(); ++k) legend.push_back({stage_colour(names[k], k), names[k]});
  return stacked_bar_plot_svg({"plot-stages", "Stage times per iteration (stacked)", "scan", "seconds",
                               scan_axis(report), nice_axis(0, hi), 120},
                              bars, legend);
}

std::string plots(const RunReport& report) {
  std::vector<std::pair<double, double>> targets, coverage;
  double most_targets = 1;
  for (const ScanRecord& s : report.scans) {
    targets.emplace_back(s.index, s.targets);
    most_targets = std::max(most_targets, static_cast<double>(s.targets));
    if (s.coverage) coverage.emplace_back(s.index, *s.coverage);
  }
  std::string svg = scan_line_plot(report, "plot-targets", "Target patches per scan (the paper's Fig. 8)", "targets",
                                   std::move(targets), "#d62728", nice_axis(0, most_targets));
  if (!coverage.empty())
    svg += scan_line_plot(report, "plot-coverage", "Coverage per scan (against the scene's ground truth)", "coverage",
                          std::move(coverage), "#2ca02c", nice_axis(0, 1));
  return svg + stage_plot(report);
}

// ---- the page's parts ----

std::string summary(const RunReport& report) {
  int modeling = 0, exploration = 0;
  double path_rad = 0;
  for (const ScanRecord& s : report.scans) {
    modeling += s.kind == ScanKind::kModeling;
    exploration += s.kind == ScanKind::kExploration;
    path_rad += s.path_length_rad;
  }
  const RobotTime robot = robot_time(report.scans);
  std::vector<double> sorted = report.compute_ms;
  std::sort(sorted.begin(), sorted.end());
  std::ostringstream out;
  out << "<dt>scans</dt><dd>" << report.scans.size() << " (" << modeling << " modeling, " << exploration
      << " exploration)</dd>\n";
  if (!report.scans.empty()) {
    const ScanRecord& last = report.scans.back();
    out << "<dt>model</dt><dd>" << last.model_points << " points, " << last.targets << " targets left</dd>\n";
    if (last.coverage) out << "<dt>coverage</dt><dd>" << fixed(*last.coverage, 3) << "</dd>\n";
  }
  if (report.planner != "process") {
    out << "<dt>path length</dt><dd>" << fixed(path_rad, 2) << " rad (joint space)</dd>\n";
    if (robot.timed)
      out << "<dt>robot time</dt><dd>" << fixed(robot.motion_s + robot.scan_s, 1) << " s ("
          << fixed(robot.motion_s, 1) << " s moving, " << fixed(robot.scan_s, 1)
          << " s scanning)</dd>\n";
    out << "<dt>safety</dt><dd>" << report.safety.collisions << " collisions, minimum clearance "
        << fixed(report.safety.min_clearance_m, 3) << " m over " << report.checked_configurations
        << " configurations</dd>\n";
    out << "<dt>planner, seed</dt><dd>" << html_escape(report.planner) << ", " << report.seed << "</dd>\n";
    if (report.min_view_fraction && report.second_tier_fraction)
      out << "<dt>view rule</dt><dd>more than " << fixed(100.0 * *report.min_view_fraction, 1)
          << "% of the targets; second tier "
          << (*report.second_tier_fraction > 0.0 ? fixed(100.0 * *report.second_tier_fraction, 1) + "% of all"
                                                 : std::string("off"))
          << "</dd>\n";
  }
  if (!sorted.empty())
    out << "<dt>compute per iteration</dt><dd>median " << fixed(sorted[sorted.size() / 2] / 1000.0, 2)
        << " s, maximum " << fixed(sorted.back() / 1000.0, 2) << " s</dd>\n";
  out << "<dt>wall time</dt><dd>" << fixed(report.wall_s, 1) << " s</dd>\n";
  return out.str();
}

std::string figures(const std::vector<ReportPicture>& pictures) {
  std::string out;
  for (const ReportPicture& p : pictures)
    out += "<figure><img alt=\"" + html_escape(p.caption) + "\" width=\"" + std::to_string(p.image.width) +
           "\" height=\"" + std::to_string(p.image.height) + "\" src=\"" + png_data_uri(p.image) +
           "\"><figcaption>" + html_escape(p.caption) + "</figcaption></figure>\n";
  return out;
}

std::string scan_colours(std::size_t scans) {
  std::ostringstream out;
  for (std::size_t k = 0; k < std::min(scans, kScanColours.size()); ++k) {
    const Rgb& c = kScanColours[k];
    out << " <span class=\"swatch\" style=\"background:rgb(" << int(c[0]) << ',' << int(c[1]) << ',' << int(c[2])
        << ")\"></span>" << k;
  }
  if (scans > kScanColours.size()) out << " (then again from the first colour)";
  return out.str();
}

std::string arm_section(const std::vector<ReportPicture>& arm, std::size_t scans) {
  if (arm.empty()) return "";
  return "<h2>The arm at its views</h2>\n<p class=\"detail\">The true scene (grey: the object, tan: obstacles), "
         "the arm's collision capsules at the reported joints (the scanner in orange), the scanner's field of "
         "view out to the object (red) and the model after that scan" +
         (arm.size() < scans ? " (" + std::to_string(arm.size()) + " of the " + std::to_string(scans) +
                                   " views, evenly spaced)"
                             : std::string()) +
         ".</p>\n<div class=\"pictures\" id=\"arm-pictures\">\n" + figures(arm) + "</div>\n";
}

bool any_coverage(const RunReport& report) {
  return std::any_of(report.scans.begin(), report.scans.end(), [](const ScanRecord& s) { return s.coverage.has_value(); });
}

std::string scan_columns(const RunReport& report) {
  return std::string("<th>scan</th><th class=\"text\">kind</th><th>targets</th><th>model points</th>") +
         (any_coverage(report) ? "<th>coverage</th>" : "") +
         "<th>path (rad)</th><th>robot (s)</th><th>compute (s)</th><th class=\"text\">registration</th><th class=\"text\">why</th>";
}

std::string scan_rows(const RunReport& report) {
  const bool coverage = any_coverage(report);
  std::ostringstream out;
  for (const ScanRecord& s : report.scans) {
    out << "<tr><td>" << s.index << "</td><td class=\"text\">" << to_string(s.kind) << "</td><td>" << s.targets
        << "</td><td>" << s.model_points << "</td>";
    if (coverage) out << "<td>" << (s.coverage ? fixed(*s.coverage, 3) : std::string("")) << "</td>";
    out << "<td>" << fixed(s.path_length_rad, 2) << "</td><td>"
        << (s.motion_s && s.scan_s ? fixed(*s.motion_s + *s.scan_s, 1) : std::string("")) << "</td><td>"
        << fixed(iteration_compute_ms(s.stage_ms) / 1000.0, 2)
        << "</td><td class=\"text\">" << html_escape(s.registration) << "</td><td class=\"text\">";
    if (s.view_votes && s.view_targets) out << "seen by " << *s.view_votes << " of " << *s.view_targets << " targets";
    if (s.view_tier && *s.view_tier == 2) out << " (second tier)";
    if (s.exploration_gain) out << "expected gain " << fixed(*s.exploration_gain, 3);
    if (s.exploration_realised_gain)
      out << ", observed " << fixed(*s.exploration_realised_gain, 3);
    out << "</td></tr>\n";
  }
  return out.str();
}

// "What is left open": the parts of report.open_parts and the uncovered surface tied to them.
std::string open_section(const RunReport& report) {
  if (!report.open_parts) return "";
  const OpenParts& open = *report.open_parts;
  std::ostringstream out;
  out << "<h2>What is left open</h2>\n<p class=\"detail\">The targets left at the end, grouped "
         "by side (single linkage, 4 cm), and what the planner finds for each part alone: its "
         "viewpoints that see more than 15% of it, their arm configurations against the final "
         "map, and the roadmap.";
  if (open.scattered_targets > 0)
    out << " " << open.scattered_targets << " targets lie in groups of fewer than 5.";
  if (open.undiagnosed_parts > 0)
    out << " " << open.undiagnosed_parts << " smaller parts not shown.";
  out << "</p>\n";
  if (!open.parts.empty()) {
    out << "<table><thead><tr><th>part</th><th>targets</th><th>given up</th><th class=\"text\">"
           "facing</th><th class=\"text\">centre (m)</th><th class=\"text\">reason</th>"
           "<th class=\"text\">the planner's account</th></tr></thead><tbody>\n";
    for (std::size_t k = 0; k < open.parts.size(); ++k) {
      const OpenPart& p = open.parts[k];
      out << "<tr><td>" << k << "</td><td>" << p.members.size() << "</td><td>" << p.given_up
          << "</td><td class=\"text\">" << p.facing << "</td><td class=\"text\">"
          << fixed(p.center_W.x(), 2) << ", " << fixed(p.center_W.y(), 2) << ", "
          << fixed(p.center_W.z(), 2) << "</td><td class=\"text\">" << to_string(p.reason);
      if (p.reason == OpenReason::kReachable)
        out << " (a free, connected view sees " << p.views.reachable_votes << " of them)";
      out << "</td><td class=\"text\">" << html_escape(p.views.detail) << "</td></tr>\n";
    }
    out << "</tbody></table>\n";
  }
  if (!open.uncovered.empty()) {
    out << "<p class=\"detail\">The true surface the model misses (the simulator's ground "
           "truth), by side, with the part near it:</p>\n<table><thead><tr><th>share</th>"
           "<th class=\"text\">facing</th><th class=\"text\">centre (m)</th><th>part</th>"
           "<th class=\"text\">reason</th></tr></thead><tbody>\n";
    for (const UncoveredPart& u : open.uncovered)
      out << "<tr><td>" << fixed(u.share, 3) << "</td><td class=\"text\">" << u.facing
          << "</td><td class=\"text\">" << fixed(u.center_W.x(), 2) << ", "
          << fixed(u.center_W.y(), 2) << ", " << fixed(u.center_W.z(), 2) << "</td><td>"
          << (u.part >= 0 ? std::to_string(u.part) : std::string("")) << "</td><td class=\"text\">"
          << to_string(u.reason) << "</td></tr>\n";
    out << "</tbody></table>\n";
  }
  return out.str();
}

// "Base stations": where the base stood, why the run moved it, and how well each station's first
// scan was registered (report.stations).
std::string stations_section(const RunReport& report) {
  if (report.stations.empty()) return "";
  std::ostringstream out;
  out << "<h2>Base stations</h2>\n<p class=\"detail\">Where the arm's base stood: the scene's "
         "base (station 0) and each station the run moved it to when no view from where it "
         "stood could make progress. A station's first scan is registered to the model over "
         "the cart's placement bound; the base is then where that registration puts it.";
  if (!report.stations_detail.empty())
    out << " No further station: " << html_escape(report.stations_detail) << ".";
  out << "</p>\n<table><thead><tr><th>station</th><th>first scan</th><th>scans</th>"
         "<th class=\"text\">base (x, y m; yaw deg)</th><th class=\"text\">placement found"
         "</th><th>error at the object (mm / deg)</th><th class=\"text\">why</th></tr>"
         "</thead><tbody>\n";
  for (const StationRecord& s : report.stations) {
    const Pose& X = s.X_WB_estimated;
    const Eigen::Vector3d x = X.linear().col(0);
    out << "<tr><td>" << s.station << "</td><td>" << s.first_scan << "</td><td>" << s.scans
        << "</td><td class=\"text\">" << fixed(X.translation().x(), 3) << ", "
        << fixed(X.translation().y(), 3) << "; " << fixed(rad_to_deg(std::atan2(x.y(), x.x())), 1)
        << "</td><td class=\"text\">"
        << (s.registration ? html_escape(s.registration->detail) : std::string("—"))
        << "</td><td>";
    if (s.registration_error)
      out << fixed(s.registration_error->object_m * 1e3, 2) << " / "
          << fixed(rad_to_deg(s.registration_error->rotation_rad), 3);
    out << "</td><td class=\"text\">" << html_escape(s.why) << "</td></tr>\n";
  }
  out << "</tbody></table>\n";
  return out.str();
}

}  // namespace

std::string report_html(const ReportHtmlInputs& in) {
  if (!in.report || !in.model || !in.map)
    throw std::invalid_argument("report_html: report, model and map are required");
  const RunReport& report = *in.report;
  const PointSet& model = *in.model;
  const VoxelGrid& map = *in.map;

  // The 3-D view's data: occupied voxel centres (x y z), the model's points and their colours.
  std::vector<float> voxels;
  const auto states = map.states();
  for (std::size_t i = 0; i < states.size(); ++i)
    if (states[i] == VoxelGrid::kOccupied) {
      const Eigen::Vector3d c = map.center_W(map.voxel_of_index(i));
      voxels.insert(voxels.end(), {static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z())});
    }
  const std::vector<float> xyz(model.xyz().data(), model.xyz().data() + 3 * model.size());
  std::vector<std::uint8_t> rgb;
  rgb.reserve(3 * model.size());
  for (const Rgb& c : scan_point_colours(first_scans(report, model), model.size()))
    rgb.insert(rgb.end(), c.begin(), c.end());
  const Aabb view_box = model_view_box(model, in.object_bbox);
  const Eigen::Vector3d centre = view_box.center();
  std::ostringstream view3d_config;
  view3d_config << "{\"centre\":[" << centre.x() << ',' << centre.y() << ',' << centre.z()
                << "],\"radius\":" << std::max(0.05, 0.5 * view_box.size().norm())
                << ",\"azimuth\":" << first_view_azimuth(report, centre) + deg_to_rad(30)
                << ",\"voxel_m\":" << map.resolution_m() << ",\"point_m\":" << 0.004 << "}";

  // Little-endian float32 and uint8 arrays, as x86 and ARM hold them and JS typed arrays read
  // them; three.js and its orbit controls go into the page's import map as data: URIs, so the
  // page needs no server and no network.
  return fill_template(report_page_template(),
                       {{"scene", html_escape(report.scene)},
                        {"picture_width", std::to_string(in.picture_width)},
                        {"command", report.planner == "process" ? "process" : "scan"},
                        {"termination", to_string(report.termination)},
                        {"termination_detail", html_escape(report.termination_detail)},
                        {"summary", summary(report)},
                        {"model_points", std::to_string(model.size())},
                        {"voxels", std::to_string(voxels.size() / 3)},
                        {"voxel_cm", fixed(map.resolution_m() * 100, 1)},
                        {"view3d_config", view3d_config.str()},
                        {"model_xyz", base64_of(xyz)},
                        {"model_rgb", base64_of(rgb)},
                        {"voxel_xyz", base64_of(voxels)},
                        {"plots", plots(report)},
                        {"scan_colours", scan_colours(report.scans.size())},
                        {"model_pictures", figures(render_model_pictures(in))},
                        {"arm_section", arm_section(render_arm_pictures(in), report.scans.size())},
                        // The stations come first: the parts left open are what they left.
                        {"open_section", stations_section(report) + open_section(report)},
                        {"scan_columns", scan_columns(report)},
                        {"scan_rows", scan_rows(report)},
                        {"three_module_js", base64(three_module_js())},
                        {"three_orbit_controls_js", base64(three_orbit_controls_js())}});
}

void write_report_html(const std::filesystem::path& file, const ReportHtmlInputs& inputs) {
  write_file_atomically(file, report_html(inputs));
}

}  // namespace insitu
