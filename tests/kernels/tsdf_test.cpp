// The fused field and its surface against analytic cases: a sphere seen from all round (every
// vertex on it, the normals radial, the surface closed, noise averaged below one scan's), a plane
// seen at a slant (the stored value is the distance normal to the plane, not along the ray), and
// the same scans giving the same surface at any thread count.

#include "kernels/tsdf.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "tests/support/analytic_scans.h"

namespace insitu {
namespace {

constexpr double kFov = 0.7;  // radians
constexpr int kSize = 128;

// A scanner at `eye` whose axis (+z) looks at `at` (rows down, or along +x looking straight
// up or down).
Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& at) {
  const bool vertical = std::abs((at - eye).normalized().z()) > 0.9;
  const Eigen::Vector3d down =
      vertical ? Eigen::Vector3d::UnitX() : Eigen::Vector3d(-Eigen::Vector3d::UnitZ());
  return analytic::look_at(eye, at, down);
}

// The range image of a sphere: each pixel's ray against it exactly, plus Gaussian noise.
RangeImage render_sphere(const PixelRayTable& rays, const Pose& X_WS, const Eigen::Vector3d& c,
                         double radius, double noise_m, std::mt19937_64* rng) {
  RangeImage image(rays.width(), rays.height());
  std::normal_distribution<double> noise(0.0, noise_m);
  const Eigen::Vector3d o = X_WS.translation();
  for (int row = 0; row < rays.height(); ++row) {
    for (int col = 0; col < rays.width(); ++col) {
      const Eigen::Vector3d d = X_WS.linear() * rays.ray_S(row, col).cast<double>();
      const double b = d.dot(o - c), disc = b * b - ((o - c).squaredNorm() - radius * radius);
      if (disc < 0) continue;
      const double t = -b - std::sqrt(disc);
      image.at(row, col) = static_cast<float>(t + (noise_m > 0 ? noise(*rng) : 0.0));
    }
  }
  return image;
}

// Eye points at distance `dist` from c in the 6 axis and 8 diagonal directions.
std::vector<Eigen::Vector3d> eyes_around(const Eigen::Vector3d& c, double dist) {
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < 3; ++k)
    for (double s : {-1.0, 1.0}) out.push_back(c + s * dist * Eigen::Vector3d::Unit(k));
  for (double x : {-1.0, 1.0})
    for (double y : {-1.0, 1.0})
      for (double z : {-1.0, 1.0}) out.push_back(c + dist * Eigen::Vector3d(x, y, z).normalized());
  return out;
}

struct SphereCase {
  Eigen::Vector3d c{0.31, -0.12, 0.47};
  double radius = 0.05;
  Aabb box{Eigen::Vector3d(0.2, -0.23, 0.36), Eigen::Vector3d(0.42, -0.01, 0.58)};
};

FusedSurface fused_sphere(const SphereCase& s, double noise_m, int views_per_eye, Parallelism par,
                          TsdfConfig config = {}) {
  TsdfVolume volume(s.box, config);
  const PixelRayTable rays(kSize, kSize, kFov);
  std::mt19937_64 rng(7);
  for (const Eigen::Vector3d& eye : eyes_around(s.c, 0.3))
    for (int k = 0; k < views_per_eye; ++k) {
      const Pose X_WS = look_at(eye, s.c);
      volume.fuse(render_sphere(rays, X_WS, s.c, s.radius, noise_m, &rng), rays, X_WS, par);
    }
  return volume.extract(par);
}

std::vector<double> distances_to_sphere(const FusedSurface& f, const SphereCase& s) {
  std::vector<double> out;
  for (Eigen::Index i = 0; i < f.mesh.vertices.cols(); ++i)
    out.push_back(std::abs((f.mesh.vertices.col(i).cast<double>() - s.c).norm() - s.radius));
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Tsdf, NoiseFreeSphereIsClosedOnTheSphereWithRadialNormals) {
  const SphereCase s;
  const FusedSurface f = fused_sphere(s, 0.0, 1, {});
  ASSERT_GT(f.mesh.num_triangles(), 1000);
  const std::vector<double> d = distances_to_sphere(f, s);
  // Linear interpolation of a distance field that curves: within a tenth of a voxel.
  EXPECT_LT(d.back(), 0.1 * TsdfConfig{}.voxel_m);
  for (Eigen::Index i = 0; i < f.normals.cols(); ++i) {
    const Eigen::Vector3d radial = (f.mesh.vertices.col(i).cast<double>() - s.c).normalized();
    EXPECT_GT(f.normals.col(i).cast<double>().dot(radial), 0.95) << "vertex " << i;
  }
  // Closed: every edge in exactly two triangles, once each way (consistent orientation).
  std::map<std::pair<int, int>, int> directed;
  for (Eigen::Index t = 0; t < f.mesh.triangles.cols(); ++t)
    for (int k = 0; k < 3; ++k)
      ++directed[{f.mesh.triangles(k, t), f.mesh.triangles((k + 1) % 3, t)}];
  int open = 0;
  for (const auto& [edge, n] : directed) {
    EXPECT_EQ(n, 1);
    open += directed.count({edge.second, edge.first}) ? 0 : 1;
  }
  EXPECT_EQ(open, 0);
  // Euler characteristic of a sphere.
  const long edges = static_cast<long>(directed.size()) / 2;
  EXPECT_EQ(f.mesh.num_vertices() - edges + f.mesh.num_triangles(), 2);
}

TEST(Tsdf, FusingManyNoisyScansBeatsOneScansNoise) {
  const SphereCase s;
  const double noise_m = 0.001;
  const std::vector<double> d = distances_to_sphere(fused_sphere(s, noise_m, 4, {}), s);
  ASSERT_FALSE(d.empty());
  // One scan's returns are off by |N(0, 1 mm)|: a 95th percentile of 1.96 mm. 56 scans, each
  // part seen by several: well below one.
  const double p95 = d[static_cast<std::size_t>(0.95 * static_cast<double>(d.size() - 1))];
  EXPECT_LT(p95, 0.5 * noise_m);
}

TEST(Tsdf, StoresTheDistanceNormalToASlantedPlane) {
  // The plane z = 0.5 seen from 40 degrees off its normal.
  const Aabb box{Eigen::Vector3d(-0.05, -0.05, 0.45), Eigen::Vector3d(0.05, 0.05, 0.55)};
  const TsdfConfig config;
  TsdfVolume volume(box, config);
  const PixelRayTable rays(kSize, kSize, kFov);
  const double slant = 40.0 * M_PI / 180.0;
  const Eigen::Vector3d at(0, 0, 0.5);
  const Eigen::Vector3d eye = at + 0.4 * Eigen::Vector3d(std::sin(slant), 0, std::cos(slant));
  const Pose X_WS = look_at(eye, at);
  RangeImage image(kSize, kSize);
  for (int row = 0; row < kSize; ++row)
    for (int col = 0; col < kSize; ++col) {
      const Eigen::Vector3d d = X_WS.linear() * rays.ray_S(row, col).cast<double>();
      if (d.z() < 0) image.at(row, col) = static_cast<float>((0.5 - eye.z()) / d.z());
    }
  volume.fuse(image, rays, X_WS);
  int checked = 0;
  for (int z = 0; z < volume.dims().z(); ++z) {
    const Eigen::Vector3i v(volume.dims().x() / 2, volume.dims().y() / 2, z);
    float value = 0, weight = 0;
    if (!volume.voxel(v, &value, &weight)) continue;
    const double above = volume.center_W(v).z() - 0.5;  // normal distance, free side positive
    if (std::abs(above) > 0.5 * config.truncation_m) continue;
    EXPECT_NEAR(value * config.truncation_m, above, 0.05 * config.voxel_m) << "z " << z;
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST(Tsdf, SameSurfaceAtAnyThreadCount) {
  const SphereCase s;
  const FusedSurface one = fused_sphere(s, 0.001, 1, {.threads = 1});
  for (int threads : {2, 3}) {
    const FusedSurface many = fused_sphere(s, 0.001, 1, {.threads = threads});
    ASSERT_EQ(many.mesh.num_vertices(), one.mesh.num_vertices()) << threads;
    EXPECT_TRUE(many.mesh.vertices == one.mesh.vertices) << threads;
    EXPECT_TRUE(many.mesh.triangles == one.mesh.triangles) << threads;
    EXPECT_TRUE(many.normals == one.normals) << threads;
  }
}

TEST(Tsdf, RefusesBadConfigNamingTheField) {
  std::string error;
  EXPECT_FALSE((TsdfConfig{.voxel_m = 0}).is_valid(&error));
  EXPECT_NE(error.find("tsdf.voxel_m"), std::string::npos);
  EXPECT_FALSE((TsdfConfig{.truncation_m = 0.001}).is_valid(&error));
  EXPECT_NE(error.find("tsdf.truncation_m"), std::string::npos);
  EXPECT_FALSE((TsdfConfig{.min_weight = -1}).is_valid(&error));
  EXPECT_NE(error.find("tsdf.min_weight"), std::string::npos);
  EXPECT_THROW(TsdfVolume(Aabb{}, TsdfConfig{}), std::invalid_argument);
}

}  // namespace
}  // namespace insitu
