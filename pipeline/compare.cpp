#include "pipeline/compare.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <tuple>

#include "pipeline/html.h"
#include "pipeline/planning.h"
#include "pipeline/plots.h"
#include "pipeline/sim/sim_executor.h"
#include "pipeline/web_assets.h"
#include "schemas/atomic_file.h"
#include "schemas/error.h"
#include "schemas/scene.h"
#include "stages/view_planner.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

const char* const kLevelNames[] = {"80", "90", "95"};

constexpr const char* kBaselineSuffix = "-baseline";

bool is_baseline(const std::string& name) {
  const std::string suffix = kBaselineSuffix;
  return name.size() > suffix.size() &&
         name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// The planner `scan` is given for a compare planner name.
std::string scan_planner(const std::string& name) {
  return is_baseline(name) ? name.substr(0, name.size() - std::string(kBaselineSuffix).size())
                           : name;
}

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    throw std::runtime_error("report.json: " + where + "/" + key + ": missing");
  return j.at(key);
}

/// "mean (min-max)", or the single value when min == max.
std::string spread_text(const Spread& s, int digits) {
  if (s.n == 0) return "-";
  if (s.min == s.max) return fixed(s.mean, digits);
  return fixed(s.mean, digits) + " (" + fixed(s.min, digits) + "-" + fixed(s.max, digits) + ")";
}

std::string quoted(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string scene_name_of(const fs::path& scene_file) {
  std::ifstream in(scene_file);
  if (!in) throw InputError(scene_file.string(), "", "cannot open the scene file");
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("name") && j["name"].is_string()) return j["name"].get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(scene_file.string(), "", std::string("not JSON: ") + e.what());
  }
  return scene_file.stem().string();
}

// A planner's colour in the coverage plots (Tableau's ten), by its first appearance.
constexpr const char* kPlannerColours[] = {"#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd",
                                           "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};

}  // namespace

std::vector<std::string> compare_planner_names() {
  std::vector<std::string> names = view_planner_names();
  names.push_back(std::string("torabi") + kBaselineSuffix);
  return names;
}

RunFigures run_figures(const nlohmann::json& report) {
  RunFigures f;
  f.scene = field(report, "scene", "").get<std::string>();
  f.planner = field(report, "planner", "").get<std::string>();
  if (report.contains("baseline") && report["baseline"].is_boolean() &&
      report["baseline"].get<bool>())
    f.planner += kBaselineSuffix;
  f.seed = field(report, "seed", "").get<std::uint64_t>();
  f.termination = field(report, "termination", "").get<std::string>();
  const nlohmann::json& scans = field(report, "scans", "");
  std::vector<double> robot_s;  // after each scan, while every scan has its times
  int exploration = 0;
  for (const nlohmann::json& s : scans) {
    const std::string kind = s.contains("kind") ? s["kind"].get<std::string>() : "";
    if (kind == "exploration") ++exploration;
    if (kind == "modeling" && !f.first_modeling_scan)
      f.first_modeling_scan = static_cast<int>(f.coverage.size()) + 1;
    f.coverage.push_back(s.contains("coverage") ? s["coverage"].get<double>() : 0.0);
    if (s.contains("motion_s") && s.contains("scan_s") && robot_s.size() + 1 == f.coverage.size())
      robot_s.push_back((robot_s.empty() ? 0.0 : robot_s.back()) + s["motion_s"].get<double>() +
                        s["scan_s"].get<double>());
  }
  f.scans = static_cast<int>(f.coverage.size());
  f.exploration_share = f.scans > 0 ? static_cast<double>(exploration) / f.scans : 0.0;
  for (int l = 0; l < 3; ++l)
    for (std::size_t i = 0; i < f.coverage.size(); ++i)
      if (f.coverage[i] >= kCompareLevels[l]) {
        f.scans_to[l] = static_cast<int>(i) + 1;
        if (i < robot_s.size()) f.robot_s_to[l] = robot_s[i];
        break;
      }
  f.final_coverage = f.coverage.empty() ? 0.0 : f.coverage.back();
  const nlohmann::json& totals = field(report, "totals", "");
  f.path_length_rad = field(totals, "path_length_rad", "/totals").get<double>();
  f.wall_s = field(totals, "wall_s", "/totals").get<double>();
  const nlohmann::json& compute = field(totals, "compute", "/totals");
  f.compute_median_ms = compute.contains("median_ms") ? compute["median_ms"].get<double>() : 0.0;
  return f;
}

Spread spread_of(const std::vector<double>& values) {
  Spread s;
  s.n = values.size();
  if (values.empty()) return s;
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(values.size());
  return s;
}

std::vector<GroupFigures> group_figures(const std::vector<RunFigures>& runs,
                                        const std::vector<std::string>& scene_order,
                                        const std::vector<std::string>& planner_order) {
  auto rank_of = [](const std::vector<std::string>& order, const std::string& name) {
    const auto it = std::find(order.begin(), order.end(), name);
    return static_cast<std::size_t>(it - order.begin());
  };
  std::vector<const RunFigures*> sorted;
  for (const RunFigures& r : runs) sorted.push_back(&r);
  std::stable_sort(sorted.begin(), sorted.end(), [&](const RunFigures* a, const RunFigures* b) {
    const auto ka = std::make_tuple(rank_of(scene_order, a->scene), a->scene,
                                    rank_of(planner_order, a->planner), a->planner, a->seed);
    const auto kb = std::make_tuple(rank_of(scene_order, b->scene), b->scene,
                                    rank_of(planner_order, b->planner), b->planner, b->seed);
    return ka < kb;
  });
  std::vector<GroupFigures> groups;
  std::size_t i = 0;
  while (i < sorted.size()) {
    std::size_t j = i;
    while (j < sorted.size() && sorted[j]->scene == sorted[i]->scene &&
           sorted[j]->planner == sorted[i]->planner)
      ++j;
    GroupFigures g;
    g.scene = sorted[i]->scene;
    g.planner = sorted[i]->planner;
    g.runs = j - i;
    std::vector<double> to[3], robot_to[3], final_coverage, scans, path, compute, first, share;
    std::size_t longest = 0;
    for (std::size_t k = i; k < j; ++k) {
      const RunFigures& r = *sorted[k];
      for (int l = 0; l < 3; ++l)
        if (r.scans_to[l]) to[l].push_back(*r.scans_to[l]);
      for (int l = 0; l < 3; ++l)
        if (r.robot_s_to[l]) robot_to[l].push_back(*r.robot_s_to[l]);
      final_coverage.push_back(r.final_coverage);
      scans.push_back(r.scans);
      if (r.first_modeling_scan) first.push_back(*r.first_modeling_scan);
      share.push_back(r.exploration_share);
      path.push_back(r.path_length_rad);
      compute.push_back(r.compute_median_ms);
      ++g.terminations[r.termination];
      longest = std::max(longest, r.coverage.size());
    }
    for (int l = 0; l < 3; ++l) g.scans_to[l] = spread_of(to[l]);
    for (int l = 0; l < 3; ++l) g.robot_s_to[l] = spread_of(robot_to[l]);
    g.final_coverage = spread_of(final_coverage);
    g.scans = spread_of(scans);
    g.first_modeling_scan = spread_of(first);
    g.exploration_share = spread_of(share);
    g.path_length_rad = spread_of(path);
    g.compute_median_ms = spread_of(compute);
    g.mean_coverage.assign(longest, 0.0);
    for (std::size_t n = 0; n < longest; ++n) {
      double sum = 0;
      for (std::size_t k = i; k < j; ++k) {
        const std::vector<double>& c = sorted[k]->coverage;
        sum += c.empty() ? 0.0 : c[std::min(n, c.size() - 1)];
      }
      g.mean_coverage[n] = sum / static_cast<double>(g.runs);
    }
    groups.push_back(std::move(g));
    i = j;
  }
  return groups;
}

namespace {

std::string terminations_text(const std::map<std::string, int>& t) {
  std::string out;
  for (const auto& [name, count] : t) out += (out.empty() ? "" : ", ") + name + " " + std::to_string(count);
  return out;
}

std::string scans_to_text(const Spread& s, std::size_t runs) {
  if (s.n == 0) return "not reached";
  std::string text = spread_text(s, 1);
  if (s.n < runs) text += ", " + std::to_string(s.n) + "/" + std::to_string(runs) + " runs";
  return text;
}

constexpr const char* kIntro =
    "Per scene and planner, over the seeds: mean (min-max). Scans are counted from 1 (the "
    "initial scan included); scans to X% are over the runs that reached X% (with how many "
    "did, where not all); so is the first modeling scan. Exploration share: exploration scans "
    "over all the run's scans. Robot time to X%: the arm's motion and scanning, seconds, from the "
    "start to the scan that reached X% (\"not timed\" for reports without it). Path length in "
    "joint space, radians. Compute: the median compute "
    "per iteration of each run (wall time: varies from run to run).";

std::string missing_text(std::size_t missing_runs) {
  return std::to_string(missing_runs) + " run(s) missing (failed or not finished): not in the tables.";
}

// The columns of a scene's table; wall-time figures (compute) last.
constexpr const char* kTableColumns[] = {
    "planner", "runs", "scans to 80%", "scans to 90%", "scans to 95%", "final coverage", "scans",
    "first modeling scan", "exploration share", "termination", "path length, rad",
    "robot time to 80%, s", "robot time to 90%, s", "robot time to 95%, s",
    "compute per iteration, ms"};

std::vector<std::string> table_cells(const GroupFigures& g) {
  std::vector<std::string> cells{g.planner, std::to_string(g.runs)};
  for (int l = 0; l < 3; ++l) cells.push_back(scans_to_text(g.scans_to[l], g.runs));
  cells.insert(cells.end(),
               {spread_text(g.final_coverage, 3), spread_text(g.scans, 1),
                g.first_modeling_scan.n == 0 ? std::string("none")
                                             : scans_to_text(g.first_modeling_scan, g.runs),
                spread_text(g.exploration_share, 2), terminations_text(g.terminations),
                spread_text(g.path_length_rad, 1)});
  for (int l = 0; l < 3; ++l)
    cells.push_back(g.robot_s_to[l].n == 0 && g.scans_to[l].n > 0
                        ? std::string("not timed")
                        : scans_to_text(g.robot_s_to[l], g.runs));
  cells.push_back(spread_text(g.compute_median_ms, 0));
  return cells;
}

}  // namespace

std::string compare_markdown(const std::vector<GroupFigures>& groups, std::size_t missing_runs) {
  std::ostringstream md;
  md << "# insitu compare\n\n" << kIntro << "\n";
  if (missing_runs > 0) md << "\n" << missing_text(missing_runs) << "\n";
  auto row = [&](const std::vector<std::string>& cells) {
    for (const std::string& cell : cells) md << "| " << cell << " ";
    md << "|\n";
  };
  std::string scene;
  for (const GroupFigures& g : groups) {
    if (g.scene != scene) {
      scene = g.scene;
      md << "\n## " << scene << "\n\n";
      row(std::vector<std::string>(std::begin(kTableColumns), std::end(kTableColumns)));
      row(std::vector<std::string>(std::size(kTableColumns), "---"));
    }
    row(table_cells(g));
  }
  return md.str();
}

std::string compare_html(const std::vector<GroupFigures>& groups, std::size_t missing_runs) {
  std::ostringstream body;
  std::string scene;
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const GroupFigures& g = groups[i];
    if (g.scene != scene) {
      scene = g.scene;
      body << "<h2 id=\"scene-" << html_escape(scene) << "\">" << html_escape(scene)
           << "</h2>\n<table><thead><tr>";
      for (const char* column : kTableColumns) body << "<th>" << html_escape(column) << "</th>";
      body << "</tr></thead><tbody>\n";
    }
    body << "<tr>";
    for (const std::string& cell : table_cells(g)) body << "<td>" << html_escape(cell) << "</td>";
    body << "</tr>\n";
    if (i + 1 == groups.size() || groups[i + 1].scene != scene)
      body << "</tbody></table>\n<div class=\"plots\">\n" << coverage_plot_svg(groups, scene) << "</div>\n";
  }
  return fill_template(compare_page_template(),
                       {{"intro", html_escape(kIntro)},
                        {"missing", missing_runs > 0 ? "<p class=\"missing\">" + html_escape(missing_text(missing_runs)) + "</p>\n"
                                                     : std::string()},
                        {"scenes", body.str()}});
}

std::string compare_csv(const std::vector<GroupFigures>& groups) {
  std::ostringstream csv;
  csv << "scene,planner,runs";
  for (const char* l : kLevelNames)
    csv << ",reached_" << l << ",scans_to_" << l << "_mean,scans_to_" << l << "_min,scans_to_" << l
        << "_max";
  csv << ",final_coverage_mean,final_coverage_min,final_coverage_max,scans_mean,scans_min,"
         "scans_max,first_modeling_runs,first_modeling_scan_mean,first_modeling_scan_min,"
         "first_modeling_scan_max,exploration_share_mean,exploration_share_min,"
         "exploration_share_max,complete,no_progress,max_scans,path_length_rad_mean,"
         "path_length_rad_min,path_length_rad_max";
  for (const char* l : kLevelNames)
    csv << ",robot_s_to_" << l << "_mean,robot_s_to_" << l << "_min,robot_s_to_" << l << "_max";
  csv << ",compute_median_ms_mean,compute_median_ms_min,compute_median_ms_max\n";
  auto spread = [](const Spread& s, int digits) {
    return fixed(s.mean, digits) + "," + fixed(s.min, digits) + "," + fixed(s.max, digits);
  };
  for (const GroupFigures& g : groups) {
    auto count = [&](const char* t) {
      const auto it = g.terminations.find(t);
      return it == g.terminations.end() ? 0 : it->second;
    };
    csv << g.scene << "," << g.planner << "," << g.runs;
    for (int l = 0; l < 3; ++l)
      csv << "," << g.scans_to[l].n << ","
          << (g.scans_to[l].n ? spread(g.scans_to[l], 2) : std::string(",,"));
    csv << "," << spread(g.final_coverage, 4) << "," << spread(g.scans, 2) << ","
        << g.first_modeling_scan.n << ","
        << (g.first_modeling_scan.n ? spread(g.first_modeling_scan, 2) : std::string(",,"))
        << "," << spread(g.exploration_share, 3) << ","
        << count("complete") << "," << count("no_progress") << "," << count("max_scans") << ","
        << spread(g.path_length_rad, 3);
    for (int l = 0; l < 3; ++l)
      csv << "," << (g.robot_s_to[l].n ? spread(g.robot_s_to[l], 1) : std::string(",,"));
    csv << "," << spread(g.compute_median_ms, 1) << "\n";
  }
  return csv.str();
}

std::string runs_csv(const std::vector<RunFigures>& runs) {
  std::ostringstream csv;
  csv << "scene,planner,seed,scans,termination,scans_to_80,scans_to_90,scans_to_95,"
         "final_coverage,path_length_rad,robot_s_to_80,robot_s_to_90,robot_s_to_95,"
         "first_modeling_scan,exploration_share,compute_median_ms,wall_s\n";
  for (const RunFigures& r : runs) {
    csv << r.scene << "," << r.planner << "," << r.seed << "," << r.scans << "," << r.termination;
    for (int l = 0; l < 3; ++l) csv << "," << (r.scans_to[l] ? std::to_string(*r.scans_to[l]) : "");
    csv << "," << fixed(r.final_coverage, 4) << "," << fixed(r.path_length_rad, 3);
    for (int l = 0; l < 3; ++l) csv << "," << (r.robot_s_to[l] ? fixed(*r.robot_s_to[l], 1) : "");
    csv << "," << (r.first_modeling_scan ? std::to_string(*r.first_modeling_scan) : "") << ","
        << fixed(r.exploration_share, 3);
    csv << "," << fixed(r.compute_median_ms, 1) << "," << fixed(r.wall_s, 1) << "\n";
  }
  return csv.str();
}

std::string coverage_plot_svg(const std::vector<GroupFigures>& all_groups, const std::string& scene) {
  std::vector<std::string> planners;  // in order of first appearance: their colours
  for (const GroupFigures& g : all_groups)
    if (std::find(planners.begin(), planners.end(), g.planner) == planners.end()) planners.push_back(g.planner);
  std::vector<PlotSeries> series;
  std::size_t longest = 1, longest_name = 0;
  for (const GroupFigures& g : all_groups) {
    if (g.scene != scene) continue;
    const std::size_t k = static_cast<std::size_t>(std::find(planners.begin(), planners.end(), g.planner) - planners.begin());
    PlotSeries line{g.planner, kPlannerColours[k % std::size(kPlannerColours)], {}};
    for (std::size_t n = 0; n < g.mean_coverage.size(); ++n)
      line.xy.emplace_back(static_cast<double>(n + 1), g.mean_coverage[n]);
    longest = std::max(longest, g.mean_coverage.size());
    longest_name = std::max(longest_name, g.planner.size());
    series.push_back(std::move(line));
  }
  // The legend's text is 11 px: about 7 px a character, after a 14 px swatch.
  const double legend_px = std::max(120.0, 24.0 + 7.0 * static_cast<double>(longest_name));
  return line_plot_svg({"coverage-" + scene, scene + ": coverage per scan, mean over seeds", "scan", "coverage",
                        count_axis(1, static_cast<double>(longest)), nice_axis(0, 1), legend_px},
                       series);
}

std::vector<CompareRun> compare_runs(const CompareOptions& options) {
  std::vector<CompareRun> runs;
  for (int seed = 1; seed <= options.seeds; ++seed)
    for (const fs::path& scene : options.scenes)
      for (const std::string& planner : options.planners) {
        CompareRun run;
        run.id = scene.stem().string() + "-" + planner + "-" + std::to_string(seed);
        run.dir = options.out_dir / "runs" / run.id;
        run.command = "mkdir -p " + quoted(run.dir.string()) + " && " +
                      quoted(options.insitu_binary.string()) + " scan " +
                      quoted(scene.string()) + " --out " + quoted(run.dir.string()) +
                      " --planner " + scan_planner(planner) +
                      (is_baseline(planner) ? " --baseline" : "") + " --seed " +
                      std::to_string(seed) +
                      " --max-scans " + std::to_string(options.max_scans) + " --threads " +
                      std::to_string(options.threads) +
                      (options.exploration.empty() || is_baseline(planner)
                           ? ""
                           : " --exploration " + options.exploration) +
                      " 2> " +
                      quoted((run.dir / "scan.log").string());
        runs.push_back(std::move(run));
      }
  return runs;
}

std::vector<fs::path> scene_files(const std::vector<fs::path>& scenes) {
  std::vector<fs::path> files;
  for (const fs::path& s : scenes) {
    std::error_code ec;
    if (!fs::is_directory(s, ec)) {
      files.push_back(s);  // a file, or nothing: load_scene() names it
      continue;
    }
    std::vector<fs::path> found;
    for (fs::directory_iterator it(s, ec), end; !ec && it != end; it.increment(ec))
      if (it->path().extension() == ".json" && it->is_regular_file()) found.push_back(it->path());
    if (ec) throw InputError(s.string(), "scenes", "cannot read the folder: " + ec.message());
    if (found.empty())
      throw InputError(s.string(), "scenes", "a folder with no scene file (*.json) in it");
    std::sort(found.begin(), found.end());
    files.insert(files.end(), found.begin(), found.end());
  }
  return files;
}

int run_compare(const CompareOptions& given) {
  CompareOptions options = given;
  options.scenes = scene_files(given.scenes);
  // A run without --planners uses the planner `scan` uses (--merge takes every planner found).
  if (!options.merge && options.planners.empty()) options.planners = {PlanningConfig{}.planner};
  const std::vector<std::string> known = compare_planner_names();
  for (const std::string& p : options.planners)
    if (std::find(known.begin(), known.end(), p) == known.end())
      throw InputError("", "--planners", "no planner named '" + p + "'");
  if (options.out_dir.empty()) throw InputError("", "--out", "is required");
  if (!options.merge) {
    if (options.scenes.empty()) throw InputError("", "scenes", "give at least one scene file");
    if (options.seeds < 1) throw InputError("", "--seeds", "must be at least 1");
  }
  std::set<std::string> stems;
  for (const fs::path& s : options.scenes)
    if (!stems.insert(s.stem().string()).second)
      throw InputError(s.string(), "scenes", "two scene files with the same name");

  // A bad scene is bad input before anything runs or is written, with the message `scan` would
  // give: the scene file itself, the object box's reach, the simulated arm at home.
  if (!options.merge)
    for (const fs::path& s : options.scenes) {
      const Scene scene = load_scene(s);
      require_object_in_reach(scene);
      const SimExecutor at_home(scene, /*seed=*/1);  // throws for a home in collision
    }

  const std::vector<CompareRun> runs = compare_runs(options);
  if (options.list) {
    for (const CompareRun& r : runs) std::cout << r.command << "\n";
    return 0;
  }
  int status = 0;
  std::size_t missing = 0;
  if (!options.merge) {
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const CompareRun& r = runs[i];
      if (fs::exists(r.dir / "report.json")) continue;
      if (!options.quiet)
        std::cerr << "insitu compare: " << i + 1 << "/" << runs.size() << ": " << r.id << "\n";
      const int raw = std::system(r.command.c_str());
      if (raw != 0 || !fs::exists(r.dir / "report.json")) {
        std::cerr << "insitu compare: " << r.id << " failed (see " << (r.dir / "scan.log").string()
                  << ")\n";
        status = 1;
        ++missing;
      }
    }
  }

  // The tables, from whatever run folders there are.
  std::vector<std::string> scene_order;
  for (const fs::path& s : options.scenes) scene_order.push_back(scene_name_of(s));
  std::vector<std::string> planner_order = options.planners.empty() ? known : options.planners;
  std::vector<RunFigures> figures;
  const fs::path runs_dir = options.out_dir / "runs";
  std::vector<fs::path> reports;
  if (fs::is_directory(runs_dir))
    for (const auto& entry : fs::directory_iterator(runs_dir))
      if (fs::exists(entry.path() / "report.json")) reports.push_back(entry.path() / "report.json");
  std::sort(reports.begin(), reports.end());
  for (const fs::path& file : reports) {
    std::ifstream in(file);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(file.string(), "", std::string("not JSON: ") + e.what());
    }
    RunFigures f;
    try {
      f = run_figures(j);
    } catch (const std::exception& e) {
      throw InputError(file.string(), "", e.what());
    }
    const bool scene_wanted = scene_order.empty() || std::find(scene_order.begin(), scene_order.end(),
                                                               f.scene) != scene_order.end();
    const bool planner_wanted =
        options.planners.empty() ||
        std::find(options.planners.begin(), options.planners.end(), f.planner) !=
            options.planners.end();
    const bool seed_wanted = options.merge || f.seed <= static_cast<std::uint64_t>(options.seeds);
    if (scene_wanted && planner_wanted && seed_wanted) figures.push_back(std::move(f));
  }
  if (options.merge && !options.scenes.empty() && !options.planners.empty())
    missing = runs.size() > figures.size() ? runs.size() - figures.size() : 0;
  const std::vector<GroupFigures> groups = group_figures(figures, scene_order, planner_order);
  // runs.csv in the groups' order.
  std::vector<RunFigures> ordered = figures;
  {
    auto rank_of = [](const std::vector<std::string>& order, const std::string& name) {
      return static_cast<std::size_t>(std::find(order.begin(), order.end(), name) - order.begin());
    };
    std::stable_sort(ordered.begin(), ordered.end(), [&](const RunFigures& a, const RunFigures& b) {
      return std::make_tuple(rank_of(scene_order, a.scene), a.scene,
                             rank_of(planner_order, a.planner), a.planner, a.seed) <
             std::make_tuple(rank_of(scene_order, b.scene), b.scene,
                             rank_of(planner_order, b.planner), b.planner, b.seed);
    });
  }
  fs::create_directories(options.out_dir);
  write_file_atomically(options.out_dir / "compare.md", compare_markdown(groups, missing));
  write_file_atomically(options.out_dir / "compare.csv", compare_csv(groups));
  write_file_atomically(options.out_dir / "runs.csv", runs_csv(ordered));
  write_file_atomically(options.out_dir / "compare.html", compare_html(groups, missing));
  std::set<std::string> scenes;
  for (const GroupFigures& g : groups)
    if (scenes.insert(g.scene).second)
      write_file_atomically(options.out_dir / ("coverage-" + g.scene + ".svg"),
                            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n" + coverage_plot_svg(groups, g.scene));
  if (!options.quiet)
    std::cerr << "insitu compare: " << figures.size() << " run(s) in "
              << (options.out_dir / "compare.md").string() << "\n";
  return status;
}

}  // namespace insitu
