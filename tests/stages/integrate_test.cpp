// IntegrateStage on simulated scans of an analytic box on a floor (pipeline/sim): points on the
// true surface with the true face normals, no duplicates within the spacing (checked by brute
// force), scan counts against the scans' true visibility, and determinism.

#include "stages/integrate.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/kdtree.h"
#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "stages/buffer_keys.h"
#include "stages/register.h"
#include "tests/support/box_on_floor.h"

namespace insitu {
namespace {

namespace bf = box_on_floor;

constexpr double kNoiseBoundM = 0.004;  // 4 sigma of the scanner's 1 mm noise

struct Fixture {
  bf::Box box;
  Scene scene = bf::make_scene(box);
  World world{scene};
  SimScanner scanner{scene.scanner, world};

  RangeImage scan(const Pose& X_WS, std::uint64_t seed) const {
    RangeImage image;
    scanner.scan(X_WS, seed, &image);
    return image;
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// The true outward normal of the box face nearest to p, and p's distance to the nearest edge
// (a line where two faces meet).
Eigen::Vector3d face_normal(const bf::Box& box, const Eigen::Vector3d& p, double* edge_distance) {
  const Eigen::Vector3d d = p - box.center_W;
  const Eigen::Vector3d gap = box.half_m - d.cwiseAbs();  // distance to each pair of faces
  int axis = 0;
  gap.minCoeff(&axis);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  n[axis] = d[axis] > 0 ? 1.0 : -1.0;
  // Distance to the nearest edge of that face: the smaller of the other two gaps.
  double e = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a)
    if (a != axis) e = std::min(e, gap[a]);
  *edge_distance = e;
  return n;
}

// Brute-force checks: no two points closer than spacing, at most one per spacing cell.
void expect_no_duplicates(const PointSet& model, double spacing_m) {
  KdTree tree;
  tree.build(model.size(), model.xyz().data());
  std::size_t close_pairs = 0;
  for (std::size_t i = 0; i < model.size(); ++i) {
    // Points within (just under) the spacing, the point itself included.
    const std::size_t n = tree.radius_search(model.xyz().col(static_cast<Eigen::Index>(i)).data(),
                                             static_cast<float>(spacing_m * 0.999), 0, nullptr, nullptr);
    close_pairs += n - 1;
  }
  EXPECT_EQ(close_pairs, 0u);
  std::set<std::tuple<long, long, long>> cells;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d p = model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>();
    cells.insert({static_cast<long>(std::floor(p.x() / spacing_m)), static_cast<long>(std::floor(p.y() / spacing_m)),
                  static_cast<long>(std::floor(p.z() / spacing_m))});
  }
  EXPECT_EQ(cells.size(), model.size());
}

// Whether the true box surface at p is seen from X_WS: inside the image, not occluded (the ray
// from the eye meets a surface at p), within the breakdown angle.
bool visible(const Fixture& f, const Pose& X_WS, const Eigen::Vector3d& p) {
  const Eigen::Vector3d p_S = X_WS.inverse() * p;
  if (p_S.z() <= 0) return false;
  const double half = f.scene.scanner.fov_rad / 2.0;
  const double alpha = std::atan2(p_S.x(), p_S.z()), beta = std::asin(p_S.y() / p_S.norm());
  if (std::abs(alpha) > half * 0.98 || std::abs(beta) > half * 0.98) return false;
  const Eigen::Vector3d eye = X_WS.translation();
  Hit hit;
  if (!f.world.cast(eye, p - eye, 10.0, &hit)) return false;
  if (std::abs(hit.distance_m - (p - eye).norm()) > 0.005) return false;
  return -hit.normal_W.dot((p - eye).normalized()) > std::cos(f.scene.scanner.breakdown_angle_rad);
}

TEST(IntegrateConfig, Validates) {
  std::string error;
  EXPECT_TRUE(IntegrateConfig{}.is_valid(&error));
  IntegrateConfig c;
  c.spacing_m = 0.0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("spacing_m"), std::string::npos);
  c = {};
  c.normal_window_px = 0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("normal_window_px"), std::string::npos);
  c = {};
  c.min_normal_neighbours = 2;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_NE(error.find("min_normal_neighbours"), std::string::npos);
  EXPECT_THROW(IntegrateStage(ScannerConfig{}, Aabb{}, c), std::invalid_argument);
}

TEST(Integrate, OneScanGivesTheBoxSurfaceWithItsNormals) {
  const Fixture& f = fixture();
  const Pose X_WS = bf::view(f.box.center_W, 0.7, 30.0, 40.0);
  const RangeImage image = f.scan(X_WS, 1);
  IntegrateStage stage(f.scene.scanner, f.scene.object_bbox);
  PointSet model(0, true, true);
  stage.integrate(image, X_WS, model);
  const IntegrateStats& stats = stage.last_stats();
  ASSERT_GT(model.size(), 5000u);
  EXPECT_EQ(stats.added, model.size());
  EXPECT_EQ(stats.inside_bbox, stats.added + stats.duplicates + stats.without_normal);
  EXPECT_LT(stats.without_normal, stats.inside_bbox / 50);
  std::vector<double> angles;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d p = model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>();
    ASSERT_TRUE(f.scene.object_bbox.contains(p));
    ASSERT_LT(bf::distance_to_box(f.box, p), kNoiseBoundM) << p.transpose();
    EXPECT_EQ(model.scan_count()[i], 1);
    double edge = 0;
    const Eigen::Vector3d n = face_normal(f.box, p, &edge);
    const Eigen::Vector3d m = model.normals().col(static_cast<Eigen::Index>(i)).cast<double>();
    ASSERT_NEAR(m.norm(), 1.0, 1e-4);
    if (edge > 0.015) angles.push_back(rad_to_deg(std::acos(std::clamp(m.dot(n), -1.0, 1.0))));
  }
  std::sort(angles.begin(), angles.end());
  ASSERT_GT(angles.size(), model.size() / 2);
  // 5 x 5 pixels of 1 mm noise at ~2 mm spacing: a few degrees typically, the outward normal
  // (measured: median 2.4, 99th percentile 6.7, max 10.7 degrees).
  EXPECT_LT(angles[angles.size() / 2], 4.0);
  EXPECT_LT(angles[angles.size() * 99 / 100], 10.0);
  EXPECT_LT(angles.back(), 20.0);
  expect_no_duplicates(model, 0.002);
}

TEST(Integrate, TheSameScanTwiceAddsNothingAndCountsEveryPointTwice) {
  const Fixture& f = fixture();
  const Pose X_WS = bf::view(f.box.center_W, 0.7, -40.0, 50.0);
  const RangeImage image = f.scan(X_WS, 2);
  IntegrateStage stage(f.scene.scanner, f.scene.object_bbox);
  PointSet model(0, true, true);
  stage.integrate(image, X_WS, model);
  const std::size_t n = model.size();
  stage.integrate(image, X_WS, model);
  EXPECT_EQ(model.size(), n);
  EXPECT_EQ(stage.last_stats().added, 0u);
  for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(model.scan_count()[i], 2) << i;
}

TEST(Integrate, TwoOverlappingScansHaveNoDuplicatesAndCountTheScansThatSawEachPoint) {
  const Fixture& f = fixture();
  const Pose A = bf::view(f.box.center_W, 0.7, 20.0, 40.0);
  const Pose B = bf::view(f.box.center_W, 0.7, 70.0, 45.0);
  IntegrateStage stage(f.scene.scanner, f.scene.object_bbox);
  PointSet model(0, true, true);
  stage.integrate(f.scan(A, 3), A, model);
  const std::size_t after_a = model.size();
  stage.integrate(f.scan(B, 4), B, model);
  expect_no_duplicates(model, 0.002);
  // Counts against the true visibility of each point from A and B (away from the visibility
  // boundaries, where the scans' discrete rays and the noise decide).
  std::size_t both = 0, both_counted_twice = 0, twice_but_not_both = 0, twice = 0;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d p = model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>();
    const std::uint16_t count = model.scan_count()[i];
    ASSERT_GE(count, 1);
    ASSERT_LE(count, 2);
    double edge = 0;
    face_normal(f.box, p, &edge);
    const bool robust = edge > 0.01;
    const bool seen_a = visible(f, A, p), seen_b = visible(f, B, p);
    if (i >= after_a) {
      // Added by B: B saw it, and nothing of A lay within the spacing.
      EXPECT_EQ(count, 1);
    }
    if (count == 2) {
      ++twice;
      if (robust && !(seen_a && seen_b)) ++twice_but_not_both;
    }
    if (robust && seen_a && seen_b && i < after_a) {
      ++both;
      both_counted_twice += count == 2 ? 1 : 0;
    }
  }
  ASSERT_GT(both, 2000u);
  // Points of A where B also saw the surface: B's points (about as dense) fall within 2 mm of
  // nearly all of them.
  EXPECT_GT(static_cast<double>(both_counted_twice), 0.9 * static_cast<double>(both));
  // A point counted twice was seen by both.
  EXPECT_LT(twice_but_not_both, twice / 200 + 1);
}

TEST(Integrate, DeterministicAtAnyThreadCount) {
  const Fixture& f = fixture();
  const Pose A = bf::view(f.box.center_W, 0.7, 200.0, 35.0);
  const Pose B = bf::view(f.box.center_W, 0.7, 250.0, 60.0);
  const RangeImage a = f.scan(A, 5), b = f.scan(B, 6);
  PointSet one(0, true, true), two(0, true, true);
  IntegrateStage serial(f.scene.scanner, f.scene.object_bbox, {}, Parallelism{1});
  IntegrateStage parallel(f.scene.scanner, f.scene.object_bbox, {}, Parallelism{2});
  for (const auto& [image, pose] : {std::pair{&a, &A}, std::pair{&b, &B}}) {
    serial.integrate(*image, *pose, one);
    parallel.integrate(*image, *pose, two);
  }
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(one.xyz(), two.xyz());
  EXPECT_EQ(one.normals(), two.normals());
  EXPECT_EQ(one.scan_count(), two.scan_count());
}

TEST(Integrate, RunUsesTheRegisteredPoseAndReindexesAForeignModel) {
  const Fixture& f = fixture();
  const Pose X_true = bf::view(f.box.center_W, 0.7, 120.0, 40.0);
  BufferStore buffers;
  Scan& scan = buffers.emplace(buffer::kScan);
  scan.index = 0;
  scan.image = f.scan(X_true, 7);
  // The reported pose is 5 cm off; the registration holds the true one.
  scan.X_WS = X_true;
  scan.X_WS.translation() += Eigen::Vector3d(0.05, 0.0, 0.0);
  buffers.emplace(buffer::kRegistration).X_WS = X_true;
  buffers.emplace(buffer::kModel, 0, true, true);
  IntegrateStage stage(f.scene.scanner, f.scene.object_bbox);
  EXPECT_EQ(stage.name(), "integrate");
  EXPECT_EQ(stage.reads(), buffer_names(buffer::kScan, buffer::kRegistration, buffer::kModel));
  EXPECT_EQ(stage.writes(), buffer_names(buffer::kModel));
  stage.run(buffers);
  const PointSet& model = buffers.get(buffer::kModel);
  ASSERT_GT(model.size(), 3000u);
  for (std::size_t i = 0; i < model.size(); ++i)
    ASSERT_LT(bf::distance_to_box(f.box, model.xyz().col(static_cast<Eigen::Index>(i)).cast<double>()), kNoiseBoundM);
  // A model the stage did not make (here: a copy with one point dropped) is re-indexed, so the
  // same scan again adds at most the dropped point back.
  PointSet other = model;
  other.resize(model.size() - 1);
  stage.integrate(scan.image, X_true, other);
  EXPECT_LE(stage.last_stats().added, 1u);
  expect_no_duplicates(other, 0.002);
  // Without a registration buffer, scan.X_WS is used.
  IntegrateStageBuffers names;
  names.registration = {};
  IntegrateStage reported(f.scene.scanner, f.scene.object_bbox, {}, {}, names);
  EXPECT_EQ(reported.reads(), buffer_names(buffer::kScan, buffer::kModel));
}

TEST(Integrate, RejectsAnImageOfTheWrongSize) {
  const Fixture& f = fixture();
  IntegrateStage stage(f.scene.scanner, f.scene.object_bbox);
  PointSet model;
  try {
    stage.integrate(RangeImage(10, 10), Pose::Identity(), model);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("10 x 10"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace insitu
