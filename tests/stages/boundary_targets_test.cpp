// Boundary targets (TargetStage step 6): the angle criterion against PCL's BoundaryEstimation
// on the same cloud and normals, and the targets on a simulated sphere against its geometry.
//
// The sphere (radius 8 cm, floating, the default 70 degree breakdown angle): a scan sees a cap
// up to where its rays meet the surface at 70 degrees and no return beyond, so the model ends
// there without a range jump. Its boundary targets must lie on the sphere's continuation past
// that ring (within the sagitta of the 1 cm offset and the noise), with the sphere's normal up
// to the 1 cm of arc between the seen point and the target, facing away from the scanner's view
// more than the seen cap does.

#include "stages/targets.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <pcl/features/boundary.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include "pipeline/sim/sim_scanner.h"
#include "pipeline/sim/world.h"
#include "stages/integrate.h"
#include "tests/support/box_on_floor.h"

namespace insitu {
namespace {

namespace bf = box_on_floor;

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return rad_to_deg(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

TEST(SurfaceBoundaryPeer, AgreesWithPclBoundaryEstimation) {
  // A wavy sheet with a hole, thinned at random, with its analytic normals.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  std::vector<float> xyz, nxyz;
  for (double x = -0.08; x <= 0.08; x += 0.002)
    for (double y = -0.08; y <= 0.08; y += 0.002) {
      if (u01(rng) < 0.25 || std::hypot(x + 0.02, y - 0.01) < 0.02) continue;
      const double z = 0.015 * std::sin(25.0 * x) + 0.0005 * u01(rng);
      const Eigen::Vector3f n =
          Eigen::Vector3d(-0.375 * std::cos(25.0 * x), 0.0, 1.0).normalized().cast<float>();
      const Eigen::Vector3f p = Eigen::Vector3d(0.7 + x, -0.1 + y, 0.2 + z).cast<float>();
      cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
      normals->push_back(pcl::Normal(n.x(), n.y(), n.z()));
      xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
      nxyz.insert(nxyz.end(), {n.x(), n.y(), n.z()});
    }
  BoundaryRule rule;
  rule.min_neighbours = 2;  // PCL judges a point with itself and two others
  pcl::BoundaryEstimation<pcl::PointXYZ, pcl::Normal, pcl::Boundary> peer;
  peer.setInputCloud(cloud);
  peer.setInputNormals(normals);
  peer.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(
      new pcl::search::KdTree<pcl::PointXYZ>));
  peer.setRadiusSearch(rule.radius_m);
  peer.setAngleThreshold(rule.max_gap_rad);
  pcl::PointCloud<pcl::Boundary> flags;
  peer.compute(flags);

  const std::size_t n = cloud->size();
  KdTree tree;
  tree.build(n, xyz.data());
  std::vector<float> gap(n), outward(3 * n);
  surface_boundary(tree, n, xyz.data(), nxyz.data(), rule, Parallelism{2}, gap.data(),
                   outward.data());
  std::size_t boundary = 0, compared = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // A gap within float rounding of the threshold may go either way.
    if (std::abs(gap[i] - rule.max_gap_rad) < 1e-4f) continue;
    ++compared;
    const bool ours = gap[i] > rule.max_gap_rad;
    ASSERT_EQ(ours, flags[i].boundary_point != 0) << i << " gap " << gap[i];
    boundary += ours ? 1 : 0;
  }
  EXPECT_GT(compared, n - 5);
  EXPECT_GT(boundary, 300u);
}

struct SphereRig {
  Eigen::Vector3d center{0.8, 0.0, 0.3};
  double radius = 0.08;
  Scene scene = bf::make_scene();
  std::unique_ptr<World> world;
  std::unique_ptr<SimScanner> scanner;

  SphereRig() {
    scene.objects[0].kind = Shape::Kind::kSphere;
    scene.objects[0].radius_m = radius;
    scene.objects[0].X_WO = Pose::Identity();
    scene.objects[0].X_WO.translation() = center;
    scene.object_bbox.min = center - Eigen::Vector3d::Constant(radius + 0.02);
    scene.object_bbox.max = center + Eigen::Vector3d::Constant(radius + 0.02);
    world = std::make_unique<World>(scene);
    scanner = std::make_unique<SimScanner>(scene.scanner, *world);
  }
  RangeImage scan(const Pose& X_WS, std::uint64_t seed) const {
    RangeImage image;
    scanner->scan(X_WS, seed, &image);
    return image;
  }
};

// The targets after scanning the sphere from each of `views` (azimuth, elevation, degrees).
struct SphereCampaign {
  SphereRig rig;
  PointSet model{0, true, true};
  IntegrateStage integrate{rig.scene.scanner, rig.scene.object_bbox};
  TargetStage targets;
  int index = 0;

  explicit SphereCampaign(TargetConfig config = {})
      : targets(rig.scene.scanner, rig.scene.object_bbox, config) {}
  Pose scan(double az, double el) {
    const Pose X_WS = bf::view(rig.center, 0.6, az, el);
    const RangeImage image = rig.scan(X_WS, 300 + static_cast<std::uint64_t>(index));
    integrate.integrate(image, X_WS, model);
    targets.update(image, X_WS, index++, model);
    return X_WS;
  }
};

TEST(BoundaryTargets, ContinueTheSphereBeyondTheBreakdownRingWithItsNormal) {
  SphereCampaign c;
  const Pose X_WS = c.scan(0, 30);
  const Eigen::Vector3d eye = X_WS.translation();
  const TargetSet& t = c.targets.targets();
  const TargetConfig& config = c.targets.config();
  const double breakdown_deg = rad_to_deg(c.rig.scene.scanner.breakdown_angle_rad);
  std::size_t boundary = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t.kind()[i] != TargetKind::kBoundary) continue;
    ++boundary;
    const Eigen::Vector3d p = t.position_W().col(static_cast<Eigen::Index>(i)).cast<double>();
    const Eigen::Vector3d n = t.normal_W().col(static_cast<Eigen::Index>(i)).cast<double>();
    const Eigen::Vector3d radial = (p - c.rig.center).normalized();
    // On the continuation: the sagitta of the offset (0.6 mm) and 3 mm of noise.
    ASSERT_NEAR((p - c.rig.center).norm(), c.rig.radius, 0.0036) << p.transpose();
    // The seen point's normal, 1 cm of arc back (7 degrees), and the error of the model's
    // normals there (5 x 5 pixel windows at the grazing rim: measured up to about 8 degrees).
    const double arc_deg = rad_to_deg(config.boundary_offset_m / c.rig.radius);
    ASSERT_LT(angle_deg(n, radial), arc_deg + 10.0) << p.transpose();
    // Where the scan could not see: near or past the breakdown angle.
    const Eigen::Vector3d surface = c.rig.center + c.rig.radius * radial;
    ASSERT_GT(angle_deg(radial, eye - surface), breakdown_deg - 12.0) << p.transpose();
    EXPECT_EQ(t.pca_normal()[i], 1);
    EXPECT_EQ(t.scan_index()[i], 0);
  }
  EXPECT_GT(boundary, 40u);
  const TargetStats& s = c.targets.last_stats();
  EXPECT_EQ(s.boundary_added, boundary);
  EXPECT_GE(s.boundary_samples, s.boundary_seen + s.boundary_added);
  EXPECT_GE(s.boundary_points, s.boundary_samples);
}

TEST(BoundaryTargets, ViewsAllAroundRetireThemButWhereNoneSaw) {
  SphereCampaign c;
  std::size_t peak = 0;
  for (const auto& [az, el] : std::vector<std::pair<double, double>>{
           {0, 30}, {90, 30}, {180, 30}, {270, 30}, {45, -20}, {225, -20}, {0, 85}, {135, -20},
           {315, -20}}) {
    c.scan(az, el);
    peak = std::max(peak, c.targets.targets().count(TargetKind::kBoundary));
  }
  EXPECT_GT(peak, 40u);
  // What is left is at the bottom pole, which the low views see at the breakdown angle (70
  // degrees from 20 below the equator) and no view at less.
  const TargetSet& t = c.targets.targets();
  const Eigen::Vector3d pole = c.rig.center - c.rig.radius * Eigen::Vector3d::UnitZ();
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t.kind()[i] != TargetKind::kBoundary) continue;
    EXPECT_LT((t.position_W().col(static_cast<Eigen::Index>(i)).cast<double>() - pole).norm(),
              0.02);
  }
  EXPECT_LE(t.count(TargetKind::kBoundary), peak / 10);
}

TEST(BoundaryTargets, OffLeavesAlgorithmOnesTargetsAsTheyAre) {
  TargetConfig paper;
  paper.boundary_targets = false;
  SphereCampaign with, without(paper);
  with.scan(0, 30);
  without.scan(0, 30);
  const TargetSet &a = with.targets.targets(), &b = without.targets.targets();
  EXPECT_EQ(b.count(TargetKind::kBoundary), 0u);
  ASSERT_GT(a.count(TargetKind::kBoundary), 0u);
  // One scan: Algorithm 1's targets are merged first, so they are the same, in the same order.
  ASSERT_EQ(a.size() - a.count(TargetKind::kBoundary), b.size());
  for (std::size_t i = 0; i < b.size(); ++i) {
    ASSERT_EQ(a.kind()[i], b.kind()[i]);
    ASSERT_EQ(a.position_W().col(static_cast<Eigen::Index>(i)),
              b.position_W().col(static_cast<Eigen::Index>(i)));
  }
  EXPECT_EQ(without.targets.last_stats().boundary_tested, 0u);
}

}  // namespace
}  // namespace insitu
