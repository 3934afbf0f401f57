// `insitu scan` end to end (issue 5): the loop of the paper's Fig. 5 on the bundled scenes ends by
// itself, models the object, never touches the true scene, reports every scan as contract §4
// says, gives the same scans at any thread count, and drives an external executor, surviving a
// driver that dies.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/scan_run.h"
#include "pipeline/sim/evaluate.h"
#include "schemas/mesh_io.h"
#include "schemas/scene.h"
#include "stages/mesh_reconstruction.h"
#include "tests/support/heap_churn.h"
#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string scene_file(const std::string& name) {
  return std::string(INSITU_DATASETS_DIR) + "/scenes/" + name + ".json";
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("insitu_scan_loop_" + name);
  fs::remove_all(dir);
  return dir;
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// The worst pose error of the scans whose points joined the model, against the initial scan's
/// frame (the model's): how far registration let the model drift apart. Measured on the bundled
/// scenes (0.05 degrees of joint noise; the reported poses alone are off by up to ~4 mm and 0.3
/// degrees): mug 1.5 mm / 0.25 degrees, table 2.4 mm / 0.40 degrees.
constexpr double kMaxInLoopErrorMm = 3.0;
constexpr double kMaxInLoopErrorDeg = 0.5;

/// The whole run on a bundled scene: ends complete or no_progress, at least min_coverage (95%)
/// of the observable surface (judged again here from model.ply, against the true scene), no
/// contact. *second_tier_scans, if given, receives the number of modeling scans from the second
/// tier of the 15% rule.
void expect_full_run(const std::string& name, double min_coverage = 0.95,
                     int* second_tier_scans = nullptr) {
  const fs::path out = fresh_dir(name);
  ScanOptions options;
  options.scene_file = scene_file(name);
  options.out_dir = out;
  options.quiet = true;
  const RunReport report = run_scan(options);

  EXPECT_NE(report.termination, Termination::kMaxScans) << report.termination_detail;
  EXPECT_EQ(report.safety.collisions, 0);
  EXPECT_GT(report.safety.min_clearance_m, 0.0);
  int modeling = 0;
  int exploration = 0;
  for (const ScanRecord& s : report.scans) {
    modeling += s.kind == ScanKind::kModeling ? 1 : 0;
    exploration += s.kind == ScanKind::kExploration ? 1 : 0;
  }
  EXPECT_GT(modeling, 0);
  EXPECT_GT(exploration, 0);

  const Scene scene = load_scene(options.scene_file);
  const Evaluation scored = evaluate_model(scene, load_ply_points(out / "model.ply"), 0.005);
  EXPECT_GE(scored.coverage, min_coverage) << name << ": " << report.termination_detail;
  ASSERT_TRUE(report.scans.back().coverage.has_value());
  EXPECT_NEAR(*report.scans.back().coverage, scored.coverage, 1e-9);
  // The fused surface (surface.ply) against the scene's true surface: its vertices closer to it
  // than the model's points (each one scan's noise), covering as much.
  const Evaluation fused = evaluate_model(scene, load_ply_points(out / "surface.ply"), 0.005);
  EXPECT_LT(fused.accuracy_p95_m, 0.75 * scored.accuracy_p95_m) << name;
  EXPECT_LT(fused.accuracy_mean_m, 0.75 * scored.accuracy_mean_m) << name;
  EXPECT_GE(fused.coverage, scored.coverage - 0.01) << name;

  // report.json, contract §4.
  const nlohmann::json json = read_json(out / "report.json");
  EXPECT_EQ(json["scans"].size(), report.scans.size());
  EXPECT_EQ(json["totals"]["modeling_scans"], modeling);
  EXPECT_EQ(json["totals"]["exploration_scans"], exploration);
  std::set<std::string> stages;
  int second_tier = 0;
  for (const auto& s : json["scans"]) {
    EXPECT_EQ(s["joint_deg"].size(), 6u);
    EXPECT_EQ(s["scanner_pose"]["quat_wxyz"].size(), 4u);
    EXPECT_TRUE(s.contains("coverage"));
    // Every modeling scan says which tier of the 15% rule its viewpoint came from.
    EXPECT_EQ(s.contains("view_tier"), s["kind"] == "modeling");
    if (s.contains("view_tier")) {
      const int tier = s["view_tier"].get<int>();
      EXPECT_TRUE(tier == 1 || tier == 2) << tier;
      second_tier += tier == 2 ? 1 : 0;
      // A first-tier view sees more than 15% of the targets planned for.
      if (tier == 1) {
        EXPECT_GT(s["view_votes"].get<double>(), 0.15 * s["view_targets"].get<double>());
      }
    }
    for (const auto& [stage, ms] : s["stage_ms"].items()) stages.insert(stage);
  }
  if (second_tier_scans != nullptr) *second_tier_scans = second_tier;

  // Robot time: no scan's motion can be faster than the slowest joint allows for the straight
  // segment between the two views (the single-joint rest-to-rest time is subadditive, so no
  // path through more waypoints is faster); each scan takes the scanner's scan_time_s; the
  // totals are the sums.
  const JointRateLimits limits = scene.robot.scaled_rate_limits();
  double motion_total = 0, scan_total = 0;
  for (std::size_t i = 0; i < json["scans"].size(); ++i) {
    const auto& s = json["scans"][i];
    const double motion_s = s["motion_s"].get<double>();
    EXPECT_EQ(s["scan_s"].get<double>(), scene.scanner.scan_time_s);
    motion_total += motion_s;
    scan_total += s["scan_s"].get<double>();
    if (i == 0) {
      EXPECT_EQ(motion_s, 0.0);
      continue;
    }
    double fastest_s = 0;
    for (int j = 0; j < 6; ++j) {
      // 0.2 degrees off for the reported angles' noise (0.05 degrees sigma, both ends).
      const double d = std::max(0.0, std::abs(deg_to_rad(s["joint_deg"][j].get<double>() -
                                                         json["scans"][i - 1]["joint_deg"][j].get<double>())) -
                                         deg_to_rad(0.2));
      const double v = limits.velocity_rad_s[j], a = limits.acceleration_rad_s2[j];
      fastest_s = std::max(fastest_s, d >= v * v / a ? d / v + v / a : 2 * std::sqrt(d / a));
    }
    EXPECT_GE(motion_s, fastest_s - 1e-9) << "scan " << i;
  }
  EXPECT_NEAR(json["totals"]["motion_s"].get<double>(), motion_total, 1e-6);
  EXPECT_NEAR(json["totals"]["scan_s"].get<double>(), scan_total, 1e-6);
  EXPECT_NEAR(json["totals"]["robot_time_s"].get<double>(), motion_total + scan_total, 1e-6);
  for (const char* stage : {"scan", "move", "register", "integrate", "map_update", "targets", "nbv",
                            "view_configs", "roadmap_update", "explore", "path_search", "mesh"})
    EXPECT_TRUE(stages.count(stage)) << "no stage_ms." << stage;
  // The roadmap's times: the build, then one update per later planning iteration, each split
  // into SBIC-PRM's own work, the goal nodes and the bridge samples, which add up to no more
  // than the stage's time.
  const nlohmann::json& roadmap = json["totals"]["roadmap"];
  ASSERT_EQ(report.roadmap_phases.size(), report.roadmap_ms.size());
  EXPECT_EQ(roadmap["updates"].get<std::size_t>(), report.roadmap_ms.size() - 1);
  EXPECT_GT(roadmap["sbic_build_ms"].get<double>(), 0.0);
  EXPECT_LE(roadmap["sbic_build_ms"].get<double>(), roadmap["build_ms"].get<double>());
  EXPECT_LE(roadmap["sbic_update_max_ms"].get<double>(), roadmap["update_max_ms"].get<double>());
  for (std::size_t i = 0; i < report.roadmap_ms.size(); ++i) {
    const RoadmapPhases& p = report.roadmap_phases[i];
    EXPECT_GE(p.prm_ms, 0.0);
    EXPECT_GE(p.goal_nodes_ms, 0.0);
    EXPECT_GE(p.bridges_ms, 0.0);
    EXPECT_LE(p.prm_ms + p.goal_nodes_ms + p.bridges_ms, report.roadmap_ms[i] + 1e-6) << i;
  }
  for (const char* file :
       {"model.ply", "mesh.ply", "surface.ply", "workspace.bt", "trace.json", "report.html",
        "dataset/dataset.json"})
    EXPECT_TRUE(fs::exists(out / file)) << file;

  // The outputs a refactoring must not change, against the digests committed for this bundled
  // scene at seed 1 with the default options (scripts/output_digests.py, which updates them).
  const testing::Outcome digests =
      testing::run_command("python3 " + std::string(INSITU_SOURCE_DIR) +
                           "/scripts/output_digests.py --check-run " + name + " " + out.string());
  EXPECT_EQ(digests.status, 0) << digests.output;

  // The mesh does not depend on the heap: the written model, meshed again here after the heap
  // is churned (the run's meshing saw another heap), on this thread and on another, gives the
  // written mesh.
  const TriangleMesh written = load_mesh(out / "mesh.ply");
  const PointSet model = load_ply_points(out / "model.ply");
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const auto held = testing::churn_heap(20000 * static_cast<int>(seed), seed);
    MeshResult again;
    if (seed == 2)
      std::thread([&] { again = reconstruct_mesh(model); }).join();
    else
      again = reconstruct_mesh(model);
    ASSERT_EQ(again.mesh.num_triangles(), written.num_triangles()) << name << " seed " << seed;
    EXPECT_TRUE(again.mesh.triangles == written.triangles) << name << " seed " << seed;
  }

  // Registration keeps the model together: every scan has its error against the truth, and the
  // totals hold the worst of them.
  double worst_mm = 0.0, worst_deg = 0.0;
  int model_points_before = 0;
  for (const ScanRecord& s : report.scans) {
    ASSERT_TRUE(s.registration_error.has_value()) << "scan " << s.index;
    ASSERT_TRUE(s.reported_error.has_value()) << "scan " << s.index;
    if (s.model_points > model_points_before) {  // only scans whose points joined the model
      worst_mm = std::max(worst_mm, s.registration_error->object_m * 1e3);
      worst_deg = std::max(worst_deg, rad_to_deg(s.registration_error->rotation_rad));
    }
    model_points_before = s.model_points;
  }
  EXPECT_NEAR(report.scans.front().registration_error->object_m, 0.0, 1e-9);  // the model's own frame
  if (name != "chair") {  // the bound is measured on the mug and the table only
    EXPECT_LE(worst_mm, kMaxInLoopErrorMm) << name;
    EXPECT_LE(worst_deg, kMaxInLoopErrorDeg) << name;
  }
  EXPECT_NEAR(json["totals"]["max_registration_error"]["object_mm"].get<double>(), worst_mm, 1e-9);
  EXPECT_NEAR(json["totals"]["max_registration_error"]["rotation_deg"].get<double>(), worst_deg, 1e-9);
}

TEST(ScanLoop, MugEndsByItselfModelledAndSafe) { expect_full_run("mug"); }

TEST(ScanLoop, TableEndsByItselfModelledAndSafe) { expect_full_run("table"); }

// The chair ends by itself and safely, but short of 95%: the back rest's and back legs' rear
// faces (+x, 17% of the observable surface) and the seat's underside (-z, 21%) are seen from
// few viewpoints the UR10e can reach free of the chair, the floor and the wall (issue 5). It
// reaches 0.739 at seed 1 (0.682 with the paper's exploration), much of it from the second tier
// of the 15% rule (the paper's exploration without it: 0.586), so the bound fails if that tier
// stops working; the view space of schemas/view_tensor.h that spread all four spheres between
// 0.30 m and the box reached only 0.50.
TEST(ScanLoop, ChairEndsByItselfAndSafe) {
  int second_tier = 0;
  expect_full_run("chair", 0.65, &second_tier);
  EXPECT_GT(second_tier, 0);
}

// --min-view-fraction and --second-tier-fraction reach the planner: with a 25% bar and the
// second tier off, every modeling view sees more than 25% of the targets planned for and none
// comes from the second tier, and the run still ends by itself. (At the defaults the chair's
// seed-1 run takes views that see 16% and 20%, and second-tier ones; with the second tier off
// alone it ends no_progress after 19 scans at 0.586, as before the second tier was on.)
TEST(ScanLoop, TheViewRuleFollowsItsOptions) {
  const fs::path out = fresh_dir("view_rule");
  ScanOptions options;
  options.scene_file = scene_file("chair");
  options.out_dir = out;
  options.quiet = true;
  options.min_view_fraction = 0.25;
  options.second_tier_fraction = 0.0;
  const RunReport report = run_scan(options);
  EXPECT_EQ(report.termination, Termination::kNoProgress) << report.termination_detail;
  EXPECT_EQ(report.safety.collisions, 0);
  const nlohmann::json json = read_json(out / "report.json");
  EXPECT_EQ(json["min_view_fraction"].get<double>(), 0.25);
  EXPECT_EQ(json["second_tier_fraction"].get<double>(), 0.0);
  int modeling = 0;
  for (const auto& s : json["scans"]) {
    if (s["kind"] != "modeling") continue;
    ++modeling;
    EXPECT_EQ(s["view_tier"].get<int>(), 1);
    EXPECT_GT(s["view_votes"].get<double>(), 0.25 * s["view_targets"].get<double>());
  }
  EXPECT_GT(modeling, 0);
}

// The same scans at 1 and 3 threads, and with the iteration's stages run one at a time
// (--serial-stages) instead of side by side.
TEST(ScanLoop, SameScansAtAnyThreadCountAndStageOrder) {
  std::string models[3];
  nlohmann::json scans[3];
  const int threads[3] = {1, 3, 3};
  for (int i = 0; i < 3; ++i) {
    const fs::path out = fresh_dir("threads" + std::to_string(i));
    ScanOptions options;
    options.scene_file = scene_file("mug");
    options.out_dir = out;
    options.max_scans = 10;
    options.threads = threads[i];
    options.serial_stages = i == 2;
    options.quiet = true;
    run_scan(options);
    std::ifstream in(out / "model.ply", std::ios::binary);
    models[i].assign(std::istreambuf_iterator<char>(in), {});
    scans[i] = read_json(out / "report.json")["scans"];
  }
  for (int i = 1; i < 3; ++i) {
    SCOPED_TRACE(i == 1 ? "3 threads" : "3 threads, serial stages");
    ASSERT_EQ(scans[0].size(), scans[i].size());
    for (std::size_t k = 0; k < scans[0].size(); ++k) {
      EXPECT_EQ(scans[0][k]["kind"], scans[i][k]["kind"]) << "scan " << k;
      EXPECT_EQ(scans[0][k]["joint_deg"], scans[i][k]["joint_deg"]) << "scan " << k;
      // The executed (simplified) paths too: their length and their time.
      EXPECT_EQ(scans[0][k]["path_length_rad"], scans[i][k]["path_length_rad"]) << "scan " << k;
      EXPECT_EQ(scans[0][k]["motion_s"], scans[i][k]["motion_s"]) << "scan " << k;
    }
    EXPECT_TRUE(models[0] == models[i]) << "model.ply differs from the 1-thread run's";
  }
}

// Path simplification changes the paths and nothing else: with and without it (the paper's
// paths, --no-path-simplify) the same views are scanned and the same model is built, and the
// simplified paths are shorter and take less robot time, with no contact.
TEST(ScanLoop, SimplifiedPathsAreShorterAndChangeNoScan) {
  std::string models[2];
  nlohmann::json reports[2];
  for (int i = 0; i < 2; ++i) {
    const fs::path out = fresh_dir("simplify" + std::to_string(i));
    ScanOptions options;
    options.scene_file = scene_file("mug");
    options.out_dir = out;
    options.max_scans = 12;
    options.quiet = true;
    options.simplify_paths = i == 0;
    const RunReport report = run_scan(options);
    EXPECT_EQ(report.safety.collisions, 0);
    std::ifstream in(out / "model.ply", std::ios::binary);
    models[i].assign(std::istreambuf_iterator<char>(in), {});
    reports[i] = read_json(out / "report.json");
  }
  const nlohmann::json& simplified = reports[0]["scans"];
  const nlohmann::json& paper = reports[1]["scans"];
  ASSERT_EQ(simplified.size(), paper.size());
  for (std::size_t k = 0; k < paper.size(); ++k)
    EXPECT_EQ(simplified[k]["joint_deg"], paper[k]["joint_deg"]) << "scan " << k;
  EXPECT_TRUE(models[0] == models[1]) << "model.ply differs";
  EXPECT_LT(reports[0]["totals"]["path_length_rad"].get<double>(),
            0.9 * reports[1]["totals"]["path_length_rad"].get<double>());
  EXPECT_LT(reports[0]["totals"]["motion_s"].get<double>(), reports[1]["totals"]["motion_s"].get<double>());
}

// The paper-faithful baseline that issue 19's robot times are measured against: --baseline,
// the same build with its additions switched off (the paper's exploration, view order and
// paths, and no modeling stop), takes the very scans that main took at 12baea5, before them:
// tests/pipeline/baseline_12baea5_mug.json holds each scan's kind and reported joints from
// that commit's `insitu scan datasets/scenes/mug.json --seed 1`.
TEST(ScanLoop, TheBaselineTakesTheScansOfMainAt12baea5) {
  const nlohmann::json recorded =
      read_json(fs::path(INSITU_SOURCE_DIR) / "tests/pipeline/baseline_12baea5_mug.json");
  const fs::path out = fresh_dir("baseline");
  ScanOptions options;
  options.scene_file = scene_file("mug");
  options.out_dir = out;
  options.quiet = true;
  options.baseline = true;
  const RunReport report = run_scan(options);
  EXPECT_EQ(report.termination, Termination::kComplete) << report.termination_detail;
  const nlohmann::json json = read_json(out / "report.json");
  EXPECT_EQ(json.value("baseline", false), true);
  const nlohmann::json& scans = json["scans"];
  const nlohmann::json& expected = recorded["scans"];
  ASSERT_EQ(scans.size(), expected.size());
  for (std::size_t k = 0; k < scans.size(); ++k) {
    EXPECT_EQ(scans[k]["kind"], expected[k]["kind"]) << "scan " << k;
    for (std::size_t j = 0; j < 6; ++j)
      EXPECT_NEAR(scans[k]["joint_deg"][j].get<double>(), expected[k]["joint_deg"][j].get<double>(),
                  1e-9)
          << "scan " << k << ", joint " << j + 1;
  }
}

// A home that does not look at the object box: the mug's with the base turned half a turn.
// Before the box's faces gave the first targets (stages/attempts.h), the run ended after the
// initial scan with nothing modelled; now it turns to the box, explores toward it and models
// the mug.
TEST(ScanLoop, AHomeThatMissesTheBoxStillFindsTheObject) {
  nlohmann::json scene = read_json(scene_file("mug"));
  scene["robot"]["home_deg"][0] = scene["robot"]["home_deg"][0].get<double>() - 180.0;
  for (auto& object : scene["objects"])
    if (object.contains("mesh"))
      object["mesh"]["file"] = std::string(INSITU_DATASETS_DIR) + "/scenes/" +
                               object["mesh"]["file"].get<std::string>();
  const fs::path out = fresh_dir("home_away");
  fs::create_directories(out);
  const fs::path file = out / "mug_away.json";
  std::ofstream(file) << scene.dump(1);
  ScanOptions options;
  options.scene_file = file.string();
  options.out_dir = out / "run";
  options.max_scans = 10;
  options.quiet = true;
  const RunReport report = run_scan(options);
  EXPECT_EQ(report.safety.collisions, 0);
  ASSERT_TRUE(report.scans.front().coverage.has_value());
  EXPECT_EQ(*report.scans.front().coverage, 0.0) << "the home scan should miss the mug";
  EXPECT_EQ(report.termination, Termination::kMaxScans) << report.termination_detail;
  EXPECT_GT(report.scans.back().model_points, 0);
  EXPECT_GT(*report.scans.back().coverage, 0.3);
}

TEST(ScanLoop, ExternalExecutorDrivesTheLoop) {
  const fs::path out = fresh_dir("external");
  const std::string driver = std::string(INSITU_BINARY) + " sim-driver " + scene_file("mug") + " --seed 1";
  const testing::Outcome r = testing::run_insitu("scan " + scene_file("mug") + " --out " + out.string() +
                                                 " --max-scans 3 --quiet --executor '" + driver + "'");
  ASSERT_EQ(r.status, 0) << r.output;
  const nlohmann::json report = read_json(out / "report.json");
  EXPECT_EQ(report["scans"].size(), 3u);
  EXPECT_EQ(report["termination"], "max_scans");
  EXPECT_GT(report["safety"]["checked_configurations"].get<int>(), 0);
}

TEST(ScanLoop, DriverThatDiesEndsTheRunWithTheModelSoFarSaved) {
  const fs::path out = fresh_dir("dying");
  // `sed -u 4q` passes hello and three requests, line by line, then closes the driver's input: the
  // driver exits and insitu waits for an answer in vain.
  const std::string driver = "sed -u 4q | " + std::string(INSITU_BINARY) + " sim-driver " +
                             scene_file("mug") + " --seed 1";
  const testing::Outcome r = testing::run_insitu("scan " + scene_file("mug") + " --out " + out.string() +
                                                 " --quiet --executor '" + driver + "'");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("external executor"));
  ASSERT_TRUE(fs::exists(out / "model.ply"));
  EXPECT_GT(load_ply_points(out / "model.ply").size(), 100u);
  const nlohmann::json report = read_json(out / "report.json");
  EXPECT_THAT(report["termination_detail"].get<std::string>(), HasSubstr("external executor failed"));
  EXPECT_GE(report["scans"].size(), 1u);
}

// --exploration aimed against the paper's exploration on the mug, 20 scans each: the paper's
// MER over the roadmap's random nodes spends all of them exploring (its first modeling scan is
// later), while the aimed views, the likely paths to the free views the roadmap cannot reach
// and the focused weights reach modeling views sooner and model more of the mug, with no
// contact. Every exploration scan but a last one has its realised gain in report.json.
TEST(ScanLoop, AimedExplorationModelsSoonerThanThePapers) {
  RunReport reports[2];
  nlohmann::json scans[2];
  for (int i = 0; i < 2; ++i) {
    const fs::path out = fresh_dir(i == 0 ? "explore_aimed" : "explore_paper");
    ScanOptions options;
    options.scene_file = scene_file("mug");
    options.out_dir = out;
    options.max_scans = 20;
    options.quiet = true;
    options.exploration = i == 0 ? "aimed" : "paper";
    reports[i] = run_scan(options);
    scans[i] = read_json(out / "report.json")["scans"];
    EXPECT_EQ(reports[i].safety.collisions, 0) << options.exploration;
  }
  const auto first_modeling = [](const nlohmann::json& list) {
    for (const auto& s : list)
      if (s["kind"] == "modeling") return s["index"].get<int>();
    return static_cast<int>(list.size());
  };
  EXPECT_LT(first_modeling(scans[0]), first_modeling(scans[1]));
  ASSERT_TRUE(reports[0].scans.back().coverage && reports[1].scans.back().coverage);
  EXPECT_GT(*reports[0].scans.back().coverage, *reports[1].scans.back().coverage + 0.1);
  for (const nlohmann::json& list : scans)
    for (std::size_t k = 0; k + 1 < list.size(); ++k)
      if (list[k]["kind"] == "exploration") {
        ASSERT_TRUE(list[k].contains("exploration_realised_gain")) << "scan " << k;
        EXPECT_GE(list[k]["exploration_realised_gain"].get<double>(), 0.0);
      }
}


// On a lamp between two shelf boards (the suite's 09_lamp_shelf), exploration views from near
// the same place keep seeing little: no exploration view is taken twice (the reported scanner
// poses of two exploration scans are never within 4 cm and 14 degrees of each other, inside
// the 5 cm and 15 degrees of the rule, for the joint noise), and the run ends by itself.
TEST(ScanLoop, AimedExplorationTakesNoViewTwice) {
  const fs::path out = fresh_dir("explore_no_repeat");
  ScanOptions options;
  options.scene_file = std::string(INSITU_DATASETS_DIR) + "/suite/09_lamp_shelf.json";
  options.out_dir = out;
  options.quiet = true;
  options.exploration = "aimed";
  const RunReport report = run_scan(options);
  EXPECT_NE(report.termination, Termination::kMaxScans) << report.termination_detail;
  EXPECT_EQ(report.safety.collisions, 0);
  const nlohmann::json scans = read_json(out / "report.json")["scans"];
  std::vector<Eigen::Vector3d> origins, axes;
  for (const auto& s : scans) {
    if (s["kind"] != "exploration") continue;
    const auto& xyz = s["scanner_pose"]["xyz"];
    const auto& q = s["scanner_pose"]["quat_wxyz"];
    origins.emplace_back(xyz[0].get<double>(), xyz[1].get<double>(), xyz[2].get<double>());
    axes.push_back(Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(),
                                      q[3].get<double>())
                       .normalized() *
                   Eigen::Vector3d::UnitZ());
  }
  ASSERT_GE(origins.size(), 4u);
  for (std::size_t i = 0; i < origins.size(); ++i)
    for (std::size_t j = i + 1; j < origins.size(); ++j)
      EXPECT_FALSE((origins[i] - origins[j]).norm() <= 0.04 &&
                   axes[i].dot(axes[j]) >= std::cos(14.0 * M_PI / 180.0))
          << "exploration scans " << i << " and " << j << " are the same view";
}

}  // namespace
}  // namespace insitu
