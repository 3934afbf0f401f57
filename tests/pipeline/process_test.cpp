// `insitu process` end to end: a dataset recorded from the simulator (several views of the mug)
// is rebuilt into a model that lies on the true surface, a mesh and a map; bad datasets exit 2,
// naming the file and the field, and write nothing.

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <octomap/OcTree.h>

#include "kernels/kdtree.h"
#include "kernels/range_to_points.h"
#include "pipeline/perception.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/dataset.h"
#include "tests/support/run_insitu.h"
#include "schemas/mesh_io.h"
#include "schemas/png_io.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;
const auto run = testing::run_insitu;

const char* const kOutputs[] = {"model.ply", "mesh.ply", "workspace.bt", "report.json", "trace.json",
                                "report.html"};

class ProcessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One folder per process: CTest runs each test of this suite as a process of its own.
    root_ = fs::temp_directory_path() / ("insitu_process_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    scene_ = std::make_unique<Scene>(load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/mug.json"));
    SimExecutor executor(*scene_, /*seed=*/5);
    DatasetWriter writer(root_ / "dataset", scene_->scanner, scene_->workspace, scene_->object_bbox);
    // Pan the base joint around home: overlapping views of the mug from the robot's side.
    const JointVector home = executor.true_configuration();
    int index = 0;
    for (double pan_deg : {0.0, 8.0, -8.0, 14.0}) {
      JointVector q = home;
      q[0] += deg_to_rad(pan_deg);
      q[4] += deg_to_rad(-0.5 * pan_deg);
      ASSERT_TRUE(executor.move(time_path({executor.reported_configuration(), q},
                                          scene_->robot.scaled_rate_limits())))
          << pan_deg;
      writer.add(executor.scan(index++));
    }
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static fs::path root_;
  static std::unique_ptr<Scene> scene_;
};

fs::path ProcessTest::root_;
std::unique_ptr<Scene> ProcessTest::scene_;

TEST_F(ProcessTest, RebuildsAModelOnTheTrueSurfaceWithMeshAndMap) {
  const fs::path out = root_ / "out";
  const Outcome r = run("process " + (root_ / "dataset").string() + " --quiet --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* name : kOutputs) EXPECT_TRUE(fs::exists(out / name)) << name;

  const PointSet model = load_ply_points(out / "model.ply");
  ASSERT_GT(model.size(), 1000u);
  ASSERT_TRUE(model.has_normals());
  // Every model point lies inside the object box and on the true mug surface: registration and
  // integration together are within a few millimetres (noise 1 mm, joint noise 0.05 deg).
  World world(*scene_);
  std::size_t near_surface = 0;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d p = model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>();
    EXPECT_TRUE(scene_->object_bbox.contains(p));
    near_surface += world.distance_to_surface_m(p, ShapeSet::kObject, 0.01) <= 0.003;
  }
  EXPECT_GT(static_cast<double>(near_surface) / model.size(), 0.99);

  const TriangleMesh mesh = load_mesh(out / "mesh.ply");
  EXPECT_GT(mesh.num_triangles(), 100);

  octomap::OcTree tree(0.1);
  std::ifstream bt(out / "workspace.bt", std::ios::binary);
  ASSERT_TRUE(tree.readBinary(bt));
  EXPECT_DOUBLE_EQ(tree.getResolution(), scene_->workspace.resolution_m);
  EXPECT_GT(tree.getNumLeafNodes(), 100u);

  const nlohmann::json report = nlohmann::json::parse(std::ifstream(out / "report.json"));
  ASSERT_EQ(report["scans"].size(), 4u);
  for (const char* stage : {"ingest", "register", "map_update", "integrate", "targets"})
    EXPECT_TRUE(report["scans"][1]["stage_ms"].contains(stage)) << stage;
  EXPECT_GT(report["scans"][3]["model_points"].get<int>(), report["scans"][0]["model_points"].get<int>());
  EXPECT_EQ(report["scans"][1]["registration"], "converged");

  // `evaluate` scores it: four views from the robot's side see part of the mug, accurately.
  const Outcome scored = run("evaluate " + scene_->file.string() + " " + (out / "model.ply").string() +
                             " --tolerance-m 0.005 2>/dev/null");
  ASSERT_EQ(scored.status, 0) << scored.output;
  const nlohmann::json evaluation = nlohmann::json::parse(scored.output);
  EXPECT_GT(evaluation["coverage"].get<double>(), 0.3);
  EXPECT_LT(evaluation["coverage"].get<double>(), 0.95);
  EXPECT_LT(evaluation["accuracy_mean_m"].get<double>(), 0.002);
}

TEST_F(ProcessTest, SameResultAtAnyThreadCount) {
  ASSERT_EQ(run("process " + (root_ / "dataset").string() + " --quiet --threads 1 --out " +
                (root_ / "t1").string()).status, 0);
  ASSERT_EQ(run("process " + (root_ / "dataset").string() + " --quiet --threads 2 --out " +
                (root_ / "t2").string()).status, 0);
  for (const char* name : {"model.ply", "workspace.bt", "mesh.ply"}) {
    std::stringstream a, b;
    a << std::ifstream(root_ / "t1" / name, std::ios::binary).rdbuf();
    b << std::ifstream(root_ / "t2" / name, std::ios::binary).rdbuf();
    EXPECT_TRUE(a.str() == b.str()) << name;
  }
}

// --refine-poses: the poses are refined together after each scan and the model integrated again
// at them. The model stays on the true surface, the stage is in the report, and the result does
// not depend on the thread count.
TEST_F(ProcessTest, RefinedPosesGiveTheSameModelAtAnyThreadCount) {
  for (int threads : {1, 2})
    ASSERT_EQ(run("process " + (root_ / "dataset").string() + " --quiet --refine-poses --threads " +
                  std::to_string(threads) + " --out " + (root_ / ("r" + std::to_string(threads))).string())
                  .status,
              0);
  std::stringstream a, b;
  a << std::ifstream(root_ / "r1/model.ply", std::ios::binary).rdbuf();
  b << std::ifstream(root_ / "r2/model.ply", std::ios::binary).rdbuf();
  EXPECT_TRUE(a.str() == b.str());
  const nlohmann::json report = nlohmann::json::parse(std::ifstream(root_ / "r1/report.json"));
  for (std::size_t i = 0; i < report["scans"].size(); ++i)
    EXPECT_TRUE(report["scans"][i]["stage_ms"].contains("refine")) << i;
  const PointSet model = load_ply_points(root_ / "r1/model.ply");
  ASSERT_GT(model.size(), 1000u);
  World world(*scene_);
  std::size_t near_surface = 0;
  for (std::size_t i = 0; i < model.size(); ++i)
    near_surface += world.distance_to_surface_m(model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>(),
                                                ShapeSet::kObject, 0.01) <= 0.003;
  EXPECT_GT(static_cast<double>(near_surface) / model.size(), 0.99);
}

// The mean distance of scan `index`'s returns in the object box, placed at X_WS, to the
// model's surface (along the normal of the nearest model point, within 1 cm; no such point
// counts as 1 cm): the model holds a scan's points where its model_pose puts them, so placed
// there they lie closest to it.
double mean_distance_to_model_m(const Dataset& dataset, int index, const Pose& X_WS,
                                const PointSet& model, const KdTree& tree) {
  const Scan scan = read_scan(dataset, static_cast<std::size_t>(index));
  std::vector<float> xyz(3 * scan.image.size());
  std::vector<std::uint32_t> pixel(scan.image.size());
  const std::size_t n = range_image_to_points(scan.image, dataset.scanner, X_WS, dataset.object_bbox,
                                              0.0, xyz.data(), pixel.data());
  double sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    constexpr float kFar = 0.01f;
    std::uint32_t q = 0;
    float d2 = 0;
    if (!tree.nearest(&xyz[3 * i], kFar, &q, &d2)) {
      sum += kFar;
      continue;
    }
    const Eigen::Vector3f d = Eigen::Vector3f(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]) -
                              model.xyz().col(static_cast<Eigen::Index>(q));
    sum += std::abs(d.dot(model.normals().col(static_cast<Eigen::Index>(q))));
  }
  return n == 0 ? 1.0 : sum / static_cast<double>(n);
}

Pose model_pose(const nlohmann::json& scan) {
  const auto& pose = scan["model_pose"];
  const auto xyz = pose["xyz"].get<std::array<double, 3>>();
  return pose_from_xyz_quat_wxyz(Eigen::Vector3d(xyz[0], xyz[1], xyz[2]),
                                 pose["quat_wxyz"].get<std::array<double, 4>>());
}

// report.json's model_pose of each scan is where the model holds that scan's points, with and
// without the refinement: placed there, the scan's returns lie closer to the model's surface
// than at the reported pose (registration moved them there) or 3 mm off it.
TEST_F(ProcessTest, ModelPoseIsWhereTheModelHoldsEachScan) {
  const Dataset dataset = read_dataset(root_ / "dataset");
  for (const char* flags : {"", " --refine-poses"}) {
    SCOPED_TRACE(flags);
    const fs::path out = root_ / (std::string("pose") + (flags[0] ? "_refined" : ""));
    ASSERT_EQ(run("process " + (root_ / "dataset").string() + " --quiet" + flags + " --out " + out.string()).status, 0);
    const PointSet model = load_ply_points(out / "model.ply");
    ASSERT_TRUE(model.has_normals());
    KdTree tree;
    tree.build(model.size(), model.xyz().data());
    const nlohmann::json report = nlohmann::json::parse(std::ifstream(out / "report.json"));
    int moved = 0;
    for (const auto& scan : report["scans"]) {
      const int index = scan["index"];
      SCOPED_TRACE(::testing::Message() << "scan " << index);
      const Pose X = model_pose(scan);
      const Pose& X_reported = dataset.scans[static_cast<std::size_t>(index)].X_WS;
      const double at_model = mean_distance_to_model_m(dataset, index, X, model, tree);
      EXPECT_LT(at_model, 0.001);
      Pose off = X;
      off.translation() += Eigen::Vector3d(0.003, -0.003, 0.0) / std::sqrt(2.0);
      EXPECT_LT(at_model, mean_distance_to_model_m(dataset, index, off, model, tree));
      if (X.isApprox(X_reported, 1e-12)) continue;
      ++moved;
      EXPECT_LT(at_model, mean_distance_to_model_m(dataset, index, X_reported, model, tree));
    }
    EXPECT_GE(moved, 2);  // registration (and the refinement) moved scans off their reported poses
  }
}

struct BadDataset {
  const char* name;
  std::function<void(const fs::path& dir)> spoil;
  const char* message;  // regex
};

TEST_F(ProcessTest, BadDatasetsExitTwoNamingFileAndFieldAndWriteNothing) {
  auto spoil_json = [](const fs::path& dir, const std::string& from, const std::string& to) {
    std::stringstream text;
    text << std::ifstream(dir / "dataset.json").rdbuf();
    std::string s = text.str();
    const auto at = s.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    std::ofstream(dir / "dataset.json") << s;
  };
  const std::vector<BadDataset> cases = {
      {"truncated png",
       [](const fs::path& dir) { fs::resize_file(dir / "scans/0002.png", fs::file_size(dir / "scans/0002.png") / 2); },
       "scans/0002.png: image_data"},
      {"wrong image size",
       [](const fs::path& dir) {
         Gray16Image small(16, 16);
         write_png_gray16(dir / "scans/0001.png", small);
       },
       "scans/0001.png: size"},
      {"missing file", [](const fs::path& dir) { fs::remove(dir / "scans/0003.png"); },
       "dataset.json: /scans/3/file: no such file"},
      {"non-finite number",
       [&](const fs::path& dir) { spoil_json(dir, "0.0001", "1e999"); },
       "dataset.json: /range_scale_m: .*finite"},
  };
  for (const BadDataset& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path dir = root_ / "bad";
    fs::remove_all(dir);
    fs::copy(root_ / "dataset", dir, fs::copy_options::recursive);
    c.spoil(dir);
    const fs::path out = root_ / "bad_out";
    fs::remove_all(out);
    const Outcome r = run("process " + dir.string() + " --out " + out.string());
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(std::regex_search(r.output, std::regex(c.message))) << r.output;
    for (const char* name : kOutputs) EXPECT_FALSE(fs::exists(out / name)) << name;
  }
}

// The registration gate: RegisterConfig's limits when the pose uncertainty is unknown, else
// 3 sqrt(2) sigma (the scan's and the model part's errors add), never wider than the defaults.
TEST(PerceptionRegisterConfig, NarrowsTheCorrectionLimitsToThePoseUncertainty) {
  const RegisterConfig defaults;
  const RegisterConfig unknown = perception_register_config(std::nullopt);
  EXPECT_EQ(unknown.max_correction_m, defaults.max_correction_m);
  EXPECT_EQ(unknown.max_correction_deg, defaults.max_correction_deg);

  const RegisterConfig narrow = perception_register_config(PoseSigma{deg_to_rad(0.1), 0.002});
  EXPECT_NEAR(narrow.max_correction_deg, 3 * std::sqrt(2.0) * 0.1, 1e-12);
  EXPECT_NEAR(narrow.max_correction_m, 3 * std::sqrt(2.0) * 0.002, 1e-12);
  EXPECT_EQ(narrow.max_iterations, defaults.max_iterations);  // nothing else changes

  const RegisterConfig wide = perception_register_config(PoseSigma{deg_to_rad(20.0), 1.0});
  EXPECT_EQ(wide.max_correction_m, defaults.max_correction_m);
  EXPECT_EQ(wide.max_correction_deg, defaults.max_correction_deg);
}

}  // namespace
}  // namespace insitu
