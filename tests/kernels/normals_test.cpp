#include "kernels/normals.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace insitu {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angle_deg(const float* a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d va(a[0], a[1], a[2]);
  return std::acos(std::clamp(va.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / kPi;
}

TEST(PcaNormals, PlaneGivesItsNormalTowardTheViewpoint) {
  // A tilted plane through c far from the origin (precision check), random points on it.
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  const Eigen::Vector3d c(2.0, -1.5, 0.8);
  const Eigen::Vector3d nrm = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const Eigen::Vector3d e1 = nrm.unitOrthogonal();
  const Eigen::Vector3d e2 = nrm.cross(e1);
  const std::size_t n = 5000;
  std::vector<float> xyz(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = c + u(rng) * e1 + u(rng) * e2;
    for (int a = 0; a < 3; ++a) xyz[3 * i + a] = static_cast<float>(p[a]);
  }
  KdTree tree;
  tree.build(n, xyz.data());
  for (double side : {1.0, -1.0}) {
    const Eigen::Vector3f viewpoint = (c + side * 1.0 * nrm).cast<float>();
    std::vector<float> normals(3 * n);
    std::vector<std::uint8_t> ok(n);
    pca_normals(tree, n, xyz.data(), 0.04f, 5, viewpoint, normals.data(), ok.data());
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(ok[i], 1);
      // Float coordinates near 2 m are exact to ~1e-7 m: the plane is flat to that.
      ASSERT_LT(angle_deg(&normals[3 * i], side * nrm), 0.01) << i;
    }
  }
}

TEST(PcaNormals, SphereGivesTheRadialNormal) {
  // Uniform points on a sphere of radius 0.2 m: the PCA normal of a spherical cap is radial
  // (the cap is symmetric about the radius); sampling makes it so up to a small angle.
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d c(0.5, 0.4, 0.3);
  const double r = 0.2;
  const std::size_t n = 40000;
  std::vector<float> xyz(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = c + r * Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    for (int a = 0; a < 3; ++a) xyz[3 * i + a] = static_cast<float>(p[a]);
  }
  KdTree tree;
  tree.build(n, xyz.data());
  // Viewpoint at the centre: normals point inward, toward it.
  std::vector<float> normals(3 * n);
  std::vector<std::uint8_t> ok(n);
  pca_normals(tree, n, xyz.data(), 0.04f, 5, c.cast<float>(), normals.data(), ok.data());
  double worst_deg = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(ok[i], 1);
    const Eigen::Vector3d p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    worst_deg = std::max(worst_deg, angle_deg(&normals[3 * i], c - p));
  }
  EXPECT_LT(worst_deg, 3.0);
}

TEST(PcaNormals, TooFewNeighboursIsFlagged) {
  // Two far-apart clusters: a dense patch and an isolated pair.
  std::vector<float> xyz;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) xyz.insert(xyz.end(), {0.005f * i, 0.005f * j, 0.0f});
  xyz.insert(xyz.end(), {5.0f, 5.0f, 5.0f, 5.001f, 5.0f, 5.0f});
  const std::size_t n = xyz.size() / 3;
  KdTree tree;
  tree.build(n, xyz.data());
  std::vector<float> normals(3 * n, 9.0f);
  std::vector<std::uint8_t> ok(n, 9);
  pca_normals(tree, n, xyz.data(), 0.02f, 5, Eigen::Vector3f(0, 0, 1), normals.data(), ok.data());
  for (std::size_t i = 0; i < 100; ++i) {
    ASSERT_EQ(ok[i], 1);
    EXPECT_NEAR(normals[3 * i + 2], 1.0f, 1e-6f);
  }
  for (std::size_t i = 100; i < n; ++i) {
    EXPECT_EQ(ok[i], 0);
    EXPECT_EQ(normals[3 * i], 0.0f);
    EXPECT_EQ(normals[3 * i + 1], 0.0f);
    EXPECT_EQ(normals[3 * i + 2], 0.0f);
  }
}

TEST(PcaNormals, MatchesTheBruteForceReference) {
  // A noisy wavy surface; queries are off-cloud points too.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  std::normal_distribution<float> noise(0.0f, 0.001f);
  const std::size_t m = 6000;
  std::vector<float> cloud(3 * m);
  for (std::size_t i = 0; i < m; ++i) {
    const float x = u(rng), y = u(rng);
    cloud[3 * i] = x;
    cloud[3 * i + 1] = y;
    cloud[3 * i + 2] = 0.05f * std::sin(6.0f * x) * std::cos(4.0f * y) + noise(rng);
  }
  std::vector<float> queries(cloud.begin(), cloud.begin() + 3 * 500);
  for (int i = 0; i < 100; ++i) queries.insert(queries.end(), {u(rng), u(rng), 0.01f});
  const std::size_t n = queries.size() / 3;
  KdTree tree;
  tree.build(m, cloud.data());
  const Eigen::Vector3f viewpoint(0.1f, 0.2f, 1.5f);
  std::vector<float> fast(3 * n), slow(3 * n);
  std::vector<std::uint8_t> fast_ok(n), slow_ok(n);
  pca_normals(tree, n, queries.data(), 0.03f, 8, viewpoint, fast.data(), fast_ok.data());
  pca_normals_reference(m, cloud.data(), n, queries.data(), 0.03f, 8, viewpoint, slow.data(),
                        slow_ok.data());
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(fast_ok[i], slow_ok[i]) << i;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(fast[3 * i + a], slow[3 * i + a], 1e-5f) << i;
  }
}

}  // namespace
}  // namespace insitu
