#pragma once
/// @file
/// `insitu compare`: every scene x planner x seed as its own `insitu scan` process, then the
/// tables (DIR/compare.md, DIR/compare.csv, DIR/runs.csv), a coverage-per-scan plot per scene
/// (DIR/coverage-<scene>.svg, pipeline/plots.h), and DIR/compare.html: the tables and the
/// plots on one self-contained page.
///
/// Run r of scene file F, planner P and seed S writes DIR/runs/<stem of F>-<P>-<S>/ (report.json
/// and the rest of a scan's outputs, and scan.log with its stderr). A run whose report.json is
/// there already is not run again (delete its folder to redo it), so an interrupted comparison
/// goes on where it stopped and runs spread over machines (--list) are merged with --merge.
///
/// The figures of one run, from its report.json (contract §4): scans to reach coverage c = the
/// smallest n such that scan n - 1 (scans counted from 1, the initial scan included) has
/// coverage >= c, or not reached; final coverage = the last scan's; the first modeling scan
/// and the share of exploration scans (the figures of issue 19's bars); termination; path length
/// = totals.path_length_rad; compute = totals.compute.median_ms (per iteration, median). Per
/// scene and planner: the mean and the min-max over the runs (for scans-to-c over the runs that
/// reached c, with how many did), and the count of each termination.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace insitu {

struct CompareOptions {
  std::vector<std::filesystem::path> scenes;
  /// names of compare_planner_names(); empty: scan's default (PlanningConfig::planner), or with
  /// `merge` every planner the run folders hold
  std::vector<std::string> planners;
  int seeds = 3;                      ///< seeds 1 .. seeds
  std::filesystem::path out_dir;
  int max_scans = 60;                 ///< passed to every scan
  int threads = 2;                    ///< passed to every scan
  /// Passed to every scan as --exploration ("aimed" or "paper"); empty: scan's default.
  std::string exploration;
  bool list = false;   ///< print the run commands (one a line) and do nothing else
  bool merge = false;  ///< build the tables from DIR/runs/*/report.json; run nothing
  std::filesystem::path insitu_binary;  ///< the program the runs call
  bool quiet = false;
};

/// The names --planners takes: view_planner_names(), and "torabi-baseline", the paper-faithful
/// baseline (`scan --planner torabi --baseline`, pipeline/scan_run.h; --exploration is not
/// passed to it). A report.json with "baseline": true is that planner name's in the tables.
std::vector<std::string> compare_planner_names();

/// The coverage levels of the tables.
inline constexpr double kCompareLevels[] = {0.80, 0.90, 0.95};

/// One run's figures (the file comment).
struct RunFigures {
  std::string scene;
  std::string planner;
  std::uint64_t seed = 0;
  std::string termination;
  std::vector<double> coverage;  ///< per scan, in order (0 where a scan has none)
  std::optional<int> scans_to[3];  ///< per kCompareLevels
  /// Robot time (motion and scanning, report.json's motion_s + scan_s summed from the first
  /// scan) until the scan that reached each level; empty where the report has no robot time.
  std::optional<double> robot_s_to[3];
  double final_coverage = 0;
  int scans = 0;
  /// The number (counted from 1) of the first modeling scan; empty if the run took none.
  std::optional<int> first_modeling_scan;
  /// Exploration scans over all the run's scans (the initial scan included), in [0, 1].
  double exploration_share = 0;
  double path_length_rad = 0;
  double compute_median_ms = 0;
  double wall_s = 0;
};

/// @throws std::runtime_error naming the field if the report lacks one.
RunFigures run_figures(const nlohmann::json& report);

/// Mean, min and max of some values (all 0 when empty), with their count.
struct Spread {
  std::size_t n = 0;
  double mean = 0, min = 0, max = 0;
};
Spread spread_of(const std::vector<double>& values);

/// One scene and planner over its runs.
struct GroupFigures {
  std::string scene;
  std::string planner;
  std::size_t runs = 0;
  Spread scans_to[3];  ///< over the runs that reached the level (n = how many did)
  Spread robot_s_to[3];  ///< the same, in robot time (over the runs that have it)
  Spread final_coverage, scans, path_length_rad, compute_median_ms;
  Spread first_modeling_scan;  ///< over the runs that took a modeling scan (n = how many did)
  Spread exploration_share;
  std::map<std::string, int> terminations;
  /// Mean coverage over the runs after scan n (index n - 1); a run that ended earlier counts
  /// with its final coverage.
  std::vector<double> mean_coverage;
};

/// Groups runs by scene (in the order given, then alphabetically for the rest) and planner (in
/// the order given, then alphabetically).
std::vector<GroupFigures> group_figures(const std::vector<RunFigures>& runs,
                                        const std::vector<std::string>& scene_order,
                                        const std::vector<std::string>& planner_order);

/// compare.md: a table per scene. Wall-time figures (compute) are in the last column.
std::string compare_markdown(const std::vector<GroupFigures>& groups, std::size_t missing_runs);
/// compare.csv: a row per scene and planner; wall-time columns last.
std::string compare_csv(const std::vector<GroupFigures>& groups);
/// runs.csv: a row per run; wall-time columns last.
std::string runs_csv(const std::vector<RunFigures>& runs);

/// compare.html: compare.md's tables and each scene's coverage_plot_svg() on one page.
std::string compare_html(const std::vector<GroupFigures>& groups, std::size_t missing_runs);

/// The coverage-per-scan plot of one scene's groups: mean_coverage against the scan count (from
/// 1), a line per planner (data-series: its name) with a legend, as an SVG element of id
/// "coverage-<scene>". A planner has the same colour in every scene's plot of `all_groups`
/// (by its first appearance there).
std::string coverage_plot_svg(const std::vector<GroupFigures>& all_groups, const std::string& scene);

/// The run folders and scan commands of a comparison, in run order (seed, then scene, then
/// planner, so that a partial comparison has every scene and planner at seed 1 first).
struct CompareRun {
  std::string id;  ///< <stem>-<planner>-<seed>
  std::filesystem::path dir;
  std::string command;  ///< a /bin/sh command line
};
std::vector<CompareRun> compare_runs(const CompareOptions& options);

/// The scene files of `scenes` in order, where a folder stands for the *.json files directly in
/// it, sorted by name (`insitu compare datasets/suite` runs the suite).
/// @throws InputError(folder, "scenes", ...) for a folder that cannot be read or has no *.json.
std::vector<std::filesystem::path> scene_files(const std::vector<std::filesystem::path>& scenes);

/// Runs `insitu compare` on the scene_files() of options.scenes. Returns the exit status: 0, or
/// 1 if a run failed.
/// @throws InputError for bad options (an unknown planner, no scene, seeds < 1, a folder with
/// no scene file). No planner means scan's default.
int run_compare(const CompareOptions& options);

}  // namespace insitu
