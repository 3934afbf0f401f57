// TargetStage on simulated scans (pipeline/sim) of analytic objects on a floor, against their
// exact geometry:
//  - a box: every target lies on the occlusion surface of a silhouette edge of the box (the
//    plane through the scanner origin and the edge, beyond the edge) within d_res of the edge,
//    with the normal of that plane (see below for why that is the true normal);
//  - a sphere: the normals are the sphere's own normals along its silhouette;
//  - a tall box on a low one: far targets continue the low top into the tall one's shadow, with
//    its normal;
//  - scanning the box from enough views empties the set (the termination criterion), while
//    views from one side only never do.
//
// The true normal of a near target. The surface hidden behind a silhouette starts at the
// silhouette and lies in the shadow, i.e. beyond the occlusion surface. Along a smooth silhouette
// (the sphere) the occlusion surface is tangent to the object, so its normal is exactly the
// object's normal where the hidden surface starts: that is tested against the sphere's normals.
// At a sharp edge (the box) the hidden face turns further away than the occlusion surface by an
// angle nothing in the scan reveals; the occlusion surface is the nearest orientation the face can
// have, and the normal of the analytic occlusion plane is what the estimate must match there.

#include "stages/buffer_keys.h"
#include "stages/targets.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "stages/integrate.h"
#include "stages/register.h"
#include "tests/support/box_on_floor.h"

namespace insitu {
namespace {

namespace bf = box_on_floor;

constexpr double kOnSurfaceM = 0.004;   // 4 mm: a pixel pitch at 0.7 m (2.1 mm) plus 2 sigma of noise
constexpr double kMaxNormalErrorDeg = 10.0;

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return rad_to_deg(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

Eigen::Vector3d position(const TargetSet& t, std::size_t i) {
  return t.position_W().col(static_cast<Eigen::Index>(i)).cast<double>();
}
Eigen::Vector3d normal(const TargetSet& t, std::size_t i) {
  return t.normal_W().col(static_cast<Eigen::Index>(i)).cast<double>();
}

// A world, a scanner, and the stages, for one scene.
struct Rig {
  Scene scene;
  World world;
  SimScanner scanner;

  explicit Rig(Scene s) : scene(std::move(s)), world(scene), scanner(scene.scanner, world) {}

  RangeImage scan(const Pose& X_WS, std::uint64_t seed) const {
    RangeImage image;
    scanner.scan(X_WS, seed, &image);
    return image;
  }
};

// One scan's targets (extract(): Algorithm 1 on that scan alone), with its model.
TargetSet targets_of_one_scan(const Rig& rig, const Pose& X_WS, std::uint64_t seed, TargetConfig config = {}) {
  const RangeImage image = rig.scan(X_WS, seed);
  PointSet model(0, true, true);
  IntegrateStage integrate(rig.scene.scanner, rig.scene.object_bbox);
  integrate.integrate(image, X_WS, model);
  TargetStage stage(rig.scene.scanner, rig.scene.object_bbox, config);
  TargetSet targets;
  stage.extract(image, X_WS, 0, model, &targets);
  return targets;
}

// Where a target of the box lies with respect to the silhouette edges seen from `eye`.
struct Match {
  const bf::Silhouette* silhouette = nullptr;
  double plane_distance_m = std::numeric_limits<double>::infinity();
  double edge_distance_m = std::numeric_limits<double>::infinity();
  double end_distance_m = 0.0;  // to the nearer end of the edge
};
Match nearest_silhouette(const std::vector<bf::Silhouette>& silhouettes, const Eigen::Vector3d& p,
                         double reach_m) {
  Match best;
  for (const bf::Silhouette& s : silhouettes) {
    const double edge = bf::distance_to_segment(p, s.edge.a_W, s.edge.b_W);
    if (edge > reach_m) continue;
    const double plane = std::abs(s.occlusion_normal_W.dot(p - s.edge.a_W));
    if (plane < best.plane_distance_m) {
      best.silhouette = &s;
      best.plane_distance_m = plane;
      best.edge_distance_m = edge;
      best.end_distance_m = std::min((p - s.edge.a_W).norm(), (p - s.edge.b_W).norm());
    }
  }
  return best;
}

// How deep p lies inside the box (negative outside).
double depth_inside(const bf::Box& box, const Eigen::Vector3d& p) {
  return -((p - box.center_W).cwiseAbs() - box.half_m).maxCoeff();
}

// Views of the box from which no visible face is seen at more than ~63 degrees (so all its
// discontinuities are silhouettes against the floor): the diagonals at 35 degrees, and from
// above, where the four side faces face away.
const std::vector<std::pair<double, double>> kCleanViews = {{45, 35}, {135, 35}, {225, 35}, {0, 85}};

TEST(TargetConfig, Validates) {
  std::string error;
  EXPECT_TRUE(TargetConfig{}.is_valid(&error));
  TargetConfig c;
  c.d_res_m = -1.0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("d_res_m"), std::string::npos);
  c = {};
  c.min_neighbours = 2;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("min_neighbours"), std::string::npos);
  c = {};
  c.max_incidence_rad = 2.0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("max_incidence_rad"), std::string::npos);
  EXPECT_THROW(TargetStage(ScannerConfig{}, Aabb{}, c), std::invalid_argument);
}

TEST(TargetsOfABox, LieOnTheOcclusionSurfacesOfItsSilhouetteWithTheirNormals) {
  const bf::Box box;
  const Rig rig(bf::make_scene(box));
  const TargetConfig config;
  std::uint64_t seed = 10;
  for (const auto& [az, el] : kCleanViews) {
    SCOPED_TRACE(::testing::Message() << "view az " << az << " el " << el);
    const Pose X_WS = bf::view(box.center_W, 0.7, az, el);
    const std::vector<bf::Silhouette> silhouettes = bf::silhouettes(box, X_WS.translation());
    const TargetSet targets = targets_of_one_scan(rig, X_WS, seed++);
    ASSERT_GT(targets.size(), 100u);
    std::size_t normals_checked = 0;
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const Eigen::Vector3d p = position(targets, i);
      // Every target: a near one (the far ends are on the floor, outside the box), inside
      // object_bbox, outside the box, on the occlusion plane of a silhouette edge within d_res of
      // the edge.
      ASSERT_EQ(targets.kind()[i], TargetKind::kNear) << p.transpose();
      ASSERT_TRUE(rig.scene.object_bbox.contains(p));
      ASSERT_LT(depth_inside(box, p), 0.002) << p.transpose();
      const Match m = nearest_silhouette(silhouettes, p, config.d_res_m + kOnSurfaceM);
      ASSERT_NE(m.silhouette, nullptr) << "no silhouette edge within d_res of " << p.transpose();
      ASSERT_LT(m.plane_distance_m, kOnSurfaceM) << p.transpose();
      ASSERT_EQ(targets.scan_index()[i], 0);
      ASSERT_NEAR(normal(targets, i).norm(), 1.0, 1e-4);
      // Normals where the PCA ball holds one occlusion plane only: away from the edge's ends
      // (beyond them the occlusion surface turns to the next edge's plane).
      if (m.end_distance_m < config.pca_radius_m + 0.005) continue;
      ++normals_checked;
      ASSERT_EQ(targets.pca_normal()[i], 1);
      EXPECT_LT(angle_deg(normal(targets, i), m.silhouette->occlusion_normal_W), kMaxNormalErrorDeg)
          << p.transpose() << " normal " << normal(targets, i).transpose() << " truth "
          << m.silhouette->occlusion_normal_W.transpose();
    }
    EXPECT_GT(normals_checked, 20u);
  }
}

TEST(TargetsOfABox, TheObjectAndOcclusionUnionTiltsNearNormalsTowardsTheSeenFace) {
  // NearNormalSource::kObjectAndOcclusion (the paper's section 3.4 prose): the PCA over the seen
  // face and the occlusion surface gives a normal between theirs.
  const bf::Box box;
  const Rig rig(bf::make_scene(box));
  TargetConfig config;
  config.near_normals = NearNormalSource::kObjectAndOcclusion;
  const Pose X_WS = bf::view(box.center_W, 0.7, 45, 35);
  const std::vector<bf::Silhouette> silhouettes = bf::silhouettes(box, X_WS.translation());
  const TargetSet targets = targets_of_one_scan(rig, X_WS, 3, config);
  std::size_t checked = 0;
  double sum_tilt_deg = 0.0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const Eigen::Vector3d p = position(targets, i);
    const Match m = nearest_silhouette(silhouettes, p, config.d_res_m + kOnSurfaceM);
    if (m.silhouette == nullptr || m.end_distance_m < config.pca_radius_m + 0.005) continue;
    const Eigen::Vector3d n = normal(targets, i);
    const double to_occlusion = angle_deg(n, m.silhouette->occlusion_normal_W);
    const double to_seen = angle_deg(n, m.silhouette->seen_normal_W);
    const double between = angle_deg(m.silhouette->occlusion_normal_W, m.silhouette->seen_normal_W);
    EXPECT_NEAR(to_occlusion + to_seen, between, 5.0) << p.transpose();
    sum_tilt_deg += to_occlusion;
    ++checked;
  }
  ASSERT_GT(checked, 20u);
  EXPECT_GT(sum_tilt_deg / static_cast<double>(checked), 10.0);  // clearly tilted
}

TEST(TargetsOfASphere, NormalsAreTheSpheresNormalsAlongItsSilhouette) {
  // A smooth object: its silhouette is a contour where the rays graze it. With a breakdown
  // angle near 90 degrees the scanner sees it up to the contour, so the discontinuities are the
  // tangent rays of the paper's case (iii). The sphere floats 22 cm above the floor, so that the
  // range jumps to the floor are large all around the contour.
  const Eigen::Vector3d center(0.8, 0.0, 0.3);
  const double radius = 0.08;
  Scene scene = bf::make_scene();
  scene.objects[0].kind = Shape::Kind::kSphere;
  scene.objects[0].radius_m = radius;
  scene.objects[0].X_WO = Pose::Identity();
  scene.objects[0].X_WO.translation() = center;
  scene.object_bbox.min = center - Eigen::Vector3d::Constant(radius + 0.01);
  scene.object_bbox.max = center + Eigen::Vector3d::Constant(radius + 0.01);
  scene.scanner.breakdown_angle_rad = deg_to_rad(89.0);
  const Rig rig(scene);
  const TargetConfig config;
  for (const auto& [az, el] : std::vector<std::pair<double, double>>{{0, 40}, {120, 60}}) {
    SCOPED_TRACE(::testing::Message() << "view az " << az << " el " << el);
    const Pose X_WS = bf::view(center, 0.6, az, el);
    const Eigen::Vector3d eye = X_WS.translation();
    const double distance = (eye - center).norm();
    const Eigen::Vector3d u = (eye - center) / distance;
    // The contour: the circle of tangency, in the plane normal to u at R^2 / D from the centre.
    const Eigen::Vector3d contour_center = center + (radius * radius / distance) * u;
    const double contour_radius = radius * std::sqrt(1.0 - radius * radius / (distance * distance));
    const double cone_half_angle = std::asin(radius / distance);
    const TargetSet targets = targets_of_one_scan(rig, X_WS, 21);
    std::size_t checked = 0;
    for (std::size_t i = 0; i < targets.size(); ++i) {
      const Eigen::Vector3d p = position(targets, i);
      ASSERT_EQ(targets.kind()[i], TargetKind::kNear);
      // On the tangent cone from the eye, beyond the contour, within d_res of it.
      const Eigen::Vector3d to_p = p - eye;
      const double off_cone = to_p.norm() * std::sin(std::acos(std::clamp(to_p.normalized().dot(-u), -1.0, 1.0)) - cone_half_angle);
      ASSERT_LT(std::abs(off_cone), kOnSurfaceM) << p.transpose();
      Eigen::Vector3d v = (p - contour_center) - (p - contour_center).dot(u) * u;
      const Eigen::Vector3d contour_point = contour_center + contour_radius * v.normalized();
      ASSERT_LT((p - contour_point).norm(), config.d_res_m + kOnSurfaceM) << p.transpose();
      ASSERT_GT((p - center).norm(), radius - 0.002);  // outside the sphere
      const Eigen::Vector3d truth = (contour_point - center).normalized();
      EXPECT_LT(angle_deg(normal(targets, i), truth), kMaxNormalErrorDeg) << p.transpose();
      ++checked;
    }
    EXPECT_GT(checked, 50u);
  }
}

TEST(TargetsOfAStep, FarTargetsContinueTheFarSurfaceWithItsNormal) {
  // A tall post on a low slab (both the object): seen from above at 55 degrees, the post's top
  // edge casts its shadow on the slab's top, so the jumps there end on the slab.
  Scene scene = bf::make_scene();
  Shape slab = scene.objects[0];
  slab.X_WO.translation() = Eigen::Vector3d(0.85, 0.0, 0.025);
  slab.box_size_m = Eigen::Vector3d(0.25, 0.25, 0.05);
  Shape post = scene.objects[0];
  post.X_WO.translation() = Eigen::Vector3d(0.78, 0.0, 0.1);
  post.box_size_m = Eigen::Vector3d(0.06, 0.06, 0.2);
  post.json_path = "/objects/1";
  scene.objects = {slab, post};
  scene.object_bbox.min = Eigen::Vector3d(0.715, -0.135, 0.005);
  scene.object_bbox.max = Eigen::Vector3d(0.985, 0.135, 0.21);
  const Rig rig(scene);
  const TargetConfig config;
  const Pose X_WS = bf::view(Eigen::Vector3d(0.85, 0.0, 0.05), 0.7, 180.0, 55.0);
  bf::Box post_box;
  post_box.center_W = post.X_WO.translation();
  post_box.half_m = post.box_size_m / 2.0;
  const std::vector<bf::Silhouette> post_silhouettes = bf::silhouettes(post_box, X_WS.translation());
  const TargetSet targets = targets_of_one_scan(rig, X_WS, 31);
  const double slab_top = 0.05;
  std::size_t far = 0, far_checked = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    if (targets.kind()[i] != TargetKind::kFar) continue;
    ++far;
    const Eigen::Vector3d p = position(targets, i);
    // Above the slab's top, within d_res (along a line rising at ~55 degrees) of it.
    ASSERT_GT(p.z(), slab_top - kOnSurfaceM) << p.transpose();
    ASSERT_LT(p.z(), slab_top + config.d_res_m + kOnSurfaceM) << p.transpose();
    // On the occlusion surface of one of the post's silhouette edges: the border of its shadow.
    double plane = std::numeric_limits<double>::infinity();
    for (const bf::Silhouette& s : post_silhouettes)
      plane = std::min(plane, std::abs(s.occlusion_normal_W.dot(p - s.edge.a_W)));
    ASSERT_LT(plane, kOnSurfaceM) << p.transpose();
    // The continuation of the slab's top: its normal, towards the scanner's side (up), where
    // the PCA ball holds the slab's top only (not the post's front face, nor the slab's sides).
    const bool top_only = bf::distance_to_box(post_box, p) > config.pca_radius_m + 0.005 &&
                          (p.head<2>() - slab.X_WO.translation().head<2>()).cwiseAbs().maxCoeff() <
                              slab.box_size_m.x() / 2.0 - config.pca_radius_m - 0.005;
    if (!top_only) continue;
    ++far_checked;
    EXPECT_LT(angle_deg(normal(targets, i), Eigen::Vector3d::UnitZ()), kMaxNormalErrorDeg) << p.transpose();
  }
  EXPECT_GT(far_checked, 10u);
  EXPECT_GT(far, 20u);
}

// Runs the stage over views of the box (each scan integrated first), returning it.
struct Campaign {
  bf::Box box;
  Rig rig{bf::make_scene(box)};
  PointSet model{0, true, true};
  IntegrateStage integrate;
  TargetStage targets;
  int index = 0;

  explicit Campaign(Parallelism parallelism = {})
      : integrate(rig.scene.scanner, rig.scene.object_bbox, {}, parallelism),
        targets(rig.scene.scanner, rig.scene.object_bbox, TargetConfig{}, parallelism) {}

  void scan(double az, double el) {
    const Pose X_WS = bf::view(box.center_W, 0.7, az, el);
    const RangeImage image = rig.scan(X_WS, 100 + static_cast<std::uint64_t>(index));
    integrate.integrate(image, X_WS, model);
    targets.update(image, X_WS, index, model);
    ++index;
  }
};

TEST(TargetUpdates, ScanningTheBoxFromEnoughViewsEmptiesTheSet) {
  Campaign c;
  // Around and above: four diagonals at 35 degrees, four faces at 55, the top, four low views.
  std::vector<std::pair<double, double>> views;
  for (int k = 0; k < 4; ++k) views.push_back({45.0 + 90.0 * k, 35.0});
  for (int k = 0; k < 4; ++k) views.push_back({90.0 * k, 55.0});
  views.push_back({0.0, 85.0});
  for (int k = 0; k < 3; ++k) views.push_back({22.5 + 120.0 * k, 25.0});
  std::size_t peak = 0;
  for (const auto& [az, el] : views) {
    c.scan(az, el);
    peak = std::max(peak, c.targets.targets().size());
    const TargetStats& s = c.targets.last_stats();
    EXPECT_EQ(s.total, c.targets.targets().size());
    EXPECT_EQ(s.in_bbox, s.seen_before + s.merged + s.added);
  }
  EXPECT_GT(peak, 100u);
  // The termination criterion of section 5: (nearly) no boundary left.
  EXPECT_LE(c.targets.targets().size(), 5u);
}

TEST(TargetUpdates, ViewsFromOneSideNeverEmptyItAndTheTargetsStayAtTheUnseenFace) {
  Campaign c;
  // Never from behind (x < box): the -x face is never seen.
  for (const auto& [az, el] : std::vector<std::pair<double, double>>{
           {-30, 35}, {0, 55}, {30, 35}, {0, 20}, {60, 45}, {-60, 45}, {0, 85}})
    c.scan(az, el);
  const TargetSet& t = c.targets.targets();
  ASSERT_GT(t.size(), 50u);
  const double back_face_x = c.box.center_W.x() - c.box.half_m.x();
  std::size_t near_back = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    near_back += std::abs(position(t, i).x() - back_face_x) < 0.03 ? 1 : 0;
  EXPECT_GT(near_back, t.size() * 9 / 10);
}

TEST(TargetUpdates, TheViewThatMadeATargetCannotRetireIt) {
  Campaign c;
  c.scan(0, 35);
  const std::size_t first = c.targets.targets().size();
  ASSERT_GT(first, 100u);
  c.scan(0, 35);  // the same pose, new noise
  EXPECT_EQ(c.targets.last_stats().retired, 0u);
  EXPECT_GE(c.targets.targets().size(), first);
  // Its new samples are the old ones again: nearly all merged.
  EXPECT_LT(c.targets.last_stats().added, first / 10);
}

TEST(TargetUpdates, DeterministicAtAnyThreadCount) {
  Campaign one(Parallelism{1}), two(Parallelism{2});
  for (const auto& [az, el] : std::vector<std::pair<double, double>>{{45, 35}, {160, 50}, {0, 85}}) {
    one.scan(az, el);
    two.scan(az, el);
  }
  const TargetSet &a = one.targets.targets(), &b = two.targets.targets();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.position_W(), b.position_W());
  EXPECT_EQ(a.normal_W(), b.normal_W());
  EXPECT_EQ(a.weight(), b.weight());
  EXPECT_EQ(a.scan_index(), b.scan_index());
}

TEST(TargetStage, RunReadsTheRegisteredScanAndTheModelAndWritesTheTargets) {
  const bf::Box box;
  const Rig rig(bf::make_scene(box));
  const Pose X_true = bf::view(box.center_W, 0.7, 45, 35);
  BufferStore buffers;
  Scan& scan = buffers.emplace(buffer::kScan);
  scan.index = 4;
  scan.image = rig.scan(X_true, 41);
  scan.X_WS = X_true;
  scan.X_WS.translation() += Eigen::Vector3d(0.0, 0.04, 0.0);  // the reported pose is off
  buffers.emplace(buffer::kRegistration).X_WS = X_true;
  PointSet& model = buffers.emplace(buffer::kModel, 0, true, true);
  IntegrateStage(rig.scene.scanner, rig.scene.object_bbox).integrate(scan.image, X_true, model);
  buffers.emplace(buffer::kTargets);
  TargetStage stage(rig.scene.scanner, rig.scene.object_bbox);
  EXPECT_EQ(stage.name(), "targets");
  EXPECT_EQ(stage.reads(),
            buffer_names(buffer::kScan, buffer::kRegistration, buffer::kModel, buffer::kTargets));
  EXPECT_EQ(stage.writes(), buffer_names(buffer::kTargets));
  stage.run(buffers);
  const TargetSet& targets = buffers.get(buffer::kTargets);
  ASSERT_GT(targets.size(), 100u);
  EXPECT_EQ(targets.scan_index()[0], 4);
  const std::vector<bf::Silhouette> silhouettes = bf::silhouettes(box, X_true.translation());
  // Algorithm 1's targets on the occlusion surfaces; the few boundary targets (step 6) beside
  // a silhouette edge, beyond it, where the scan could not tell what lies.
  std::size_t boundary = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const Match m = nearest_silhouette(silhouettes, position(targets, i), 0.03);
    if (targets.kind()[i] != TargetKind::kBoundary) {
      ASSERT_LT(m.plane_distance_m, kOnSurfaceM);
      continue;
    }
    ++boundary;
    ASSERT_NE(m.silhouette, nullptr);
    ASSERT_LT(m.edge_distance_m, stage.config().boundary_offset_m + kOnSurfaceM);
  }
  EXPECT_LT(boundary, targets.size() / 20);
  stage.reset();
  EXPECT_TRUE(stage.targets().empty());
  EXPECT_THROW(stage.update(RangeImage(3, 3), X_true, 0, model), std::invalid_argument);
}

}  // namespace
}  // namespace insitu
