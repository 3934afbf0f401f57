// Registration on simulated scans of the bundled scenes (pipeline/sim: Embree ray casting,
// the scene's scanner noise): a model of two views of the object, a third view whose reported
// scanner pose is off by 2 cm and 3 degrees, registered to within 1 mm and 0.1 degrees.

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "kernels/normals.h"
#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"
#include "stages/register.h"
#include "tests/support/analytic_scans.h"
#include "tests/support/sim_views.h"

namespace insitu {
namespace {

constexpr double kMaxTranslationErrorM = 1e-3;  // 1 mm
constexpr double kMaxRotationErrorDeg = 0.1;

using sim_views::take_view;
using sim_views::View;

Eigen::Matrix3Xf normals_of(const Eigen::Matrix3Xf& p, const Eigen::Vector3d& eye) {
  KdTree tree;
  tree.build(static_cast<std::size_t>(p.cols()), p.data());
  Eigen::Matrix3Xf n(3, p.cols());
  std::vector<std::uint8_t> ok(static_cast<std::size_t>(p.cols()));
  pca_normals(tree, static_cast<std::size_t>(p.cols()), p.data(), 0.02f, 5, eye.cast<float>(),
              n.data(), ok.data());
  return n;
}

class RegisterOnScene : public ::testing::TestWithParam<std::string> {};

TEST_P(RegisterOnScene, RecoversTwoCmThreeDegreeErrors) {
  const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/" + GetParam() + ".json");
  const World world(scene);
  const SimScanner scanner(scene.scanner, world);
  // The robot stands at the origin, the object beyond it along +x: look from the robot's side.
  // Except at the mug, whose handle (its only feature fixing the rotation about its axis) faces
  // away from the robot: from there that rotation is barely observable (constraint ratio ~0.005,
  // errors up to ~0.25 degrees, or kNotConverged), so the views see the handle in profile.
  const double toward_robot_deg =
      GetParam() == "mug"
          ? 100.0
          : rad_to_deg(std::atan2(-scene.object_bbox.center().y(), -scene.object_bbox.center().x()));
  PointSet model(0, true);
  std::uint64_t seed = 1;
  for (double az : {-35.0, 35.0}) {
    const View v = take_view(scene, scanner, toward_robot_deg + az, 40.0, seed++);
    const Eigen::Matrix3Xf n = normals_of(v.p_W, v.X_WS.translation());
    const std::size_t old = model.size();
    model.resize(old + static_cast<std::size_t>(v.p_W.cols()));
    model.mutable_xyz().rightCols(v.p_W.cols()) = v.p_W;
    model.mutable_normals().rightCols(v.p_W.cols()) = n;
  }
  PointToPlaneRegistration reg;
  reg.set_target(model);
  std::mt19937_64 rng(31);
  for (int trial = 0; trial < 3; ++trial) {
    const View v = take_view(scene, scanner, toward_robot_deg - 15.0 + 15.0 * trial, 30.0 + 10.0 * trial, seed++);
    const Pose X_reported = analytic::perturbed_pose(v.X_WS, 0.02, deg_to_rad(3.0), rng);
    const Pose X_rep = X_reported * v.X_WS.inverse();  // true world -> reported world
    const Eigen::Matrix3Xf source =
        (X_rep.linear().cast<float>() * v.p_W).colwise() + X_rep.translation().cast<float>();
    const Pose X_true = X_rep.inverse();
    const Eigen::Vector3d centroid = source.cast<double>().rowwise().mean();
    const RegisterResult r = reg.align(source, nullptr, X_reported.translation());
    const analytic::PoseError e = analytic::pose_error(r.X_correction_W, X_true, centroid);
    SCOPED_TRACE(::testing::Message()
                 << GetParam() << " trial " << trial << ": model " << model.size() << " source "
                 << source.cols() << " points; " << to_string(r.status) << " after "
                 << r.iterations << "+" << r.ceres_iterations << " iterations, overlap "
                 << r.overlap_fraction << ", rms " << r.rms_m * 1e3 << " mm, ratio "
                 << r.constraint_ratio << "; error " << e.translation_m * 1e3 << " mm "
                 << rad_to_deg(e.rotation_rad) << " deg");
    ASSERT_EQ(r.status, RegisterStatus::kConverged);
    EXPECT_LE(e.translation_m, kMaxTranslationErrorM);
    // Every source point lands within 1 mm of where it belongs.
    const Pose E = r.X_correction_W * X_true.inverse();
    const Eigen::Matrix3Xf truth = (X_true.linear().cast<float>() * source).colwise() + X_true.translation().cast<float>();
    const Eigen::Matrix3Xf moved = (E.linear().cast<float>() * truth).colwise() + E.translation().cast<float>();
    EXPECT_LE((moved - truth).colwise().norm().maxCoeff(), kMaxTranslationErrorM);
    // The mug (4 cm radius) is a near-symmetric body: only its handle fixes the rotation about
    // its axis (constraint ratio ~0.012), so that rotation takes up any bias of the residuals.
    // Without smoothing the model's range noise along its normals and without rejecting the
    // matches beyond the model's edges (RegisterConfig::target_smoothing_radius_m,
    // max_tangential_distance_m) it is off by 0.16-0.21 deg here.
    EXPECT_LE(rad_to_deg(e.rotation_rad), kMaxRotationErrorDeg);
  }
}

INSTANTIATE_TEST_SUITE_P(BundledScenes, RegisterOnScene, ::testing::Values("chair", "mug", "table"));

}  // namespace
}  // namespace insitu
