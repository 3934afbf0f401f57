#include "stages/register.h"

#include <random>
#include <string>

#include <gtest/gtest.h>

#include "kernels/normals.h"
#include "schemas/scan.h"
#include "stages/buffer_keys.h"
#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

constexpr double kMaxTranslationErrorM = 1e-3;  // 1 mm
constexpr double kMaxRotationErrorDeg = 0.1;
constexpr int kWidth = 256;
constexpr double kFovRad = deg_to_rad(45.0);
constexpr double kNoiseM = 0.001;

// PCA normals (2 cm) of a scan's own points, toward its scanner: how the model gets normals.
Eigen::Matrix3Xf scan_normals(const Eigen::Matrix3Xf& p_W, const Eigen::Vector3d& eye_W) {
  KdTree tree;
  tree.build(static_cast<std::size_t>(p_W.cols()), p_W.data());
  Eigen::Matrix3Xf n(3, p_W.cols());
  std::vector<std::uint8_t> ok(static_cast<std::size_t>(p_W.cols()));
  pca_normals(tree, static_cast<std::size_t>(p_W.cols()), p_W.data(), 0.02f, 5,
              eye_W.cast<float>(), n.data(), ok.data());
  return n;
}

Pose view_from(double azimuth_deg, double elevation_deg, double distance_m) {
  const Eigen::Vector3d target(0, 0, 0.45);
  const double az = deg_to_rad(azimuth_deg), el = deg_to_rad(elevation_deg);
  const Eigen::Vector3d eye =
      target + distance_m * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  return analytic::look_at(eye, target);
}

// A model of two views (azimuth 0 and 50 degrees) of the chair, with PCA normals.
PointSet chair_model(const analytic::Object& obj, std::mt19937_64& rng) {
  PointSet model(0, true);
  for (double az : {0.0, 50.0}) {
    const Pose X_WS = view_from(az, 35.0, 1.0);
    const analytic::Scan s = analytic::scan(obj, X_WS, kWidth, kWidth, kFovRad, kNoiseM, rng);
    const Eigen::Matrix3Xf n = scan_normals(s.p_W, X_WS.translation());
    const auto old = static_cast<Eigen::Index>(model.size());
    model.resize(model.size() + static_cast<std::size_t>(s.p_W.cols()));
    model.mutable_xyz().rightCols(s.p_W.cols()) = s.p_W;
    model.mutable_normals().rightCols(s.p_W.cols()) = n;
    (void)old;
  }
  return model;
}

// The scan from X_WS_true, as it appears in the world through the reported pose.
Eigen::Matrix3Xf seen_through(const Eigen::Matrix3Xf& p_W_true, const Pose& X_WS_true,
                              const Pose& X_WS_reported) {
  const Pose X = X_WS_reported * X_WS_true.inverse();
  return ((X.linear().cast<float>() * p_W_true).colwise() + X.translation().cast<float>());
}

TEST(RegisterConfig, DefaultsAreValidAndBadValuesAreNamed) {
  std::string error;
  EXPECT_TRUE(RegisterConfig{}.is_valid(&error)) << error;
  RegisterConfig c;
  c.min_correspondence_distance_m = 0.5;  // above the max
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("min_correspondence_distance_m"), std::string::npos) << error;
  c = RegisterConfig{};
  c.robust_loss_scale_m = 0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("robust_loss_scale_m"), std::string::npos) << error;
  EXPECT_THROW(PointToPlaneRegistration{c}, std::invalid_argument);
}

// The headline case: a third, partially overlapping view with 1 mm noise, its reported pose off
// by 2 cm and 3 degrees in the scanner frame (~7 cm at the object), is registered to within
// 1 mm and 0.1 degrees. Several seeds, both losses, with and without given source normals.
TEST(PointToPlaneRegistration, RecoversScannerPoseErrorsOfTwoCmAndThreeDegrees) {
  std::mt19937_64 rng(2024);
  const analytic::Object obj = analytic::chair_object(/*with_floor=*/false);
  const PointSet model = chair_model(obj, rng);
  ASSERT_GT(model.size(), 20000u);
  for (RobustLoss loss : {RobustLoss::kHuber, RobustLoss::kCauchy}) {
    RegisterConfig config;
    config.robust_loss = loss;
    PointToPlaneRegistration reg(config);
    reg.set_target(model);
    for (int trial = 0; trial < 4; ++trial) {
      const Pose X_WS_true = view_from(-30.0 + 25.0 * trial, 25.0 + 5.0 * trial, 0.95);
      const analytic::Scan s = analytic::scan(obj, X_WS_true, kWidth, kWidth, kFovRad, kNoiseM, rng);
      const Pose X_WS_reported = analytic::perturbed_pose(X_WS_true, 0.02, deg_to_rad(3.0), rng);
      const Eigen::Matrix3Xf source = seen_through(s.p_W, X_WS_true, X_WS_reported);
      const Pose X_true = X_WS_true * X_WS_reported.inverse();
      const Eigen::Vector3d centroid = source.cast<double>().rowwise().mean();
      const analytic::PoseError before = analytic::pose_error(Pose::Identity(), X_true, centroid);

      const bool with_normals = trial % 2 == 1;
      const Eigen::Matrix3Xf normals =
          with_normals ? scan_normals(source, X_WS_reported.translation()) : Eigen::Matrix3Xf();
      const RegisterResult r =
          reg.align(source, with_normals ? &normals : nullptr, X_WS_reported.translation());
      SCOPED_TRACE(::testing::Message()
                   << "trial " << trial << " loss " << static_cast<int>(loss) << " points "
                   << source.cols() << " initial error " << before.translation_m * 1e3 << " mm "
                   << rad_to_deg(before.rotation_rad) << " deg; status " << to_string(r.status)
                   << " iterations " << r.iterations << "+" << r.ceres_iterations
                   << " overlap " << r.overlap_fraction << " rms " << r.rms_m * 1e3 << " mm");
      ASSERT_EQ(r.status, RegisterStatus::kConverged);
      const analytic::PoseError e = analytic::pose_error(r.X_correction_W, X_true, centroid);
      EXPECT_LE(e.translation_m, kMaxTranslationErrorM);
      EXPECT_LE(rad_to_deg(e.rotation_rad), kMaxRotationErrorDeg);
      EXPECT_GT(r.overlap_fraction, 0.3);
      EXPECT_LT(r.rms_m, 2.5e-3);
    }
  }
}

// A correction beyond max_correction_* is not trusted: status kImplausible, the pose kept. The
// same pair with the default limits converges to the true correction (~3 degrees), so the gate
// and nothing else rejects it; a limit just above the true correction lets it through.
TEST(PointToPlaneRegistration, ACorrectionBeyondTheLimitsIsImplausibleAndKeepsThePose) {
  std::mt19937_64 rng(11);
  const analytic::Object obj = analytic::chair_object(/*with_floor=*/false);
  const PointSet model = chair_model(obj, rng);
  const Pose X_WS_true = view_from(-5.0, 30.0, 0.95);
  const analytic::Scan s = analytic::scan(obj, X_WS_true, kWidth, kWidth, kFovRad, kNoiseM, rng);
  const Pose X_WS_reported = analytic::perturbed_pose(X_WS_true, 0.01, deg_to_rad(3.0), rng);
  const Eigen::Matrix3Xf source = seen_through(s.p_W, X_WS_true, X_WS_reported);
  const Pose X_true = X_WS_true * X_WS_reported.inverse();
  const double true_angle_deg = rad_to_deg(Eigen::AngleAxisd(X_true.linear()).angle());
  ASSERT_GT(true_angle_deg, 1.0);

  const auto align = [&](double max_deg, double max_m) {
    RegisterConfig config;
    config.max_correction_deg = max_deg;
    config.max_correction_m = max_m;
    PointToPlaneRegistration reg(config);
    reg.set_target(model);
    return reg.align(source, nullptr, X_WS_reported.translation());
  };
  const RegisterResult free = align(RegisterConfig{}.max_correction_deg, RegisterConfig{}.max_correction_m);
  ASSERT_EQ(free.status, RegisterStatus::kConverged);
  const RegisterResult just_above = align(true_angle_deg + 0.5, RegisterConfig{}.max_correction_m);
  EXPECT_EQ(just_above.status, RegisterStatus::kConverged);

  const RegisterResult by_angle = align(0.5 * true_angle_deg, RegisterConfig{}.max_correction_m);
  EXPECT_EQ(by_angle.status, RegisterStatus::kImplausible);
  EXPECT_STREQ(to_string(by_angle.status), "implausible");
  EXPECT_TRUE(by_angle.X_correction_W.isApprox(Pose::Identity()));
  const RegisterResult by_distance = align(RegisterConfig{}.max_correction_deg, 1e-4);
  EXPECT_EQ(by_distance.status, RegisterStatus::kImplausible);
  EXPECT_TRUE(by_distance.X_correction_W.isApprox(Pose::Identity()));
}

TEST(PointToPlaneRegistration, DisjointCloudsAreTooLittleOverlap) {
  std::mt19937_64 rng(5);
  const analytic::Object obj = analytic::chair_object(false);
  const PointSet model = chair_model(obj, rng);
  const Pose X_WS = view_from(10.0, 30.0, 1.0);
  analytic::Scan s = analytic::scan(obj, X_WS, 128, 128, kFovRad, kNoiseM, rng);
  s.p_W.colwise() += Eigen::Vector3f(3.0f, 0.0f, 0.0f);  // 3 m away from the model
  PointToPlaneRegistration reg;
  reg.set_target(model);
  const RegisterResult r = reg.align(s.p_W, nullptr, X_WS.translation() + Eigen::Vector3d(3, 0, 0));
  EXPECT_EQ(r.status, RegisterStatus::kTooLittleOverlap);
  EXPECT_FALSE(r);
  EXPECT_TRUE(r.X_correction_W.isApprox(Pose::Identity()));
}

TEST(PointToPlaneRegistration, EmptyInputsAreTooLittleOverlap) {
  PointToPlaneRegistration reg;
  const Eigen::Matrix3Xf none(3, 0);
  reg.set_target(none, none);
  Eigen::Matrix3Xf some = Eigen::Matrix3Xf::Random(3, 100);
  EXPECT_EQ(reg.align(some, nullptr, Eigen::Vector3d::Zero()).status, RegisterStatus::kTooLittleOverlap);
  reg.set_target(some, some.colwise().normalized());
  EXPECT_EQ(reg.align(none, nullptr, Eigen::Vector3d::Zero()).status, RegisterStatus::kTooLittleOverlap);
  EXPECT_THROW(reg.align(some, &none, Eigen::Vector3d::Zero()), std::invalid_argument);
  PointSet no_normals(10);
  EXPECT_THROW(reg.set_target(no_normals), std::invalid_argument);
}

TEST(PointToPlaneRegistration, SinglePlaneIsReportedDegenerate) {
  // A floor seen twice: only height and tilt are constrained.
  std::mt19937_64 rng(6);
  analytic::Object floor;
  floor.boxes.push_back({Pose::Identity(), Eigen::Vector3d(1.0, 1.0, 0.01)});
  const Pose A = analytic::look_at(Eigen::Vector3d(0.6, 0, 0.8), Eigen::Vector3d(0, 0, 0));
  const Pose B = analytic::look_at(Eigen::Vector3d(0.4, 0.4, 0.8), Eigen::Vector3d(0, 0, 0));
  const analytic::Scan a = analytic::scan(floor, A, 128, 128, kFovRad, kNoiseM, rng);
  const analytic::Scan b = analytic::scan(floor, B, 128, 128, kFovRad, kNoiseM, rng);
  PointToPlaneRegistration reg;
  reg.set_target(a.p_W, scan_normals(a.p_W, A.translation()));
  const Pose B_reported = analytic::perturbed_pose(B, 0.01, deg_to_rad(1.0), rng);
  const RegisterResult r =
      reg.align(seen_through(b.p_W, B, B_reported), nullptr, B_reported.translation());
  EXPECT_EQ(r.status, RegisterStatus::kDegenerate) << to_string(r.status);
  EXPECT_TRUE(r.X_correction_W.isApprox(Pose::Identity()));
  EXPECT_LT(r.constraint_ratio, RegisterConfig{}.min_constraint_ratio);
}

TEST(PointToPlaneRegistration, SameInputGivesTheSameResult) {
  std::mt19937_64 rng(8);
  const analytic::Object obj = analytic::chair_object(false);
  const PointSet model = chair_model(obj, rng);
  const Pose X_WS_true = view_from(20.0, 30.0, 1.0);
  const analytic::Scan s = analytic::scan(obj, X_WS_true, 128, 128, kFovRad, kNoiseM, rng);
  const Pose X_rep = analytic::perturbed_pose(X_WS_true, 0.015, deg_to_rad(2.0), rng);
  const Eigen::Matrix3Xf source = seen_through(s.p_W, X_WS_true, X_rep);
  PointToPlaneRegistration one, two;
  one.set_target(model);
  two.set_target(model);
  const RegisterResult r1 = one.align(source, nullptr, X_rep.translation());
  one.align(source.leftCols(500), nullptr, X_rep.translation());  // scratch reused in between
  const RegisterResult r2 = one.align(source, nullptr, X_rep.translation());
  const RegisterResult r3 = two.align(source, nullptr, X_rep.translation());
  ASSERT_EQ(r1.status, RegisterStatus::kConverged);
  EXPECT_EQ(r1.X_correction_W.matrix(), r2.X_correction_W.matrix());
  EXPECT_EQ(r1.X_correction_W.matrix(), r3.X_correction_W.matrix());
  EXPECT_EQ(r1.inliers, r3.inliers);
}

TEST(RegisterStage, CorrectsTheReportedPoseAndMovesThePoints) {
  std::mt19937_64 rng(9);
  const analytic::Object obj = analytic::chair_object(false);
  BufferStore buffers;
  buffers.emplace(buffer::kModel, chair_model(obj, rng));
  const Pose X_WS_true = view_from(25.0, 30.0, 1.0);
  const analytic::Scan s = analytic::scan(obj, X_WS_true, kWidth, kWidth, kFovRad, kNoiseM, rng);
  Scan& scan = buffers.emplace(buffer::kScan);
  scan.X_WS = analytic::perturbed_pose(X_WS_true, 0.02, deg_to_rad(3.0), rng);
  PointSet& points = buffers.emplace(buffer::kScanPoints, static_cast<std::size_t>(s.p_W.cols()));
  points.mutable_xyz() = seen_through(s.p_W, X_WS_true, scan.X_WS);
  buffers.emplace(buffer::kRegistration);
  buffers.emplace(buffer::kRegisteredPoints);

  RegisterStage stage;
  EXPECT_EQ(stage.name(), "register");
  EXPECT_EQ(stage.reads(), buffer_names(buffer::kScan, buffer::kScanPoints, buffer::kModel));
  EXPECT_EQ(stage.writes(), buffer_names(buffer::kRegistration, buffer::kRegisteredPoints));
  stage.run(buffers);
  const ScanRegistration& out = buffers.get(buffer::kRegistration);
  ASSERT_EQ(out.result.status, RegisterStatus::kConverged);
  // The corrected scanner pose against the true one, and the moved points against the truth.
  const analytic::PoseError e = analytic::pose_error(out.X_WS, X_WS_true, Eigen::Vector3d(0, 0, 1.0));  // at the object, in S
  EXPECT_LE(e.translation_m, kMaxTranslationErrorM);
  EXPECT_LE(rad_to_deg(e.rotation_rad), kMaxRotationErrorDeg);
  const PointSet& moved = buffers.get(buffer::kRegisteredPoints);
  ASSERT_EQ(moved.size(), points.size());
  EXPECT_LT((moved.xyz() - s.p_W).colwise().norm().maxCoeff(), 2e-3);

  // An empty model (the first scan): nothing to register to, the reported pose is kept.
  buffers.get(buffer::kModel).resize(0);
  stage.run(buffers);
  EXPECT_EQ(out.result.status, RegisterStatus::kTooLittleOverlap);
  EXPECT_TRUE(out.X_WS.isApprox(scan.X_WS));
  EXPECT_EQ(buffers.get(buffer::kRegisteredPoints).xyz(), points.xyz());
}

}  // namespace
}  // namespace insitu
