// surface_boundary() against analytic surfaces (a disc's rim, an annulus's hole, a closed sphere)
// and against its brute-force reference. PCL's BoundaryEstimation is the peer in
// tests/stages/boundary_targets_test.cpp (kernel tests link no PCL).

#include "kernels/surface_boundary.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace insitu {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Cloud {
  std::vector<float> xyz, normals;
  std::size_t size() const { return xyz.size() / 3; }
  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    for (int a = 0; a < 3; ++a) {
      xyz.push_back(static_cast<float>(p[a]));
      normals.push_back(static_cast<float>(n[a]));
    }
  }
};

// A tilted plane's jittered 2 mm grid between radii r_in and r_out about c.
Cloud annulus(const Eigen::Vector3d& c, const Eigen::Vector3d& normal, double r_in, double r_out,
              std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.0005, 0.0005);
  const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
  Cloud cloud;
  const double step = 0.002;
  for (double x = -r_out; x <= r_out; x += step)
    for (double y = -r_out; y <= r_out; y += step) {
      const double u = x + jitter(rng), v = y + jitter(rng);
      const double r = std::hypot(u, v);
      if (r < r_in || r > r_out) continue;
      cloud.add(c + u * e1 + v * e2, normal);
    }
  return cloud;
}

struct Result {
  std::vector<float> gap, outward;
};

Result run(const Cloud& cloud, const BoundaryRule& rule, Parallelism parallelism = {}) {
  KdTree tree;
  tree.build(cloud.size(), cloud.xyz.data());
  Result r;
  r.gap.resize(cloud.size());
  r.outward.resize(3 * cloud.size());
  surface_boundary(tree, cloud.size(), cloud.xyz.data(), cloud.normals.data(), rule, parallelism,
                   r.gap.data(), r.outward.data());
  return r;
}

Eigen::Vector3d col(const std::vector<float>& v, std::size_t i) {
  return Eigen::Vector3d(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
}

TEST(SurfaceBoundary, TheRimOfADiscAndTheEdgeOfItsHole) {
  // In the continuum, a point at distance d inside a straight edge has an empty sector of
  // 2 acos(d / radius): boundary iff d < radius cos(max_gap / 2) (1.06 cm). Sampled, a neighbour
  // between a point and the edge can split that sector, so the test asks what the targets need:
  // no interior point is a boundary point; most within 3 mm of an edge are, along all of it;
  // and their outward directions point across it. (Rim and hole are curved, radius 10 and 4 cm
  // against the 1.5 cm neighbourhood; the 2 mm grid is jittered: 2 mm of slack.)
  const Eigen::Vector3d c(0.6, -0.2, 0.4);
  const Eigen::Vector3d normal = Eigen::Vector3d(0.2, -0.4, 0.9).normalized();
  const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
  const double r_in = 0.04, r_out = 0.10;
  const Cloud cloud = annulus(c, normal, r_in, r_out, 3);
  const BoundaryRule rule;
  const Result r = run(cloud, rule);
  const double band = rule.radius_m * std::cos(rule.max_gap_rad / 2.0);
  std::size_t near_edge = 0, flagged_near_edge = 0, pointing_across = 0, inside = 0;
  // Arcs of ~1 cm along each edge that hold a boundary point within 3 mm of it.
  const int rim_arcs = static_cast<int>(2 * kPi * r_out / 0.01);
  const int hole_arcs = static_cast<int>(2 * kPi * r_in / 0.01);
  std::vector<int> rim_hit(rim_arcs, 0), hole_hit(hole_arcs, 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d d = col(cloud.xyz, i) - c;
    const double radial = std::hypot(d.dot(e1), d.dot(e2));
    const double phi = std::atan2(d.dot(e2), d.dot(e1)) + kPi;
    const double to_rim = r_out - radial, to_hole = radial - r_in;
    const bool boundary = r.gap[i] > rule.max_gap_rad;
    if (to_rim > band + 0.002 && to_hole > band + 0.002) {
      ASSERT_FALSE(boundary) << "rim " << to_rim << " hole " << to_hole << " gap " << r.gap[i];
      ++inside;
      continue;
    }
    if (std::min(to_rim, to_hole) > 0.003) continue;
    ++near_edge;
    if (!boundary) continue;
    ++flagged_near_edge;
    const bool rim = to_rim < to_hole;
    if (rim)
      rim_hit[std::min(rim_arcs - 1, static_cast<int>(phi / (2 * kPi) * rim_arcs))] = 1;
    else
      hole_hit[std::min(hole_arcs - 1, static_cast<int>(phi / (2 * kPi) * hole_arcs))] = 1;
    // Tangent, and away from the surface: radially out at the rim, in at the hole.
    const Eigen::Vector3d out = col(r.outward, i);
    ASSERT_NEAR(out.norm(), 1.0, 1e-5);
    ASSERT_LT(std::abs(out.dot(normal)), 1e-5);
    const Eigen::Vector3d radial_dir = (d - d.dot(normal) * normal).normalized();
    pointing_across += (rim ? 1.0 : -1.0) * out.dot(radial_dir) > std::cos(kPi / 9) ? 1 : 0;
  }
  EXPECT_GT(inside, 2000u);
  EXPECT_GT(near_edge, 300u);
  // (Three quarters measured with this grid and jitter.)
  EXPECT_GE(flagged_near_edge, near_edge * 2 / 3);
  EXPECT_GE(pointing_across, flagged_near_edge * 95 / 100) << "within 20 degrees";
  EXPECT_EQ(std::count(rim_hit.begin(), rim_hit.end(), 1), rim_arcs);
  EXPECT_EQ(std::count(hole_hit.begin(), hole_hit.end(), 1), hole_arcs);
}

TEST(SurfaceBoundary, AClosedSphereHasNone) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d c(0.3, 0.2, 0.5);
  Cloud cloud;
  for (int i = 0; i < 30000; ++i) {
    const Eigen::Vector3d n = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    cloud.add(c + 0.1 * n, n);
  }
  const Result r = run(cloud, BoundaryRule{});
  for (std::size_t i = 0; i < cloud.size(); ++i) ASSERT_LE(r.gap[i], BoundaryRule{}.max_gap_rad);
}

TEST(SurfaceBoundary, TooFewNeighboursAreNotJudged) {
  Cloud cloud;
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  for (int i = 0; i < 5; ++i) cloud.add(Eigen::Vector3d(0.001 * i, 0.0, 0.0), n);
  BoundaryRule rule;
  rule.min_neighbours = 5;  // each point has 4 others
  const Result r = run(cloud, rule);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    EXPECT_EQ(r.gap[i], 0.0f);
    EXPECT_EQ(col(r.outward, i), Eigen::Vector3d::Zero());
  }
  rule.min_neighbours = 4;
  const Result judged = run(cloud, rule);
  // On a line every point leaves at least a half-plane empty.
  for (std::size_t i = 0; i < cloud.size(); ++i) EXPECT_GE(judged.gap[i], kPi - 1e-5);
}

TEST(SurfaceBoundary, EqualsTheReferenceAtAnyThreadCount) {
  // Noisy, curved, with holes: a wavy sheet with its normals, thinned at random.
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  Cloud cloud;
  for (double x = -0.1; x <= 0.1; x += 0.002)
    for (double y = -0.1; y <= 0.1; y += 0.002) {
      if (u01(rng) < 0.3 || std::hypot(x - 0.03, y + 0.02) < 0.025) continue;
      const double z = 0.02 * std::sin(20.0 * x) + 0.001 * u01(rng);
      const Eigen::Vector3d n = Eigen::Vector3d(-0.4 * std::cos(20.0 * x), 0.0, 1.0).normalized();
      cloud.add(Eigen::Vector3d(0.5 + x, y, 0.3 + z), n);
    }
  const BoundaryRule rule;
  const Result one = run(cloud, rule, Parallelism{1});
  const Result two = run(cloud, rule, Parallelism{2});
  EXPECT_EQ(one.gap, two.gap);
  EXPECT_EQ(one.outward, two.outward);
  std::vector<float> gap(cloud.size()), outward(3 * cloud.size());
  surface_boundary_reference(cloud.size(), cloud.xyz.data(), cloud.size(), cloud.xyz.data(),
                             cloud.normals.data(), rule, gap.data(), outward.data());
  std::size_t boundary = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    ASSERT_NEAR(one.gap[i], gap[i], 1e-4) << i;
    if (gap[i] > 0.0f) {
      ASSERT_GT(col(one.outward, i).dot(col(outward, i)), 1.0 - 1e-6) << i;
    }
    boundary += gap[i] > rule.max_gap_rad ? 1 : 0;
  }
  EXPECT_GT(boundary, 200u);
}

}  // namespace
}  // namespace insitu
