// `insitu compare`: the tables' arithmetic from hand-made reports, --list, --merge (with the
// page's coverage plots: a line per planner and a dot per scan with its mean coverage), and the
// same tables and plots from the same comparison run twice (wall times aside).

#include "pipeline/compare.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

nlohmann::json hand_made_report(const std::string& scene, const std::string& planner, int seed,
                                const std::vector<double>& coverage, const std::string& termination,
                                double path_rad, double median_ms) {
  nlohmann::json scans = nlohmann::json::array();
  for (std::size_t i = 0; i < coverage.size(); ++i)
    scans.push_back({{"index", i}, {"kind", i == 0 ? "initial" : "modeling"}, {"coverage", coverage[i]}});
  return {{"scene", scene},
          {"planner", planner},
          {"seed", seed},
          {"termination", termination},
          {"scans", scans},
          {"totals",
           {{"scans", coverage.size()},
            {"wall_s", 12.5},
            {"path_length_rad", path_rad},
            {"compute", {{"iterations", coverage.size() - 1}, {"median_ms", median_ms}, {"max_ms", 1.0}}}}}};
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The <svg id="ID">...</svg> element in `page`; empty if there is none.
std::string svg_element(const std::string& page, const std::string& id) {
  const std::size_t begin = page.find("<svg id=\"" + id + "\"");
  if (begin == std::string::npos) return "";
  const std::size_t end = page.find("</svg>", begin);
  return end == std::string::npos ? "" : page.substr(begin, end + 6 - begin);
}

/// The data-series names of the polylines of `svg`, in order.
std::vector<std::string> series_names(const std::string& svg) {
  std::vector<std::string> names;
  const std::regex polyline("<polyline class=\"series\" data-series=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), polyline); it != std::sregex_iterator(); ++it)
    names.push_back((*it)[1]);
  return names;
}

/// The tooltips of the dots of `svg` that belong to `series` ("<series>, scan N: value"), in order.
std::vector<std::string> dot_values(const std::string& svg, const std::string& series) {
  std::vector<std::string> values;
  const std::regex dot("<circle class=\"mark\"[^>]*><title>" + series + ", scan [0-9]+: ([0-9.]+)</title>");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), dot); it != std::sregex_iterator(); ++it)
    values.push_back((*it)[1]);
  return values;
}

TEST(Compare, ScansToCoverageFromAReport) {
  const RunFigures f = run_figures(
      hand_made_report("mug", "torabi", 1, {0.5, 0.85, 0.92, 0.96, 0.97}, "complete", 3.0, 100));
  ASSERT_TRUE(f.scans_to[0] && f.scans_to[1] && f.scans_to[2]);
  EXPECT_EQ(*f.scans_to[0], 2);  // scan index 1 is the second scan
  EXPECT_EQ(*f.scans_to[1], 3);
  EXPECT_EQ(*f.scans_to[2], 4);
  EXPECT_DOUBLE_EQ(f.final_coverage, 0.97);
  EXPECT_EQ(f.scans, 5);
  EXPECT_EQ(f.termination, "complete");
  // Exactly at a level counts as reached; never reaching it leaves it empty.
  const RunFigures g =
      run_figures(hand_made_report("mug", "random", 1, {0.2, 0.8, 0.7, 0.89}, "max_scans", 1.0, 5));
  EXPECT_EQ(*g.scans_to[0], 2);
  EXPECT_FALSE(g.scans_to[1]);
  EXPECT_FALSE(g.scans_to[2]);
  EXPECT_DOUBLE_EQ(g.final_coverage, 0.89);
  EXPECT_THROW(run_figures(nlohmann::json{{"scene", "x"}}), std::runtime_error);
  EXPECT_FALSE(f.robot_s_to[0]) << "a report without motion_s and scan_s has no robot time";
}

// Issue 19's two figures: the first modeling scan (counted from 1) and the exploration share.
TEST(Compare, FirstModelingScanAndExplorationShare) {
  nlohmann::json report =
      hand_made_report("mug", "torabi", 1, {0.1, 0.1, 0.2, 0.6, 0.9}, "complete", 3.0, 100);
  report["scans"][1]["kind"] = "exploration";
  report["scans"][2]["kind"] = "exploration";
  const RunFigures f = run_figures(report);
  ASSERT_TRUE(f.first_modeling_scan);
  EXPECT_EQ(*f.first_modeling_scan, 4);
  EXPECT_DOUBLE_EQ(f.exploration_share, 2.0 / 5.0);
  report["scans"][3]["kind"] = "exploration";
  report["scans"][4]["kind"] = "exploration";
  const RunFigures g = run_figures(report);
  EXPECT_FALSE(g.first_modeling_scan) << "a run that never modelled";
  EXPECT_DOUBLE_EQ(g.exploration_share, 4.0 / 5.0);
  const std::vector<GroupFigures> groups = group_figures({f, g}, {}, {});
  ASSERT_EQ(groups.size(), 1u);
  EXPECT_EQ(groups[0].first_modeling_scan.n, 1u);
  EXPECT_DOUBLE_EQ(groups[0].first_modeling_scan.mean, 4.0);
  EXPECT_DOUBLE_EQ(groups[0].exploration_share.mean, 0.6);
  EXPECT_NE(compare_markdown(groups, 0).find("| 4.0, 1/2 runs | 0.60 (0.40-0.80) |"),
            std::string::npos)
      << compare_markdown(groups, 0);
}

// A report of `scan --baseline` stands for the planner name "torabi-baseline" in the tables.
TEST(Compare, ABaselineReportIsTheBaselinesPlanner) {
  nlohmann::json report =
      hand_made_report("mug", "torabi", 1, {0.5, 0.85, 0.92, 0.96}, "complete", 3.0, 100);
  EXPECT_EQ(run_figures(report).planner, "torabi");
  report["baseline"] = true;
  EXPECT_EQ(run_figures(report).planner, "torabi-baseline");
  report["baseline"] = false;
  EXPECT_EQ(run_figures(report).planner, "torabi");
  const std::vector<std::string> names = compare_planner_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "torabi-baseline"), names.end());
}

TEST(Compare, RobotTimeToCoverageSumsTheMotionsAndScansUpToTheScanThatReachedIt) {
  nlohmann::json report =
      hand_made_report("mug", "torabi", 1, {0.5, 0.85, 0.92, 0.96}, "complete", 3.0, 100);
  const double motion_s[] = {0.0, 4.0, 6.5, 3.0}, scan_s[] = {1.0, 1.0, 2.0, 1.0};
  for (std::size_t i = 0; i < 4; ++i) {
    report["scans"][i]["motion_s"] = motion_s[i];
    report["scans"][i]["scan_s"] = scan_s[i];
  }
  const RunFigures f = run_figures(report);
  ASSERT_TRUE(f.robot_s_to[0] && f.robot_s_to[1] && f.robot_s_to[2]);
  EXPECT_DOUBLE_EQ(*f.robot_s_to[0], 1.0 + 5.0);          // after scan 2
  EXPECT_DOUBLE_EQ(*f.robot_s_to[1], 1.0 + 5.0 + 8.5);    // after scan 3
  EXPECT_DOUBLE_EQ(*f.robot_s_to[2], 1.0 + 5.0 + 8.5 + 4.0);
  // A scan without its times ends the count: what follows is not timed.
  report["scans"][1].erase("motion_s");
  const RunFigures g = run_figures(report);
  EXPECT_FALSE(g.robot_s_to[0]);
  EXPECT_FALSE(g.robot_s_to[2]);
  const std::vector<GroupFigures> groups = group_figures({f, g}, {}, {});
  ASSERT_EQ(groups.size(), 1u);
  EXPECT_EQ(groups[0].robot_s_to[2].n, 1u);
  EXPECT_DOUBLE_EQ(groups[0].robot_s_to[2].mean, 18.5);
}

TEST(Compare, GroupsAverageOverSeedsAndCountWhatWasReached) {
  std::vector<RunFigures> runs = {
      run_figures(hand_made_report("mug", "random", 2, {0.5, 0.81, 0.91}, "max_scans", 4.0, 30)),
      run_figures(hand_made_report("mug", "torabi", 1, {0.5, 0.85, 0.92, 0.96}, "complete", 3.0, 100)),
      run_figures(hand_made_report("mug", "torabi", 2, {0.6, 0.7, 0.82, 0.9, 0.95, 0.95}, "no_progress", 5.0, 200)),
      run_figures(hand_made_report("chair", "torabi", 1, {0.3, 0.5}, "no_progress", 1.0, 50)),
  };
  const std::vector<GroupFigures> groups = group_figures(runs, {"mug", "chair"}, {"torabi", "random"});
  ASSERT_EQ(groups.size(), 3u);
  EXPECT_EQ(groups[0].scene, "mug");
  EXPECT_EQ(groups[0].planner, "torabi");
  EXPECT_EQ(groups[1].planner, "random");
  EXPECT_EQ(groups[2].scene, "chair");
  const GroupFigures& t = groups[0];
  EXPECT_EQ(t.runs, 2u);
  EXPECT_EQ(t.scans_to[0].n, 2u);  // 2 and 3
  EXPECT_DOUBLE_EQ(t.scans_to[0].mean, 2.5);
  EXPECT_DOUBLE_EQ(t.scans_to[0].min, 2.0);
  EXPECT_DOUBLE_EQ(t.scans_to[0].max, 3.0);
  EXPECT_DOUBLE_EQ(t.scans_to[1].mean, 3.5);  // 3 and 4
  EXPECT_DOUBLE_EQ(t.scans_to[2].mean, 4.5);  // 4 and 5
  EXPECT_DOUBLE_EQ(t.final_coverage.mean, (0.96 + 0.95) / 2);
  EXPECT_DOUBLE_EQ(t.path_length_rad.mean, 4.0);
  EXPECT_DOUBLE_EQ(t.compute_median_ms.mean, 150.0);
  EXPECT_EQ(t.terminations.at("complete"), 1);
  EXPECT_EQ(t.terminations.at("no_progress"), 1);
  // The mean coverage curve holds a finished run at its final value.
  ASSERT_EQ(t.mean_coverage.size(), 6u);
  EXPECT_DOUBLE_EQ(t.mean_coverage[0], 0.55);
  EXPECT_DOUBLE_EQ(t.mean_coverage[5], (0.96 + 0.95) / 2);
  const GroupFigures& r = groups[1];
  EXPECT_EQ(r.scans_to[1].n, 1u);
  EXPECT_EQ(r.scans_to[2].n, 0u);

  const std::string md = compare_markdown(groups, 1);
  EXPECT_NE(md.find("| torabi | 2 | 2.5 (2.0-3.0) | 3.5 (3.0-4.0) | 4.5 (4.0-5.0) | 0.955 (0.950-0.960) |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| random | 1 | 2.0 | 3.0 | not reached |"), std::string::npos) << md;
  EXPECT_NE(md.find("1 run(s) missing"), std::string::npos);
  EXPECT_NE(md.find("## chair"), std::string::npos);
  const std::string csv = compare_csv(groups);
  EXPECT_NE(csv.find("\nmug,torabi,2,2,2.50,2.00,3.00,2,3.50,3.00,4.00,2,4.50,4.00,5.00,"), std::string::npos)
      << csv;
  EXPECT_NE(csv.find("\nmug,random,1,1,2.00,2.00,2.00,1,3.00,3.00,3.00,0,,,,"), std::string::npos) << csv;
}

class CompareCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("insitu_compare_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// The lines of a command's output (the commands of --list).
std::vector<std::string> lines_of(const std::string& output) {
  std::vector<std::string> lines;
  std::istringstream in(output);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// --exploration reaches every run's command line, and only when given.
TEST_F(CompareCli, ExplorationIsPassedToEveryRun) {
  const std::string mug = (fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json").string();
  for (const std::string mode : {"aimed", "paper", ""}) {
    const auto out = testing::run_insitu(
        "compare " + mug + " --seeds 2 --out " + (dir_ / "c").string() + " --list" +
        (mode.empty() ? std::string() : " --exploration " + mode));
    ASSERT_EQ(out.status, 0) << out.output;
    std::istringstream in(out.output);
    int lines = 0;
    for (std::string line; std::getline(in, line); ++lines) {
      if (mode.empty())
        EXPECT_EQ(line.find("--exploration"), std::string::npos) << line;
      else
        EXPECT_NE(line.find(" --exploration " + mode + " "), std::string::npos) << line;
    }
    EXPECT_EQ(lines, 2);
  }
  EXPECT_EQ(testing::run_insitu("compare " + mug + " --out " + (dir_ / "c").string() +
                                " --list --exploration foo")
                .status,
            2);
}

// torabi-baseline runs `scan --planner torabi --baseline` in its own folder, and --exploration
// (which the baseline fixes) is not passed to it.
TEST_F(CompareCli, TheBaselineRunsScanWithBaseline) {
  const std::string mug = (fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json").string();
  const auto out = testing::run_insitu("compare " + mug +
                                       " --planners torabi,torabi-baseline --seeds 1 --out " +
                                       (dir_ / "c").string() + " --list --exploration aimed");
  ASSERT_EQ(out.status, 0) << out.output;
  const std::vector<std::string> lines = lines_of(out.output);
  ASSERT_EQ(lines.size(), 2u) << out.output;
  EXPECT_NE(lines[0].find("runs/mug-torabi-1'"), std::string::npos) << lines[0];
  EXPECT_EQ(lines[0].find("--baseline"), std::string::npos) << lines[0];
  EXPECT_NE(lines[0].find(" --exploration aimed"), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find("runs/mug-torabi-baseline-1'"), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find(" --planner torabi --baseline "), std::string::npos) << lines[1];
  EXPECT_EQ(lines[1].find("--exploration"), std::string::npos) << lines[1];
}

TEST_F(CompareCli, ListPrintsOneCommandPerRunAndRunsNothing) {
  const std::string mug = (fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json").string();
  const std::string table = (fs::path(INSITU_DATASETS_DIR) / "scenes/table.json").string();
  const auto out = testing::run_insitu("compare " + mug + " " + table +
                                       " --planners torabi,rear-side-voxel --seeds 2 --max-scans 7 --out " +
                                       (dir_ / "c").string() + " --list");
  ASSERT_EQ(out.status, 0) << out.output;
  const std::vector<std::string> lines = lines_of(out.output);
  ASSERT_EQ(lines.size(), 8u) << out.output;
  // Seed-major: every scene and planner at seed 1 first.
  const char* expected_ids[] = {"mug-torabi-1",  "mug-rear-side-voxel-1",  "table-torabi-1",
                                "table-rear-side-voxel-1", "mug-torabi-2", "mug-rear-side-voxel-2",
                                "table-torabi-2", "table-rear-side-voxel-2"};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    EXPECT_NE(lines[i].find("runs/" + std::string(expected_ids[i]) + "'"), std::string::npos) << lines[i];
    EXPECT_NE(lines[i].find(" scan "), std::string::npos);
    EXPECT_NE(lines[i].find("--max-scans 7"), std::string::npos);
    EXPECT_NE(lines[i].find("--seed " + std::to_string(i < 4 ? 1 : 2)), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(dir_ / "c"));
  EXPECT_EQ(testing::run_insitu("compare " + mug + " --planners nope --out " + (dir_ / "c").string()).status, 2);
}

// A folder stands for the *.json files directly in it, by name (datasets/suite is run as
// `compare datasets/suite`); a folder without one is bad input naming the folder. Without
// --planners the runs use scan's default planner.
TEST_F(CompareCli, AFolderStandsForItsSceneFiles) {
  std::ifstream in(fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json");
  nlohmann::json mug = nlohmann::json::parse(in);
  mug["objects"][0]["mesh"]["file"] = (fs::path(INSITU_DATASETS_DIR) / "meshes/mug.ply").string();
  const fs::path scenes = dir_ / "scenes", empty = dir_ / "empty";
  fs::create_directories(scenes / "nested");
  fs::create_directories(empty);
  for (const char* name : {"b.json", "a.json", "nested/c.json"})
    std::ofstream(scenes / name) << mug.dump();
  std::ofstream(scenes / "README.md") << "not a scene\n";
  std::ofstream(empty / "notes.txt") << "not a scene\n";

  EXPECT_EQ(scene_files({scenes}), (std::vector<fs::path>{scenes / "a.json", scenes / "b.json"}));
  // without --planners: scan's default planner
  const auto out = testing::run_insitu("compare " + scenes.string() + " --seeds 1 --out " +
                                       (dir_ / "c").string() + " --list");
  ASSERT_EQ(out.status, 0) << out.output;
  const std::vector<std::string> lines = lines_of(out.output);
  ASSERT_EQ(lines.size(), 2u) << out.output;
  const std::string a = " scan '" + (scenes / "a.json").string() + "'";
  const std::string b = " scan '" + (scenes / "b.json").string() + "'";
  EXPECT_NE(lines[0].find(a), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find(b), std::string::npos) << lines[1];
  EXPECT_NE(lines[0].find("runs/a-torabi-1'"), std::string::npos) << lines[0];
  EXPECT_NE(lines[0].find(" --planner torabi "), std::string::npos) << lines[0];

  const auto bad = testing::run_insitu("compare " + empty.string() + " --planners torabi --out " +
                                       (dir_ / "c").string() + " --list");
  EXPECT_EQ(bad.status, 2) << bad.output;
  const std::string message = ": scenes: a folder with no scene file (*.json) in it";
  EXPECT_NE(bad.output.find(empty.string() + message), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir_ / "c"));
}

// A bad scene stops compare before any run, with exit 2 and the scene's own message, and nothing
// written: a misspelt key, an object box out of the arm's reach, the arm at home in collision.
TEST_F(CompareCli, BadSceneExitsTwoBeforeAnyRun) {
  std::ifstream in(fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json");
  const nlohmann::json mug = nlohmann::json::parse(in);
  nlohmann::json misspelt = mug, far = mug, home = mug;
  misspelt["scanner"]["fov_degs"] = 45;
  home["obstacles"].push_back({{"sphere", {{"radius", 0.3}}}, {"pose", {{"xyz", {0.0, 0.0, 0.5}}}}});
  far["workspace"]["max"] = {4.0, 0.9, 1.2};
  far["object_bbox"] = {{"min", {3.4, -0.07, 0.105}}, {"max", {3.55, 0.08, 0.225}}};
  const struct {
    const char* name;
    const nlohmann::json& scene;
    const char* message;
  } cases[] = {{"misspelt", misspelt, "/scanner/fov_degs: unknown key"},
               {"far", far, "/object_bbox: out of the arm's reach"},
               {"home", home, "/robot/home_deg: the arm at its home configuration collides with"}};
  const std::string good = (fs::path(INSITU_DATASETS_DIR) / "scenes/table.json").string();
  for (const auto& c : cases) {
    nlohmann::json scene = c.scene;
    scene["objects"][0]["mesh"]["file"] = (fs::path(INSITU_DATASETS_DIR) / "meshes/mug.ply").string();
    const fs::path file = dir_ / (std::string(c.name) + ".json");
    std::ofstream(file) << scene.dump(2);
    for (const char* list : {"", " --list"}) {
      const auto out = testing::run_insitu("compare " + good + " " + file.string() +
                                           " --planners torabi --seeds 1 --out " + (dir_ / "c").string() + list);
      EXPECT_EQ(out.status, 2) << c.name << list << ": " << out.output;
      EXPECT_NE(out.output.find(file.string() + ": " + c.message), std::string::npos)
          << c.name << list << ": " << out.output;
      EXPECT_FALSE(fs::exists(dir_ / "c")) << c.name << list;
    }
  }
}

TEST_F(CompareCli, MergeBuildsTheTablesFromRunFolders) {
  const fs::path out = dir_ / "c";
  auto put = [&](const std::string& id, const nlohmann::json& report) {
    fs::create_directories(out / "runs" / id);
    std::ofstream(out / "runs" / id / "report.json") << report.dump(2);
  };
  put("mug-torabi-1", hand_made_report("mug", "torabi", 1, {0.5, 0.85, 0.92, 0.96}, "complete", 3.0, 100));
  put("mug-torabi-2", hand_made_report("mug", "torabi", 2, {0.5, 0.81, 0.93, 0.94}, "max_scans", 5.0, 120));
  put("mug-random-1", hand_made_report("mug", "random", 1, {0.5, 0.6}, "no_progress", 1.0, 10));
  fs::create_directories(out / "runs" / "unfinished");  // no report.json: left out
  const auto result = testing::run_insitu("compare --merge --out " + out.string());
  ASSERT_EQ(result.status, 0) << result.output;
  const std::string md = read_file(out / "compare.md");
  EXPECT_NE(md.find("| torabi | 2 | 2.0 | 3.0 | 4.0, 1/2 runs | 0.950 (0.940-0.960) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| random | 1 | not reached | not reached | not reached | 0.600 |"), std::string::npos) << md;
  // torabi before random: the registry's order.
  EXPECT_LT(md.find("| torabi |"), md.find("| random |"));
  const std::string runs = read_file(out / "runs.csv");
  // The first modeling scan is scan 2 (the first after the initial one), and none explores.
  EXPECT_NE(runs.find("mug,torabi,2,4,max_scans,2,3,,0.9400,5.000,,,,2,0.000,120.0,12.5"),
            std::string::npos)
      << runs;
  EXPECT_TRUE(fs::exists(out / "compare.csv"));
  // The page: compare.md's table and the scene's coverage plot, a line per planner; the dots
  // hold the mean over the seeds after each scan (a run that ended counts with its last value).
  const std::string html = read_file(out / "compare.html");
  EXPECT_NE(html.find("<td>torabi</td><td>2</td><td>2.0</td><td>3.0</td><td>4.0, 1/2 runs</td>"), std::string::npos)
      << html.substr(0, 3000);
  const std::string svg = svg_element(html, "coverage-mug");
  ASSERT_FALSE(svg.empty()) << html.substr(0, 3000);
  EXPECT_EQ(series_names(svg), (std::vector<std::string>{"torabi", "random"}));
  EXPECT_EQ(dot_values(svg, "torabi"), (std::vector<std::string>{"0.50", "0.83", "0.93", "0.95"}));
  EXPECT_EQ(dot_values(svg, "random"), (std::vector<std::string>{"0.50", "0.60"}));
  EXPECT_NE(svg.find(">mug: coverage per scan, mean over seeds</text>"), std::string::npos) << svg;
  // The same plot as a file of its own, for documents that link it.
  const std::string file = read_file(out / "coverage-mug.svg");
  EXPECT_EQ(file.rfind("<?xml", 0), 0u);
  EXPECT_NE(file.find(svg), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "coverage-mug.png"));
}

// Everything but the last `columns` columns (the wall-time ones) of each table row or CSV line.
std::string without_last_columns(const std::string& text, char separator, int columns) {
  std::istringstream in(text);
  std::string out;
  for (std::string line; std::getline(in, line);) {
    if (separator == '|' && line.size() > 2 && line.back() == '|') line.resize(line.size() - 2);
    for (int c = 0; c < columns; ++c) {
      const std::size_t at = line.rfind(separator);
      if (at != std::string::npos) line.resize(at);
    }
    out += line + "\n";
  }
  return out;
}

TEST_F(CompareCli, SameComparisonTwiceGivesTheSameTables) {
  const std::string mug = (fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json").string();
  std::string md[2], csv[2], runs[2], svg[2];
  for (int k = 0; k < 2; ++k) {
    const fs::path out = dir_ / ("c" + std::to_string(k));
    const auto result = testing::run_insitu("compare " + mug +
                                            " --planners torabi,occlusion-aware --seeds 1 --max-scans 3 "
                                            "--threads 2 --quiet --out " + out.string());
    ASSERT_EQ(result.status, 0) << result.output;
    md[k] = without_last_columns(read_file(out / "compare.md"), '|', 1);
    csv[k] = without_last_columns(read_file(out / "compare.csv"), ',', 3);
    runs[k] = without_last_columns(read_file(out / "runs.csv"), ',', 2);
    EXPECT_TRUE(fs::exists(out / "runs/mug-occlusion-aware-1/report.json"));
    svg[k] = read_file(out / "coverage-mug.svg");
    EXPECT_EQ(series_names(svg_element(read_file(out / "compare.html"), "coverage-mug")),
              (std::vector<std::string>{"torabi", "occlusion-aware"}));
    for (const char* planner : {"torabi", "occlusion-aware"})
      EXPECT_EQ(dot_values(svg[k], planner).size(), 3u) << planner;  // --max-scans 3
  }
  EXPECT_EQ(svg[0], svg[1]);
  EXPECT_EQ(md[0], md[1]);
  EXPECT_EQ(csv[0], csv[1]);
  EXPECT_EQ(runs[0], runs[1]);
  EXPECT_NE(runs[0].find("mug,occlusion-aware,1,3,max_scans"), std::string::npos) << runs[0];
}

}  // namespace
}  // namespace insitu
