// Registration of the first scan from a new base station (stages/station_registration.h) on
// simulated scans of the bundled scenes (pipeline/sim: Embree ray casting, the scene's scanner
// noise). The model is made of views from the robot's side, with the base at the scene's
// robot.X_WB; each scan then comes from a station on another side of the object, 60 to 80
// degrees around it, whose base landed off its believed pose by a random error within the
// placement bound, so that its reported pose is X_WB_believed * X_WB_true^-1 * X_WS_true. Each
// must be registered to within 2 mm and 0.2 degrees at the object's centre; errors beyond the
// bound, and another object's scan, must be refused. An independent peer, PCL's FPFH features
// and SampleConsensusPrerejective followed by the same ICP, must agree wherever it finds a fit
// within the bound.
//
// Why not farther around: the model sees the object from its robot's side only, and the farther
// a station stands from that side the less of what its scan shares with the model fixes the pose
// along the station's lateral axis and its yaw (the chair's legs' front faces turn edge-on; the
// watering can's spout and handle, which alone fix its turn about its round body, leave the
// shared part). Toward 90 degrees ICP's fits from different starts spread by millimetres along
// that axis, and beyond it the search refuses them (not converged, or ambiguous) or returns them
// with the few millimetres of error the geometry allows: neither is what this test checks.

#include "stages/station_registration.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <pcl/features/fpfh_omp.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/sample_consensus_prerejective.h>

#include "kernels/normals.h"
#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "schemas/scene.h"
#include "tests/support/analytic_scans.h"
#include "tests/support/sim_views.h"

namespace insitu {
namespace {

constexpr double kMaxTranslationErrorM = 2e-3;  // 2 mm at the object's centre
constexpr double kMaxRotationErrorDeg = 0.2;
// Ours against the peer's, both refined by the same ICP, from their own starts.
constexpr double kPeerAgreementM = 3e-3;  // 3 mm at the object's centre
constexpr double kPeerAgreementDeg = 0.3;
constexpr int kDrawsPerScene = 8;
constexpr int kPeerDrawsPerScene = 4;  // the peer's RANSAC is the slow part of this test
// Normals over 1 cm, for the model and the scans: the watering can's thin spout and handle
// are what fix its rotation about its body's axis, and 2 cm normals blur them away (the
// rotation is then off by up to a degree, from the true pose as from the search's).
constexpr double kNormalRadiusM = 0.01;

using sim_views::take_view;
using sim_views::View;

// PCA normals of `query` over `cloud`, toward `eye`; zero where too few neighbours.
Eigen::Matrix3Xf normals_of(const Eigen::Matrix3Xf& cloud, const Eigen::Matrix3Xf& query,
                            const Eigen::Vector3d& eye) {
  KdTree tree;
  tree.build(static_cast<std::size_t>(cloud.cols()), cloud.data());
  Eigen::Matrix3Xf n(3, query.cols());
  std::vector<std::uint8_t> ok(static_cast<std::size_t>(query.cols()));
  pca_normals(tree, static_cast<std::size_t>(query.cols()), query.data(),
              static_cast<float>(kNormalRadiusM), 5, eye.cast<float>(), n.data(), ok.data());
  return n;
}

Eigen::Matrix3Xf transformed(const Pose& X, const Eigen::Matrix3Xf& p) {
  return (X.linear().cast<float>() * p).colwise() + X.translation().cast<float>();
}

double yaw_deg_of(const Pose& X) {
  return rad_to_deg(std::atan2(X.linear()(1, 0), X.linear()(0, 0)));
}

// The azimuth (deg) from the object toward the robot's base at robot.X_WB.
double toward_robot_deg(const Scene& scene) {
  const Eigen::Vector3d d = scene.robot.X_WB.translation() - scene.object_bbox.center();
  return rad_to_deg(std::atan2(d.y(), d.x()));
}

// The model: views from the robot's side (up to 60 degrees either way, and one from above),
// normals toward each view's scanner.
PointSet robot_side_model(const Scene& scene, const SimScanner& scanner) {
  PointSet model(0, true);
  std::uint64_t seed = 1;
  for (const auto& [az, el] : {std::pair{-60.0, 30.0}, {-30.0, 50.0}, {0.0, 25.0}, {30.0, 50.0},
                               {60.0, 30.0}, {0.0, 70.0}}) {
    const View v = take_view(scene, scanner, toward_robot_deg(scene) + az, el, seed++);
    const Eigen::Matrix3Xf n = normals_of(v.p_W, v.p_W, v.X_WS.translation());
    const std::size_t old = model.size();
    model.resize(old + static_cast<std::size_t>(v.p_W.cols()));
    model.mutable_xyz().rightCols(v.p_W.cols()) = v.p_W;
    model.mutable_normals().rightCols(v.p_W.cols()) = n;
  }
  return model;
}

// A base station on the side of the object at `azimuth_deg` (from the object's centre), as far
// from it as the scene's own base, on the same floor, facing it.
Pose station_base(const Scene& scene, double azimuth_deg) {
  const Eigen::Vector3d c = scene.object_bbox.center();
  const Eigen::Vector3d b = scene.robot.X_WB.translation();
  const double distance_m = (b - c).head<2>().norm();
  const double az = deg_to_rad(azimuth_deg);
  Pose X_WB = Pose::Identity();
  X_WB.linear() = Eigen::AngleAxisd(az + kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_WB.translation() = Eigen::Vector3d(c.x() + distance_m * std::cos(az),
                                       c.y() + distance_m * std::sin(az), b.z());
  return X_WB;
}

// The pose of the true base in the believed one: an offset in the floor plane and a yaw.
Pose base_error(double dx_m, double dy_m, double yaw_deg) {
  Pose E = Pose::Identity();
  E.linear() = Eigen::AngleAxisd(deg_to_rad(yaw_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  E.translation() = Eigen::Vector3d(dx_m, dy_m, 0.0);
  return E;
}

// A scan from a station whose base is off its believed pose by E: its points and scanner pose
// are reported through the believed base.
struct StationScan {
  Pose X_WS_true;
  Pose X_WS_reported;
  Pose X_WB_believed;
  Eigen::Matrix3Xf source_W;  // the object points through the reported pose
};

StationScan station_scan(const View& view, const Pose& X_WB_true, const Pose& E) {
  StationScan s;
  s.X_WB_believed = X_WB_true * E.inverse();
  const Pose X_reported_true = s.X_WB_believed * X_WB_true.inverse();
  s.X_WS_true = view.X_WS;
  s.X_WS_reported = X_reported_true * view.X_WS;
  s.source_W = transformed(X_reported_true, view.p_W);
  return s;
}

struct PoseError {
  double translation_m = 0.0;
  double rotation_deg = 0.0;
};

// As the pipeline measures it: relative = X_used * X_true^-1, its displacement of the object's
// bbox centre c and its rotation angle.
PoseError pose_error(const Pose& X_used, const Pose& X_true, const Eigen::Vector3d& c) {
  const Pose relative = X_used * X_true.inverse();
  return {(relative * c - c).norm(), rad_to_deg(Eigen::AngleAxisd(relative.linear()).angle())};
}

RegisterConfig icp_config() {
  RegisterConfig config;
  config.source_normal_radius_m = kNormalRadiusM;
  return config;
}

StationRegistrationResult register_scan(const PointSet& model, const StationScan& s,
                                        Parallelism parallelism = {}) {
  return register_station_scan(model, s.source_W, nullptr, s.X_WS_reported.translation(),
                               s.X_WB_believed, StationRegistrationConfig{}, icp_config(),
                               parallelism);
}

std::string summary(const StationRegistrationResult& r) {
  return r.detail + " (" + std::to_string(r.starts) + " starts, " + std::to_string(r.refined) +
         " refined, " + std::to_string(r.converged) + " converged within the bound; icp " +
         to_string(r.icp.status) + ")";
}

// The placement bound plus slack of StationRegistrationConfig's defaults.
bool within_default_bound(const Pose& X_BbBt) {
  const StationRegistrationConfig c;
  const Eigen::Vector3d t = X_BbBt.translation();
  const double tilt_deg = rad_to_deg(std::acos(std::clamp(X_BbBt.linear()(2, 2), -1.0, 1.0)));
  return std::abs(t.x()) <= c.max_offset_m + c.slack_m &&
         std::abs(t.y()) <= c.max_offset_m + c.slack_m && std::abs(t.z()) <= c.slack_m &&
         std::abs(yaw_deg_of(X_BbBt)) <= c.max_yaw_deg + c.slack_deg && tilt_deg <= c.slack_deg;
}

// ---- The peer: PCL's FPFH + SampleConsensusPrerejective, then the same ICP ---------------------

using PclCloud = pcl::PointCloud<pcl::PointNormal>;
using PclFeatures = pcl::PointCloud<pcl::FPFHSignature33>;

constexpr float kPeerVoxelM = 0.015f;           // the downsampled clouds' voxel edge
constexpr float kPeerInlierDistanceM = 0.02f;   // a RANSAC inlier's distance to the model

// The first point of each occupied voxel (in voxel order), with its normal: the given one, or
// PCA over the whole cloud toward `eye`. Points without a normal are left out.
PclCloud::Ptr downsampled(const Eigen::Matrix3Xf& p, const Eigen::Matrix3Xf* normals,
                          const Eigen::Vector3d& eye) {
  std::map<std::tuple<int, int, int>, Eigen::Index> first;
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    const Eigen::Vector3f v = (p.col(i) / kPeerVoxelM).array().floor();
    first.emplace(std::tuple{static_cast<int>(v.x()), static_cast<int>(v.y()),
                             static_cast<int>(v.z())},
                  i);
  }
  Eigen::Matrix3Xf q(3, static_cast<Eigen::Index>(first.size()));
  Eigen::Matrix3Xf qn(3, q.cols());
  Eigen::Index k = 0;
  for (const auto& [voxel, i] : first) {
    q.col(k) = p.col(i);
    if (normals != nullptr) qn.col(k) = normals->col(i);
    ++k;
  }
  if (normals == nullptr) qn = normals_of(p, q, eye);
  auto cloud = std::make_shared<PclCloud>();
  for (Eigen::Index i = 0; i < q.cols(); ++i) {
    if (qn.col(i).squaredNorm() < 0.25f) continue;
    pcl::PointNormal pt;
    pt.x = q(0, i);
    pt.y = q(1, i);
    pt.z = q(2, i);
    pt.normal_x = qn(0, i);
    pt.normal_y = qn(1, i);
    pt.normal_z = qn(2, i);
    cloud->push_back(pt);
  }
  return cloud;
}

PclFeatures::Ptr fpfh(const PclCloud::Ptr& cloud) {
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> estimation(2);
  estimation.setInputCloud(cloud);
  estimation.setInputNormals(cloud);
  estimation.setRadiusSearch(5.0 * kPeerVoxelM);
  auto features = std::make_shared<PclFeatures>();
  estimation.compute(*features);
  return features;
}

struct PeerResult {
  bool found = false;  // RANSAC found a pose and the ICP converged from it
  Pose X_correction_W = Pose::Identity();
};

// The peer's correction (p_true ≈ X p_reported): a global RANSAC over FPFH matches of the
// downsampled scan to the downsampled model, then the ICP from there. It knows nothing of the
// bound, and it is unreliable here: FPFH tells little apart on the chair's flat boards and the
// can's round body, and for some draws the best hypothesis is a wrong pose (flipped, or turned
// by about 90 degrees) that the ICP then refines or rejects.
PeerResult peer_register(const PointSet& model, const PclCloud::Ptr& target,
                         const PclFeatures::Ptr& target_features, const StationScan& s,
                         unsigned seed) {
  const PclCloud::Ptr source = downsampled(s.source_W, nullptr, s.X_WS_reported.translation());
  pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> sac;
  sac.setInputSource(source);
  sac.setSourceFeatures(fpfh(source));
  sac.setInputTarget(target);
  sac.setTargetFeatures(target_features);
  sac.setMaximumIterations(20000);
  sac.setNumberOfSamples(3);
  sac.setCorrespondenceRandomness(5);
  sac.setSimilarityThreshold(0.9f);
  sac.setMaxCorrespondenceDistance(kPeerInlierDistanceM);
  // Of the hypotheses with at least this fraction of inliers, SampleConsensusPrerejective keeps
  // the one of the smallest mean squared inlier distance. Wrong poses reach lower fractions
  // with small distances: the chair's scans placed on its model's planes, flipped, and the
  // watering can's turned by 90 degrees about its round body; these scans overlap their
  // models by about 90 percent, which only the true pose reaches.
  sac.setInlierFraction(0.9f);
  // SampleConsensusPrerejective draws its samples with std::rand(): seeding that generator is
  // the only way to make its run repeatable.
  std::srand(seed);
  PclCloud aligned;
  sac.align(aligned);
  PeerResult peer;
  if (!sac.hasConverged()) return peer;
  Pose T = Pose::Identity();
  T.matrix() = sac.getFinalTransformation().cast<double>();
  RegisterConfig config = icp_config();  // the same ICP, with room for a global start's error
  config.max_correction_m = 0.3;
  config.max_correction_deg = 30.0;
  PointToPlaneRegistration registration(config);
  registration.set_target(model);
  const RegisterResult r = registration.align(transformed(T, s.source_W), nullptr,
                                              T * s.X_WS_reported.translation());
  if (!r) return peer;
  peer.found = true;
  peer.X_correction_W = r.X_correction_W * T;
  return peer;
}

// ---- Tests ------------------------------------------------------------------------------------

struct SceneSetup {
  Scene scene;
  std::unique_ptr<World> world;
  std::unique_ptr<SimScanner> scanner;
  PointSet model;

  explicit SceneSetup(const std::string& name)
      : scene(load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/" + name + ".json")),
        world(std::make_unique<World>(scene)),
        scanner(std::make_unique<SimScanner>(scene.scanner, *world)),
        model(robot_side_model(scene, *scanner)) {}

  // A scan from the station `around_deg` around the object from the robot's side, at
  // `elevation_deg`, whose base is off by E.
  StationScan scan(double around_deg, double elevation_deg, const Pose& E,
                   std::uint64_t seed) const {
    const double az = toward_robot_deg(scene) + around_deg;
    const View view = take_view(scene, *scanner, az, elevation_deg, seed);
    return station_scan(view, station_base(scene, az), E);
  }
};

// Where a scene's stations can see the object from: `sides` +1 for counterclockwise (seen from
// above) from the robot's side, -1 for clockwise, between `min_around_deg` and `max_around_deg`.
// The chair's scene has a cabinet on its +y side (clockwise) that hides the chair, and a pole
// on the other side 57 degrees around that the scanner would stand in up to about 65 degrees.
// The watering can on the table is open on both sides.
struct Stations {
  std::vector<double> sides;
  double min_around_deg = 60.0;
  double max_around_deg = 80.0;
};

Stations stations(const std::string& scene) {
  return scene == "chair" ? Stations{{1.0}, 66.0, 80.0} : Stations{{1.0, -1.0}, 60.0, 80.0};
}

class StationOnScene : public ::testing::TestWithParam<std::string> {};

TEST_P(StationOnScene, RegistersScansFromOtherSides) {
  const SceneSetup setup(GetParam());
  const Eigen::Vector3d c = setup.scene.object_bbox.center();
  const PclCloud::Ptr target =
      downsampled(setup.model.xyz(), &setup.model.normals(), Eigen::Vector3d::Zero());
  const PclFeatures::Ptr target_features = fpfh(target);
  std::mt19937_64 rng(GetParam() == "chair" ? 41 : 43);
  std::uniform_real_distribution<double> offset_m(-0.05, 0.05), yaw_deg(-5.0, 5.0);
  const Stations where = stations(GetParam());
  std::uniform_real_distribution<double> around_deg(where.min_around_deg, where.max_around_deg);
  std::uniform_real_distribution<double> elevation_deg(30.0, 50.0);
  PoseError worst;
  int peer_found = 0, peer_within_bound = 0;
  for (int draw = 0; draw < kDrawsPerScene; ++draw) {
    const double side = where.sides[static_cast<std::size_t>(draw) % where.sides.size()];
    const double around = side * around_deg(rng);
    const double elevation = elevation_deg(rng);
    const Pose E = base_error(offset_m(rng), offset_m(rng), yaw_deg(rng));
    const StationScan s = setup.scan(around, elevation, E, 100 + draw);
    const StationRegistrationResult r = register_scan(setup.model, s);
    const PoseError e = pose_error(r.X_correction_W * s.X_WS_reported, s.X_WS_true, c);
    SCOPED_TRACE(::testing::Message()
                 << GetParam() << " draw " << draw << " from " << around << " deg around, "
                 << elevation << " deg up, " << s.source_W.cols() << " points; base error ("
                 << E.translation().x() * 1e3 << ", " << E.translation().y() * 1e3 << ") mm "
                 << yaw_deg_of(E) << " deg: " << summary(r) << "; error "
                 << e.translation_m * 1e3 << " mm " << e.rotation_deg << " deg");
    ASSERT_TRUE(r.accepted);
    EXPECT_LE(e.translation_m, kMaxTranslationErrorM);
    EXPECT_LE(e.rotation_deg, kMaxRotationErrorDeg);
    worst.translation_m = std::max(worst.translation_m, e.translation_m);
    worst.rotation_deg = std::max(worst.rotation_deg, e.rotation_deg);

    if (draw >= kPeerDrawsPerScene) continue;
    const PeerResult peer = peer_register(setup.model, target, target_features, s, 17u + draw);
    if (!peer.found) continue;
    ++peer_found;
    if (!within_default_bound(s.X_WB_believed.inverse() * peer.X_correction_W * s.X_WB_believed))
      continue;
    ++peer_within_bound;
    const PoseError d = pose_error(peer.X_correction_W, r.X_correction_W, c);
    EXPECT_LE(d.translation_m, kPeerAgreementM) << "the peer's fit differs";
    EXPECT_LE(d.rotation_deg, kPeerAgreementDeg) << "the peer's fit differs";
  }
  // PCL's RANSAC is unreliable on these objects (see peer_register): it is compared where it
  // lands within the bound, which it does for some of the draws.
  EXPECT_GE(peer_within_bound, 1) << "the peer never found a fit within the bound";
  RecordProperty("worst_translation_mm", std::to_string(worst.translation_m * 1e3));
  RecordProperty("worst_rotation_deg", std::to_string(worst.rotation_deg));
  RecordProperty("peer_found", std::to_string(peer_found));
  RecordProperty("peer_within_bound", std::to_string(peer_within_bound));
}

TEST_P(StationOnScene, RefusesBaseErrorsBeyondTheBound) {
  const SceneSetup setup(GetParam());
  const double around = stations(GetParam()).sides.front() * 75.0;
  std::uint64_t seed = 200;
  for (const Pose& E : {base_error(0.25, 0.0, 20.0), base_error(-0.18, 0.18, -20.0),
                        base_error(0.0, -0.25, 12.0)}) {
    const StationScan s = setup.scan(around, 40.0, E, seed++);
    const StationRegistrationResult r = register_scan(setup.model, s);
    SCOPED_TRACE(summary(r));
    EXPECT_FALSE(r.accepted);
    EXPECT_THAT(r.detail, ::testing::StartsWith("refused: "));
    EXPECT_TRUE(r.X_correction_W.isApprox(Pose::Identity()));
  }
}

INSTANTIATE_TEST_SUITE_P(BundledScenes, StationOnScene, ::testing::Values("chair", "table"));

TEST(StationRegistration, RefusesAnotherObjectsScan) {
  const SceneSetup chair("chair"), table("table");
  const Pose E = base_error(0.02, -0.01, 2.0);
  // The watering can's scan against the chair's model, and the chair's against the can's.
  for (const auto& [model, scan] : {std::pair{&chair, table.scan(-75.0, 40.0, E, 300)},
                                    std::pair{&table, chair.scan(75.0, 40.0, E, 301)}}) {
    const StationRegistrationResult r = register_scan(model->model, scan);
    SCOPED_TRACE(summary(r));
    EXPECT_FALSE(r.accepted);
    EXPECT_THAT(r.detail, ::testing::StartsWith("refused: "));
  }
}

// A row of identical posts 4 cm apart before a wall, longer than the scan sees of it: the scan
// fits as well a post or two to either side of its true place, within the bound or beyond it.
// Refused as ambiguous, or because the fit found best is one beyond the bound.
TEST(StationRegistration, RefusesAnAmbiguousFit) {
  constexpr double kPitchM = 0.04;
  analytic::Object posts;
  for (int i = -15; i <= 15; ++i) {
    analytic::Box post;
    post.X_WB.translation() = Eigen::Vector3d(0.8, kPitchM * i, 0.2);
    post.half_m = Eigen::Vector3d(0.01, 0.01, 0.2);
    posts.boxes.push_back(post);
  }
  analytic::Box wall;
  wall.X_WB.translation() = Eigen::Vector3d(0.86, 0.0, 0.25);
  wall.half_m = Eigen::Vector3d(0.01, 0.7, 0.25);
  posts.boxes.push_back(wall);
  std::mt19937_64 rng(5);
  const double fov_rad = deg_to_rad(45.0);
  PointSet model(0, true);
  for (double y_m : {-0.3, 0.0, 0.3}) {
    const Eigen::Vector3d eye(0.1, y_m, 0.6);
    const analytic::Scan scan = analytic::scan(
        posts, analytic::look_at(eye, Eigen::Vector3d(0.8, y_m, 0.2)), 256, 256, fov_rad, 0.001,
        rng);
    const std::size_t old = model.size();
    model.resize(old + static_cast<std::size_t>(scan.p_W.cols()));
    model.mutable_xyz().rightCols(scan.p_W.cols()) = scan.p_W;
    model.mutable_normals().rightCols(scan.p_W.cols()) = normals_of(scan.p_W, scan.p_W, eye);
  }
  // Scans from a base at the origin facing the row, of the row's middle only (no end post).
  View view;
  view.X_WS = analytic::look_at(Eigen::Vector3d(0.2, 0.0, 0.55), Eigen::Vector3d(0.8, 0.0, 0.2));
  const analytic::Scan scan = analytic::scan(posts, view.X_WS, 256, 256, fov_rad, 0.001, rng);
  std::vector<Eigen::Index> middle;
  for (Eigen::Index i = 0; i < scan.p_W.cols(); ++i)
    if (std::abs(scan.p_W(1, i)) <= 0.15f) middle.push_back(i);
  view.p_W.resize(3, static_cast<Eigen::Index>(middle.size()));
  for (std::size_t k = 0; k < middle.size(); ++k)
    view.p_W.col(static_cast<Eigen::Index>(k)) = scan.p_W.col(middle[k]);
  for (const Pose& E : {base_error(0.01, 0.005, 1.0), base_error(-0.02, 0.01, -2.0),
                        base_error(0.0, -0.02, 3.0)}) {
    const StationScan s = station_scan(view, Pose::Identity(), E);
    const StationRegistrationResult r = register_scan(model, s);
    SCOPED_TRACE(summary(r));
    EXPECT_FALSE(r.accepted);
    EXPECT_THAT(r.detail,
                ::testing::ContainsRegex("^refused: (ambiguous|the best fit lies outside|what it "
                                         "shares with the model fixes one direction too "
                                         "weakly)"));
  }
}

TEST(StationRegistration, SameResultAtAnyThreadCount) {
  const SceneSetup chair("chair");
  const StationScan s = chair.scan(80.0, 40.0, base_error(-0.03, 0.04, -3.5), 400);
  const StationRegistrationResult one = register_scan(chair.model, s, Parallelism{1});
  const StationRegistrationResult two = register_scan(chair.model, s, Parallelism{2});
  ASSERT_TRUE(one.accepted) << summary(one);
  EXPECT_EQ(one.detail, two.detail);
  EXPECT_EQ(one.X_correction_W.matrix(), two.X_correction_W.matrix());
  EXPECT_EQ(one.icp.iterations, two.icp.iterations);
  EXPECT_EQ(one.converged, two.converged);
}

TEST(StationRegistrationConfig, NamesTheKeyOfAnInvalidValue) {
  std::string error;
  EXPECT_TRUE(StationRegistrationConfig{}.is_valid(&error));
  StationRegistrationConfig config;
  config.yaw_step_deg = 0.0;
  EXPECT_FALSE(config.is_valid(&error));
  EXPECT_EQ(error, "yaw_step_deg: must be > 0");
  const PointSet model(10, true);
  const Eigen::Matrix3Xf source = Eigen::Matrix3Xf::Zero(3, 10);
  EXPECT_THAT(
      [&] {
        register_station_scan(model, source, nullptr, Eigen::Vector3d::Zero(), Pose::Identity(),
                              config, RegisterConfig{});
      },
      ::testing::ThrowsMessage<std::invalid_argument>(
          ::testing::HasSubstr("StationRegistrationConfig: yaw_step_deg")));
  const Eigen::Matrix3Xf normals = Eigen::Matrix3Xf::Zero(3, 9);
  EXPECT_THAT(
      [&] {
        register_station_scan(model, source, &normals, Eigen::Vector3d::Zero(), Pose::Identity(),
                              StationRegistrationConfig{}, RegisterConfig{});
      },
      ::testing::ThrowsMessage<std::invalid_argument>(::testing::HasSubstr("9 normals for 10")));
}

}  // namespace
}  // namespace insitu
