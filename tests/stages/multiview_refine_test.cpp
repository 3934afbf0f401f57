// The multi-view refinement on simulated scans of a bundled scene (pipeline/sim: Embree ray
// casting with the scene's range noise), against the true poses: views whose reported poses are
// off by the arm's joint noise come out closer to the truth; exact poses stay where they are;
// the result does not depend on the thread count; on a cylinder, the rotation about its axis,
// which no data fix, stays as the arm reported it. And IntegrateStage's re-integration against
// integrating from scratch at the moved poses.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"
#include "stages/buffer_keys.h"
#include "stages/ingest.h"
#include "stages/integrate.h"
#include "stages/multiview_refine.h"
#include "stages/register.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

struct SimView {
  Scan scan;       // reported pose in scan.X_WS
  Pose X_true;
};

// A scene with its simulated scanner.
struct SimRig {
  explicit SimRig(Scene s) : scene(std::move(s)), world(scene), scanner(scene.scanner, world) {}
  Scene scene;
  World world;
  SimScanner scanner;
};

// Views on the robot's side of the object, at 0.55 m, between 30 and 55 degrees up. The
// reported poses are off by about the arm's joint noise at the bundled scenes (1.2 mm and
// 0.12 degrees RMS at the object), except the first view's, which is the frame.
std::vector<SimView> sim_views(SimRig& rig, double translation_m, double angle_deg, std::uint64_t seed) {
  const Eigen::Vector3d c = rig.scene.object_bbox.center();
  const double toward_robot = std::atan2(-c.y(), -c.x());
  std::mt19937_64 rng(seed);
  std::vector<SimView> out;
  const double azimuths_deg[] = {0, 35, -35, 70, -70, 20, -50, 55};
  for (int k = 0; k < 8; ++k) {
    const double az = toward_robot + deg_to_rad(azimuths_deg[k]);
    const double el = deg_to_rad(30.0 + 25.0 * (k % 3) / 2.0);
    const Eigen::Vector3d eye =
        c + 0.55 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    SimView v;
    v.X_true = analytic::look_at(eye, c);
    v.scan.index = k;
    rig.scanner.scan(v.X_true, seed * 100 + static_cast<std::uint64_t>(k), &v.scan.image);
    v.scan.X_WS = k == 0 ? v.X_true
                         : analytic::perturbed_pose(v.X_true, translation_m, deg_to_rad(angle_deg), rng);
    out.push_back(std::move(v));
  }
  return out;
}

// The world motion that takes the true pose to `X` (the first view's pose is exact, so its
// frame is the world), and its error at the box's centre c.
Pose pose_error_motion(const Pose& X, const Pose& X_true) { return X * X_true.inverse(); }
analytic::PoseError error(const Scene& scene, const Pose& X_estimate, const Pose& X_true) {
  const Eigen::Vector3d c = scene.object_bbox.center();
  const Pose relative = pose_error_motion(X_estimate, X_true);
  return {(relative * c - c).norm(), Eigen::AngleAxisd(relative.linear()).angle()};
}

// Runs the refine stage over the views, each starting at its reported pose; returns the final
// poses by view.
std::vector<Pose> refine_views(const Scene& scene, const std::vector<SimView>& views, Parallelism parallelism) {
  const PoseSigma sigma{deg_to_rad(0.12), 0.0012};
  RefineStage stage(scene.scanner, MultiViewConfig{}, scene.object_bbox, sigma, parallelism);
  BufferStore buffers;
  Scan& scan = buffers.emplace(buffer::kScan);
  buffers.emplace(buffer::kScanPoints);
  ScanRegistration& registration = buffers.emplace(buffer::kRegistration);
  buffers.emplace(buffer::kRefined);
  const ScanPoses& poses = buffers.emplace(buffer::kScanPoses);
  IngestStage ingest(scene.scanner, scene.object_bbox);
  for (const SimView& v : views) {
    scan = v.scan;
    ingest.run(buffers);
    registration = ScanRegistration{};
    registration.X_WS = v.scan.X_WS;  // as if registration had kept the reported pose
    stage.run(buffers);
    EXPECT_EQ(poses.scan_index.size(), static_cast<std::size_t>(v.scan.index) + 1) << "view " << v.scan.index;
  }
  return poses.X_WS;
}

class MultiViewOnTable : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_ = new SimRig(load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/table.json"));
    scene_ = &rig_->scene;
  }
  static void TearDownTestSuite() {
    delete rig_;
    scene_ = nullptr;
  }
  static std::vector<SimView> views(double translation_m, double angle_deg, std::uint64_t seed) {
    return sim_views(*rig_, translation_m, angle_deg, seed);
  }
  static analytic::PoseError error(const Pose& X_estimate, const Pose& X_true) {
    return insitu::error(*scene_, X_estimate, X_true);
  }
  static std::vector<Pose> refine(const std::vector<SimView>& views, Parallelism parallelism) {
    return refine_views(*scene_, views, parallelism);
  }

  static SimRig* rig_;
  static const Scene* scene_;
};

SimRig* MultiViewOnTable::rig_ = nullptr;
const Scene* MultiViewOnTable::scene_ = nullptr;

TEST_F(MultiViewOnTable, BringsJointNoisePosesCloserToTheTruth) {
  for (std::uint64_t seed : {1u, 2u}) {
    const std::vector<SimView> v = views(0.0012, 0.12, seed);
    const std::vector<Pose> refined = refine(v, Parallelism{2});
    ASSERT_EQ(refined.size(), v.size());
    double before_m = 0, after_m = 0, before_rad = 0, after_rad = 0;
    for (std::size_t k = 1; k < v.size(); ++k) {
      const analytic::PoseError b = error(v[k].scan.X_WS, v[k].X_true);
      const analytic::PoseError a = error(refined[k], v[k].X_true);
      SCOPED_TRACE(::testing::Message() << "seed " << seed << " view " << k << ": reported "
                                        << b.translation_m * 1e3 << " mm " << rad_to_deg(b.rotation_rad)
                                        << " deg, refined " << a.translation_m * 1e3 << " mm "
                                        << rad_to_deg(a.rotation_rad) << " deg");
      before_m = std::max(before_m, b.translation_m);
      after_m = std::max(after_m, a.translation_m);
      before_rad = std::max(before_rad, b.rotation_rad);
      after_rad = std::max(after_rad, a.rotation_rad);
      EXPECT_LE(a.translation_m, 0.5e-3);
      EXPECT_LE(rad_to_deg(a.rotation_rad), 0.1);
    }
    // The first view is the frame: it does not move.
    EXPECT_TRUE(refined[0].isApprox(v[0].X_true, 1e-12));
    EXPECT_LT(after_m, 0.5 * before_m) << "seed " << seed;
    EXPECT_LT(after_rad, before_rad) << "seed " << seed;
  }
}

TEST_F(MultiViewOnTable, ExactPosesStayExact) {
  const std::vector<SimView> v = views(0.0, 0.0, 3);
  const std::vector<Pose> refined = refine(v, Parallelism{2});
  for (std::size_t k = 0; k < v.size(); ++k) {
    const analytic::PoseError e = error(refined[k], v[k].X_true);
    // The range noise (1 mm) alone moves a view by a few tenths of a millimetre.
    EXPECT_LE(e.translation_m, 0.5e-3) << "view " << k;
    EXPECT_LE(rad_to_deg(e.rotation_rad), 0.05) << "view " << k;
  }
}

TEST_F(MultiViewOnTable, SameResultAtAnyThreadCount) {
  const std::vector<SimView> v = views(0.0012, 0.12, 4);
  const std::vector<Pose> one = refine(v, Parallelism{1});
  const std::vector<Pose> three = refine(v, Parallelism{3});
  ASSERT_EQ(one.size(), three.size());
  for (std::size_t k = 0; k < one.size(); ++k)
    EXPECT_EQ(one[k].matrix(), three[k].matrix()) << "view " << k;
}

// With a scan_poses buffer, IntegrateStage integrates its earlier scans again when one of them
// moved: the model equals integrating every scan from scratch at its current pose.
TEST_F(MultiViewOnTable, ReintegrationEqualsIntegratingAtTheNewPoses) {
  const std::vector<SimView> v = views(0.0012, 0.12, 5);
  IntegrateStage stage(scene_->scanner, scene_->object_bbox, IntegrateConfig{}, Parallelism{2},
                       IntegrateStageBuffers{.registration = {}, .scan_poses = buffer::kScanPoses});
  BufferStore buffers;
  Scan& scan = buffers.emplace(buffer::kScan);
  ScanPoses& poses = buffers.emplace(buffer::kScanPoses);
  PointSet& model = buffers.emplace(buffer::kModel);
  for (int k = 0; k < 3; ++k) {  // three scans at their reported poses
    scan = v[static_cast<std::size_t>(k)].scan;
    stage.run(buffers);
    EXPECT_FALSE(stage.reintegrated());
  }
  // Scan 1 moves to its true pose; scan 3 comes.
  poses.scan_index = {0, 1};
  poses.X_WS = {v[0].scan.X_WS, v[1].X_true};
  scan = v[3].scan;
  stage.run(buffers);
  EXPECT_TRUE(stage.reintegrated());

  IntegrateStage fresh(scene_->scanner, scene_->object_bbox, IntegrateConfig{}, Parallelism{1});
  PointSet expected;
  fresh.integrate(v[0].scan.image, v[0].scan.X_WS, expected);
  fresh.integrate(v[1].scan.image, v[1].X_true, expected);
  fresh.integrate(v[2].scan.image, v[2].scan.X_WS, expected);
  fresh.integrate(v[3].scan.image, v[3].scan.X_WS, expected);
  ASSERT_EQ(model.size(), expected.size());
  EXPECT_EQ(model.xyz(), expected.xyz());
  EXPECT_EQ(model.normals(), expected.normals());
  EXPECT_EQ(model.scan_count(), expected.scan_count());

  // A move below the threshold does not integrate again.
  scan = v[4].scan;
  stage.run(buffers);
  EXPECT_FALSE(stage.reintegrated());
}

// An upright cylinder on a floor: a rotation about the cylinder's axis maps both onto
// themselves, so no data fix it, while they fix everything else. The refinement must leave each
// view's error about the axis as the arm reported it (the prior holds it) and remove the rest.
TEST(MultiViewOnCylinder, KeepsTheReportedRotationAboutTheAxisAndFixesTheRest) {
  const fs::path dir = fs::path(::testing::TempDir()) / "insitu_cylinder_scene";
  fs::create_directories(dir);
  std::string text;
  {
    std::ifstream in(std::string(INSITU_DATASETS_DIR) + "/scenes/mug.json");
    nlohmann::json scene = nlohmann::json::parse(in);
    scene["name"] = "cylinder";
    scene["objects"] = nlohmann::json::parse(
        R"([{"cylinder": {"radius": 0.05, "height": 0.12}, "pose": {"xyz": [0.5, 0.0, 0.06]}}])");
    scene["obstacles"] = nlohmann::json::parse(
        R"([{"box": {"size": [2.4, 2.4, 0.02]}, "pose": {"xyz": [0.3, 0.0, -0.01]}}])");
    scene["object_bbox"] = nlohmann::json::parse(R"({"min": [0.44, -0.06, 0.0], "max": [0.56, 0.06, 0.125]})");
    text = scene.dump();
  }
  std::ofstream(dir / "cylinder.json") << text;
  SimRig rig(load_scene(dir / "cylinder.json"));
  const Eigen::Vector3d c = rig.scene.object_bbox.center();  // on the axis
  const std::vector<SimView> v = sim_views(rig, 0.0012, 0.12, 6);
  const std::vector<Pose> refined = refine_views(rig.scene, v, Parallelism{2});
  ASSERT_EQ(refined.size(), v.size());
  double largest_reported_about_axis_rad = 0.0, worst_reported_m = 0.0, worst_left_m = 0.0;
  for (std::size_t k = 1; k < v.size(); ++k) {
    const Pose reported = pose_error_motion(v[k].scan.X_WS, v[k].X_true);
    const Pose left = pose_error_motion(refined[k], v[k].X_true);
    const Eigen::AngleAxisd r_reported(reported.linear()), r_left(left.linear());
    const Eigen::Vector3d w_reported = r_reported.angle() * r_reported.axis();
    const Eigen::Vector3d w_left = r_left.angle() * r_left.axis();
    SCOPED_TRACE(::testing::Message() << "view " << k << ": reported " << rad_to_deg(w_reported.z())
                                      << " deg about the axis, left " << rad_to_deg(w_left.z()));
    largest_reported_about_axis_rad = std::max(largest_reported_about_axis_rad, std::abs(w_reported.z()));
    EXPECT_NEAR(rad_to_deg(w_left.z()), rad_to_deg(w_reported.z()), 0.01);
    EXPECT_LE(rad_to_deg(w_left.head<2>().norm()), 0.05);  // tilt
    // The displacement of the centre: a 5 cm cylinder fixes it less tightly than the table.
    worst_reported_m = std::max(worst_reported_m, (reported * c - c).norm());
    worst_left_m = std::max(worst_left_m, (left * c - c).norm());
    EXPECT_LE((left * c - c).norm(), 0.8e-3);
  }
  EXPECT_GT(rad_to_deg(largest_reported_about_axis_rad), 0.05);  // there was something to keep
  EXPECT_LT(worst_left_m, 0.5 * worst_reported_m);
}

TEST(MultiViewConfig, NamesTheBadField) {
  std::string error;
  MultiViewConfig config;
  EXPECT_TRUE(config.is_valid(&error)) << error;
  config.gate_start_m = 0.001;  // below gate_end_m
  EXPECT_FALSE(config.is_valid(&error));
  EXPECT_NE(error.find("gate_start_m"), std::string::npos) << error;
  config = MultiViewConfig{};
  config.pair_information_matches = 0;
  EXPECT_FALSE(config.is_valid(&error));
  EXPECT_NE(error.find("pair_information_matches"), std::string::npos) << error;
  EXPECT_THROW(MultiViewRefinement(config, Eigen::Vector3d::Zero(), std::nullopt), std::invalid_argument);
}

}  // namespace
}  // namespace insitu
