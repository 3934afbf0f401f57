// The command line end to end: exit statuses, messages naming the file and the field, the files
// a scan writes, nothing written on failure, and the same scans at any thread count.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "schemas/dataset.h"
#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;
const auto run = testing::run_insitu;

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("insitu_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The bundled chair scene with one change, written into the test's folder (mesh paths in the
  // chair scene are none, so it can move).
  fs::path chair_with(const std::function<void(nlohmann::json&)>& edit) {
    std::ifstream in(fs::path(INSITU_DATASETS_DIR) / "scenes/chair.json");
    nlohmann::json scene = nlohmann::json::parse(in);
    edit(scene);
    const fs::path file = dir_ / "scene.json";
    std::ofstream(file) << scene.dump(2);
    return file;
  }

  fs::path dir_;
};

TEST_F(CliTest, HelpListsTheCommands) {
  const Outcome help = run("--help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.output.find("scan"), std::string::npos);
  const Outcome scan_help = run("scan --help");
  EXPECT_EQ(scan_help.status, 0);
  for (const char* option : {"--out", "--seed", "--threads", "--max-scans", "--planner"})
    EXPECT_NE(scan_help.output.find(option), std::string::npos) << option;
}

// The first scan alone (--max-scans 1): the loop itself is tested in scan_loop_test.cpp.
TEST_F(CliTest, ScanWritesTheInitialScanAsADatasetAndAReport) {
  const fs::path out = dir_ / "run";
  const Outcome r = run("scan " + std::string(INSITU_DATASETS_DIR) +
                        "/scenes/chair.json --quiet --seed 3 --max-scans 1 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  ASSERT_TRUE(fs::exists(out / "dataset/scans/0000.png"));
  const Dataset dataset = read_dataset(out / "dataset");
  ASSERT_EQ(dataset.scans.size(), 1u);
  const Scan scan = read_scan(dataset, 0);
  int hits = 0;
  for (float range : scan.image.range_m) hits += RangeImage::is_hit(range);
  // The home view is aimed at the chair: a good part of the image sees something.
  EXPECT_GT(hits, static_cast<int>(scan.image.size() / 10));

  const nlohmann::json report = nlohmann::json::parse(read_file(out / "report.json"));
  EXPECT_EQ(report["scene"], "chair");
  EXPECT_EQ(report["seed"], 3);
  EXPECT_EQ(report["planner"], "torabi");
  ASSERT_EQ(report["scans"].size(), 1u);
  EXPECT_EQ(report["scans"][0]["kind"], "initial");
  EXPECT_EQ(report["scans"][0]["joint_deg"].size(), 6u);
  EXPECT_EQ(report["scans"][0]["scanner_pose"]["quat_wxyz"].size(), 4u);
  EXPECT_TRUE(report["scans"][0]["stage_ms"].contains("scan"));
  EXPECT_EQ(report["safety"]["collisions"], 0);
  EXPECT_GT(report["safety"]["min_clearance_m"].get<double>(), 0.0);
  EXPECT_EQ(report["totals"]["scans"], 1);
  // trace.json: one complete event per stage, each on its worker's track, in order there.
  const nlohmann::json trace = nlohmann::json::parse(read_file(out / "trace.json"));
  std::map<int, double> track_end_us;
  std::set<std::string> names;
  for (const auto& e : trace["traceEvents"]) {
    if (e["ph"] != "X") continue;
    names.insert(e["name"].get<std::string>());
    const int tid = e["tid"].get<int>();
    const double ts = e["ts"].get<double>(), dur = e["dur"].get<double>();
    EXPECT_GE(dur, 0.0);
    EXPECT_GE(ts + 1e-6, track_end_us[tid]) << "events on one track overlap";
    track_end_us[tid] = ts + dur;
    EXPECT_EQ(e["args"]["iteration"], 0);
  }
  EXPECT_TRUE(names.count("scan") && names.count("move")) << trace.dump();
  // Every output of contract §4, and a model and mesh that re-playing the dataset reproduces exactly.
  for (const char* name : {"model.ply", "mesh.ply", "surface.ply", "workspace.bt", "trace.json"})
    EXPECT_TRUE(fs::exists(out / name)) << name;
  EXPECT_GT(report["scans"][0]["model_points"].get<int>(), 1000);
  EXPECT_GT(report["scans"][0]["targets"].get<int>(), 0);
  EXPECT_GT(report["scans"][0]["coverage"].get<double>(), 0.05);
  const Outcome replay = run("process " + (out / "dataset").string() + " --quiet --out " +
                             (dir_ / "replay").string());
  ASSERT_EQ(replay.status, 0) << replay.output;
  EXPECT_TRUE(read_file(out / "model.ply") == read_file(dir_ / "replay/model.ply"));
  EXPECT_TRUE(read_file(out / "mesh.ply") == read_file(dir_ / "replay/mesh.ply"));
  EXPECT_TRUE(read_file(out / "surface.ply") == read_file(dir_ / "replay/surface.ply"));
  // The dataset's pose is the report's pose.
  const auto& xyz = report["scans"][0]["scanner_pose"]["xyz"];
  EXPECT_NEAR(xyz[0].get<double>(), dataset.scans[0].X_WS.translation().x(), 1e-12);
}

TEST_F(CliTest, SameScansAtAnyThreadCount) {
  const std::string scene = std::string(INSITU_DATASETS_DIR) + "/scenes/table.json";
  const std::string few = " --quiet --max-scans 4";
  ASSERT_EQ(run("scan " + scene + few + " --threads 1 --out " + (dir_ / "t1").string()).status, 0);
  ASSERT_EQ(run("scan " + scene + few + " --threads 2 --out " + (dir_ / "t2").string()).status, 0);
  for (const char* png : {"0000.png", "0001.png", "0002.png", "0003.png"})
    EXPECT_EQ(read_file(dir_ / "t1/dataset/scans" / png), read_file(dir_ / "t2/dataset/scans" / png)) << png;
  EXPECT_EQ(read_file(dir_ / "t1/dataset/dataset.json"), read_file(dir_ / "t2/dataset/dataset.json"));
  for (const char* out : {"model.ply", "mesh.ply", "surface.ply", "workspace.bt"})
    EXPECT_EQ(read_file(dir_ / "t1" / out), read_file(dir_ / "t2" / out)) << out;
  // A different seed changes the noise.
  ASSERT_EQ(run("scan " + scene + " --quiet --max-scans 1 --seed 9 --out " + (dir_ / "s9").string()).status, 0);
  EXPECT_NE(read_file(dir_ / "t1/dataset/scans/0000.png"), read_file(dir_ / "s9/dataset/scans/0000.png"));
}

// Not on a terminal (the test reads a pipe), progress is one plain line per scan, then Table 1
// and the closing line; --quiet silences all of it.
TEST_F(CliTest, ProgressIsPlainLinesOffATerminalAndQuietSilencesIt) {
  const std::string scene = std::string(INSITU_DATASETS_DIR) + "/scenes/mug.json";
  const Outcome r = run("scan " + scene + " --max-scans 2 --out " + (dir_ / "p").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find('\r'), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("\033["), std::string::npos) << r.output;
  EXPECT_TRUE(std::regex_search(
      r.output, std::regex("(^|\n)insitu scan: iteration 0 \\(initial\\): [0-9]+ targets, coverage "
                           "[01]\\.[0-9]{3}, [0-9]+\\.[0-9] s: the initial scan, at the home "
                           "configuration\n")))
      << r.output;
  EXPECT_TRUE(std::regex_search(
      r.output, std::regex("\ninsitu scan: iteration 1 \\((modeling|exploration)\\): [0-9]+ targets, "
                           "coverage [01]\\.[0-9]{3}, [0-9]+\\.[0-9] s: [^\n]+\n")))
      << r.output;
  EXPECT_NE(r.output.find("Table 1 (Torabi & Gupta 2012): mean time per iteration over 2 iterations\n"),
            std::string::npos)
      << r.output;
  EXPECT_TRUE(std::regex_search(r.output, std::regex("\nscanning +[0-9.]+ ms +25 s +scan\n")))
      << r.output;
  EXPECT_TRUE(std::regex_search(r.output, std::regex("\ninsitu scan: 2 scan\\(s\\), termination max_scans")))
      << r.output;

  const Outcome p = run("process " + (dir_ / "p/dataset").string() + " --out " + (dir_ / "q").string());
  ASSERT_EQ(p.status, 0) << p.output;
  // process labels each scan with the kind the dataset recorded for it.
  std::smatch kind;
  ASSERT_TRUE(std::regex_search(r.output, kind, std::regex("\ninsitu scan: iteration 1 \\(([a-z]+)\\)")));
  EXPECT_TRUE(std::regex_search(
      p.output, std::regex("(^|\n)insitu process: iteration 1 \\(" + kind[1].str() + ", 2 in all\\): [0-9]+ "
                           "targets, [0-9]+\\.[0-9] s: [0-9]+ model points, registration [a-z_]+\n")))
      << p.output;
  EXPECT_NE(p.output.find("Table 1 (Torabi"), std::string::npos) << p.output;

  const Outcome quiet = run("scan " + scene + " --quiet --max-scans 2 --out " + (dir_ / "s").string());
  ASSERT_EQ(quiet.status, 0) << quiet.output;
  EXPECT_EQ(quiet.output.find("insitu scan"), std::string::npos) << quiet.output;
  EXPECT_EQ(quiet.output.find("Table 1"), std::string::npos) << quiet.output;
}

struct BadScene {
  const char* name;
  std::function<void(nlohmann::json&)> edit;
  const char* message;  // regex the error must match (after the file name)
};

TEST_F(CliTest, BadScenesExitTwoNamingFileAndFieldAndWriteNothing) {
  const std::vector<BadScene> cases = {
      {"misspelt key", [](nlohmann::json& s) { s["scanner"]["fov_degs"] = 45; },
       "/scanner/fov_degs: unknown key"},
      {"wrong type", [](nlohmann::json& s) { s["workspace"]["resolution_m"] = "fine"; },
       "/workspace/resolution_m: expected number"},
      {"missing mesh",
       [](nlohmann::json& s) { s["objects"].push_back({{"mesh", {{"file", "nope/missing.ply"}}}}); },
       "/objects/8/mesh/file: mesh file not found, tried .*nope/missing.ply"},
      {"box outside workspace",
       [](nlohmann::json& s) { s["object_bbox"]["max"] = {3.0, 0.2, 0.9}; },
       "/object_bbox: lies outside the workspace"},
      {"box out of the arm's reach",
       [](nlohmann::json& s) {
         s["workspace"]["max"] = {4.0, 1.1, 1.6};
         s["object_bbox"] = {{"min", {3.4, -0.2, 0.0}}, {"max", {3.8, 0.2, 0.9}}};
       },
       "/object_bbox: out of the arm's reach: from none of the 4096 view positions around it"},
      {"home in collision",
       [](nlohmann::json& s) {
         s["obstacles"].push_back({{"sphere", {{"radius", 0.3}}}, {"pose", {{"xyz", {0.35, -0.15, 1.0}}}}});
       },
       "/robot/home_deg: the arm at its home configuration collides with /obstacles/4"},
  };
  for (const BadScene& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path scene = chair_with(c.edit);
    const fs::path out = dir_ / "out";
    const Outcome r = run("scan " + scene.string() + " --out " + out.string());
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(std::regex_search(r.output, std::regex(std::regex_replace(
                                                scene.string(), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
                                            ": " + c.message)))
        << r.output;
    EXPECT_FALSE(fs::exists(out / "report.json"));
    EXPECT_FALSE(fs::exists(out / "dataset"));
  }
}

TEST_F(CliTest, MissingSceneFileAndBadOptionsExitTwo) {
  const Outcome missing = run("scan " + (dir_ / "absent.json").string() + " --out " + (dir_ / "o").string());
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.output.find("absent.json"), std::string::npos) << missing.output;
  const std::string scene = std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json";
  EXPECT_EQ(run("scan " + scene + " --out " + (dir_ / "o").string() + " --threads 0").status, 2);
  EXPECT_EQ(run("scan " + scene + " --out " + (dir_ / "o").string() + " --planner nope").status, 2);
  EXPECT_EQ(run("scan " + scene).status, 2);  // --out is required
  // The view rule's shares: each bad one names its option, and nothing is written.
  for (const char* bad : {"--min-view-fraction 1", "--min-view-fraction -0.1",
                          "--second-tier-fraction 0.2", "--second-tier-fraction -1",
                          "--planner random --min-view-fraction 0.1",
                          "--planner random --second-tier-fraction 0"}) {
    const Outcome r = run("scan " + scene + " --out " + (dir_ / "rule").string() + " " + bad);
    EXPECT_EQ(r.status, 2) << bad;
    const std::string option = std::string(bad).find("--min-view") != std::string::npos
                                   ? "--min-view-fraction"
                                   : "--second-tier-fraction";
    EXPECT_NE(r.output.find(option), std::string::npos) << bad << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "rule")) << bad;
  }
  // The modeling stop's options, and --baseline beside an option it fixes.
  for (const auto& [bad, option] : std::vector<std::pair<std::string, std::string>>{
           {"--modeling-stop-scans -1", "--modeling-stop-scans"},
           {"--modeling-stop-fraction 1", "--modeling-stop-fraction"},
           {"--modeling-stop-fraction -0.5", "--modeling-stop-fraction"},
           {"--baseline --exploration aimed", "--exploration"},
           {"--baseline --view-order travel", "--view-order"},
           {"--baseline --no-path-simplify", "--no-path-simplify"},
           {"--baseline --modeling-stop-scans 2", "--modeling-stop-scans"},
           {"--targets all", "--targets"},
           {"--baseline --targets boundary", "--targets"},
           {"--baseline --part-tier", "--part-tier"}}) {
    const Outcome r = run("scan " + scene + " --out " + (dir_ / "stop").string() + " " + bad);
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.output.find(option), std::string::npos) << bad << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "stop")) << bad;
  }
  EXPECT_EQ(run("frobnicate").status, 2);
}

}  // namespace
}  // namespace insitu
