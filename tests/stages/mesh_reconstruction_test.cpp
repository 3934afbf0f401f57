#include "stages/mesh_reconstruction.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/sim/surface_sampler.h"
#include "pipeline/sim/world.h"
#include "schemas/pose.h"
#include "schemas/scene.h"
#include "stages/buffer_keys.h"
#include "tests/support/heap_churn.h"

namespace insitu {
namespace {

constexpr double kSphereRadiusM = 0.1;
constexpr double kMaxAreaError = 0.03;  // 3 % of the analytic area
constexpr double kMaxSmoothingBiasM = 2.5e-4;  // 0.25 mm

// Independent mesh measures (brute force over the triangles).
double mesh_area_m2(const TriangleMesh& m) {
  double area = 0.0;
  for (int t = 0; t < m.num_triangles(); ++t) {
    const Eigen::Vector3d a = m.vertices.col(m.triangles(0, t)).cast<double>();
    const Eigen::Vector3d b = m.vertices.col(m.triangles(1, t)).cast<double>();
    const Eigen::Vector3d c = m.vertices.col(m.triangles(2, t)).cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

// Signed volume by the divergence theorem: the enclosed volume for a closed outward mesh.
double signed_volume_m3(const TriangleMesh& m) {
  double v = 0.0;
  for (int t = 0; t < m.num_triangles(); ++t) {
    const Eigen::Vector3d a = m.vertices.col(m.triangles(0, t)).cast<double>();
    const Eigen::Vector3d b = m.vertices.col(m.triangles(1, t)).cast<double>();
    const Eigen::Vector3d c = m.vertices.col(m.triangles(2, t)).cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

// Undirected edges used by exactly one triangle.
int count_boundary_edges(const TriangleMesh& m) {
  std::map<std::pair<int, int>, int> uses;
  for (int t = 0; t < m.num_triangles(); ++t)
    for (int e = 0; e < 3; ++e) {
      const int a = m.triangles(e, t), b = m.triangles((e + 1) % 3, t);
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  return static_cast<int>(std::count_if(uses.begin(), uses.end(), [](const auto& u) { return u.second == 1; }));
}

// Fraction of triangles whose normal (v1 - v0) x (v2 - v0) points away from `center`.
double fraction_facing_away(const TriangleMesh& m, const Eigen::Vector3d& center) {
  int away = 0;
  for (int t = 0; t < m.num_triangles(); ++t) {
    const Eigen::Vector3d a = m.vertices.col(m.triangles(0, t)).cast<double>();
    const Eigen::Vector3d b = m.vertices.col(m.triangles(1, t)).cast<double>();
    const Eigen::Vector3d c = m.vertices.col(m.triangles(2, t)).cast<double>();
    if ((b - a).cross(c - a).dot((a + b + c) / 3.0 - center) > 0.0) ++away;
  }
  return static_cast<double>(away) / m.num_triangles();
}

// n points uniform on the sphere (normalised Gaussians), with outward normals if asked;
// only those with z >= min_z (a cap) are kept.
PointSet sphere_points(int n, double radius_m, bool normals, std::uint64_t seed, double min_z = -1.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss;
  PointSet points(0, normals);
  std::vector<Eigen::Vector3d> dirs;
  while (static_cast<int>(dirs.size()) < n) {
    const Eigen::Vector3d d = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    if (d.z() >= min_z) dirs.push_back(d);
  }
  points.resize(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    points.mutable_xyz().col(static_cast<Eigen::Index>(i)) = (radius_m * dirs[i]).cast<float>();
    if (normals) points.mutable_normals().col(static_cast<Eigen::Index>(i)) = dirs[i].cast<float>();
  }
  return points;
}

// n points uniform by area on the surface of an axis-aligned box of `size` centred on the
// origin, with outward normals.
PointSet box_points(int n, const Eigen::Vector3d& size, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  const double areas[3] = {size.y() * size.z(), size.x() * size.z(), size.x() * size.y()};
  std::discrete_distribution<int> axis({areas[0], areas[1], areas[2]});
  std::bernoulli_distribution side;
  PointSet points(static_cast<std::size_t>(n), true);
  for (int i = 0; i < n; ++i) {
    const int a = axis(rng);
    Eigen::Vector3d p(unit(rng) * size.x(), unit(rng) * size.y(), unit(rng) * size.z());
    const double s = side(rng) ? 1.0 : -1.0;
    p[a] = 0.5 * s * size[a];
    Eigen::Vector3d n_out = Eigen::Vector3d::Zero();
    n_out[a] = s;
    points.mutable_xyz().col(i) = p.cast<float>();
    points.mutable_normals().col(i) = n_out.cast<float>();
  }
  return points;
}

TEST(MeshReconstruction, SphereIsClosedOnTheSurfaceWithTheRightAreaAndOutward) {
  const PointSet points = sphere_points(30000, kSphereRadiusM, /*normals=*/true, 1);
  const MeshResult r = reconstruct_mesh(points);
  ASSERT_EQ(r.status, MeshStatus::kOk) << to_string(r.status);
  const TriangleMesh& m = r.mesh;
  ASSERT_GT(m.num_triangles(), 1000);
  // Vertices are input points projected onto local planes: below the sphere by about
  // r^2 / (4 R) = 0.16 mm for the 8 mm smoothing radius.
  for (int v = 0; v < m.num_vertices(); ++v)
    EXPECT_NEAR(m.vertices.col(v).cast<double>().norm(), kSphereRadiusM, kMaxSmoothingBiasM) << v;
  const double area = 4.0 * kPi * kSphereRadiusM * kSphereRadiusM;
  EXPECT_NEAR(mesh_area_m2(m), area, kMaxAreaError * area);
  const double volume = 4.0 / 3.0 * kPi * std::pow(kSphereRadiusM, 3);
  EXPECT_NEAR(signed_volume_m3(m), volume, kMaxAreaError * volume);  // closed and outward
  const int boundary = count_boundary_edges(m);
  EXPECT_EQ(boundary, r.boundary_edges);
  EXPECT_LE(boundary, m.num_triangles() / 200) << "nearly closed";
  EXPECT_EQ(fraction_facing_away(m, Eigen::Vector3d::Zero()), 1.0);
  EXPECT_EQ(r.components, 1);
  // Thinned to the default spacing: about 0.7 A / s^2 points.
  EXPECT_LT(r.used_points, points.size());
  EXPECT_DOUBLE_EQ(r.spacing_m, MeshConfig{}.spacing_m);
}

TEST(MeshReconstruction, SmoothingRemovesMostOfTheNoise) {
  // 1 mm Gaussian noise along the normal, as in an integrated model; 90k points (about 0.7 per
  // square millimetre, so ~140 within the 8 mm smoothing radius).
  constexpr double kNoiseM = 0.001;
  PointSet points = sphere_points(90000, kSphereRadiusM, true, 10);
  std::mt19937_64 rng(11);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(kNoiseM));
  for (Eigen::Index i = 0; i < points.xyz().cols(); ++i)
    points.mutable_xyz().col(i) += noise(rng) * points.normals().col(i);
  const MeshResult r = reconstruct_mesh(points);
  ASSERT_EQ(r.status, MeshStatus::kOk);
  double sum2 = 0.0;
  for (int v = 0; v < r.mesh.num_vertices(); ++v)
    sum2 += std::pow(r.mesh.vertices.col(v).cast<double>().norm() - kSphereRadiusM, 2);
  EXPECT_LT(std::sqrt(sum2 / r.mesh.num_vertices()), 0.3 * kNoiseM);
  const double area = 4.0 * kPi * kSphereRadiusM * kSphereRadiusM;
  EXPECT_NEAR(mesh_area_m2(r.mesh), area, 0.05 * area);
  EXPECT_LE(count_boundary_edges(r.mesh), r.mesh.num_triangles() / 200);
  EXPECT_GT(fraction_facing_away(r.mesh, Eigen::Vector3d::Zero()), 0.999);

  MeshConfig raw;
  raw.smoothing_radius_m = 0.0;  // the vertices are then the noisy input points
  const MeshResult unsmoothed = reconstruct_mesh(points, raw);
  ASSERT_EQ(unsmoothed.status, MeshStatus::kOk);
  for (int v = 0; v < unsmoothed.mesh.num_vertices(); v += 97) {
    const Eigen::Vector3f p = unsmoothed.mesh.vertices.col(v);
    bool is_input = false;
    for (Eigen::Index i = 0; i < points.xyz().cols() && !is_input; ++i) is_input = points.xyz().col(i) == p;
    EXPECT_TRUE(is_input) << v;
  }
}

TEST(MeshReconstruction, WithoutNormalsAClosedSurfaceStillFacesOutward) {
  const PointSet points = sphere_points(8000, kSphereRadiusM, /*normals=*/false, 2);
  const MeshResult r = reconstruct_mesh(points);
  ASSERT_EQ(r.status, MeshStatus::kOk);
  EXPECT_EQ(fraction_facing_away(r.mesh, Eigen::Vector3d::Zero()), 1.0);
}

TEST(MeshReconstruction, OpenCapHasABoundaryAndFollowsTheNormals) {
  // The upper half of a sphere seen from outside, and the same points with inward normals
  // (the inside of a bowl): the normals alone decide the side.
  PointSet cap = sphere_points(10000, kSphereRadiusM, /*normals=*/true, 3, /*min_z=*/0.0);
  const MeshResult outside = reconstruct_mesh(cap);
  ASSERT_EQ(outside.status, MeshStatus::kOk);
  EXPECT_GT(count_boundary_edges(outside.mesh), 20);
  EXPECT_GT(fraction_facing_away(outside.mesh, Eigen::Vector3d::Zero()), 0.999);
  const double half_area = 2.0 * kPi * kSphereRadiusM * kSphereRadiusM;
  EXPECT_NEAR(mesh_area_m2(outside.mesh), half_area, 0.05 * half_area);

  cap.mutable_normals() *= -1.0f;
  const MeshResult inside = reconstruct_mesh(cap);
  ASSERT_EQ(inside.status, MeshStatus::kOk);
  EXPECT_LT(fraction_facing_away(inside.mesh, Eigen::Vector3d::Zero()), 0.001);
}

TEST(MeshReconstruction, BoxAreaAndVerticesOnTheFaces) {
  const Eigen::Vector3d size(0.2, 0.12, 0.06);
  const PointSet points = box_points(40000, size, 4);
  const MeshResult r = reconstruct_mesh(points);
  ASSERT_EQ(r.status, MeshStatus::kOk);
  const double area = 2.0 * (size.x() * size.y() + size.y() * size.z() + size.x() * size.z());
  EXPECT_NEAR(mesh_area_m2(r.mesh), area, kMaxAreaError * area);
  const double volume = size.prod();
  EXPECT_NEAR(signed_volume_m3(r.mesh), volume, 0.05 * volume);
  // Points on a face stay on it; near an edge the plane fit may round it a little (points at
  // the edge itself are not on a plane and are not moved).
  int on_face = 0;
  for (int v = 0; v < r.mesh.num_vertices(); ++v) {
    const Eigen::Vector3d p = r.mesh.vertices.col(v).cast<double>();
    const double to_face = (0.5 * size - p.cwiseAbs()).minCoeff();  // 0 on a face
    EXPECT_NEAR(to_face, 0.0, 1.5e-3) << v;
    if (std::abs(to_face) < 1e-6) ++on_face;
  }
  EXPECT_GT(on_face, 0.8 * r.mesh.num_vertices());
}

// CGAL's advancing front lists its facets in heap order, its handles compare by address unless
// time-stamped, and its queue breaks equal priorities by address unless told otherwise. The
// mesh must not depend on where the allocator put them: the same points, meshed after the heap
// is churned, on this thread and on another (whose allocations come from another malloc
// arena), give the same mesh. The points are the chair's true surface with range-like noise,
// about as dense as its model after a full scan.
TEST(MeshReconstruction, TheMeshDoesNotDependOnTheHeap) {
  const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
  SurfaceSamplingConfig sampling;
  sampling.samples_per_m2 = 2e5;
  const SurfaceSamples samples = sample_object_surfaces(scene, World(scene), sampling);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1e-3);  // range noise, as a scan's
  PointSet points(0, true);
  points.resize(samples.num_observable);
  Eigen::Index k = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!samples.observable[i]) continue;
    const auto c = static_cast<Eigen::Index>(i);
    points.mutable_xyz().col(k) = (samples.p_W.col(c) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))).cast<float>();
    points.mutable_normals().col(k++) = samples.normal_W.col(c).cast<float>();
  }
  ASSERT_GT(points.size(), 20000u);
  const MeshResult first = reconstruct_mesh(points);
  ASSERT_EQ(first.status, MeshStatus::kOk);
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const auto held = testing::churn_heap(20000 * static_cast<int>(seed), seed);
    MeshResult again;
    if (seed % 2 == 0)
      std::thread([&] { again = reconstruct_mesh(points); }).join();
    else
      again = reconstruct_mesh(points);
    ASSERT_EQ(again.status, MeshStatus::kOk);
    ASSERT_EQ(again.mesh.num_triangles(), first.mesh.num_triangles()) << seed;
    EXPECT_TRUE(again.mesh.triangles == first.mesh.triangles) << seed;
    EXPECT_TRUE(again.mesh.vertices == first.mesh.vertices) << seed;
  }
}

TEST(MeshReconstruction, PointBudgetRaisesTheSpacing) {
  const PointSet points = sphere_points(30000, kSphereRadiusM, true, 5);
  MeshConfig config;
  config.max_points = 1500;
  const MeshResult r = reconstruct_mesh(points, config);
  ASSERT_EQ(r.status, MeshStatus::kOk);
  EXPECT_LE(r.used_points, 1500u);
  EXPECT_GT(r.used_points, 1000u);  // raised just enough, not far beyond
  EXPECT_GT(r.spacing_m, config.spacing_m);
  const double area = 4.0 * kPi * kSphereRadiusM * kSphereRadiusM;
  EXPECT_NEAR(mesh_area_m2(r.mesh), area, kMaxAreaError * area);
}

TEST(MeshReconstruction, EmptyTinyAndDegenerateInputsGiveAStatusAndAnEmptyMesh) {
  EXPECT_EQ(reconstruct_mesh(PointSet{}).status, MeshStatus::kTooFewPoints);
  EXPECT_EQ(reconstruct_mesh(PointSet{}).mesh.num_triangles(), 0);

  const MeshResult few = reconstruct_mesh(sphere_points(5, kSphereRadiusM, true, 6));
  EXPECT_EQ(few.status, MeshStatus::kTooFewPoints);
  EXPECT_EQ(few.mesh.num_vertices(), 0);
  EXPECT_FALSE(few);

  // 1000 points within 1 mm: thinned to one point.
  PointSet clump = sphere_points(1000, 0.0005, false, 7);
  const MeshResult clumped = reconstruct_mesh(clump);
  EXPECT_EQ(clumped.status, MeshStatus::kTooFewPoints);
  EXPECT_EQ(clumped.used_points, 1u);

  PointSet line(200);
  for (int i = 0; i < 200; ++i) line.mutable_xyz().col(i) = Eigen::Vector3f(0.01f * i, 0.02f * i, 0.5f);
  EXPECT_EQ(reconstruct_mesh(line).status, MeshStatus::kDegenerate);

  PointSet plane(400);
  for (int i = 0; i < 400; ++i)
    plane.mutable_xyz().col(i) = Eigen::Vector3f(0.01f * (i % 20), 0.01f * (i / 20), 0.3f);
  const MeshResult flat = reconstruct_mesh(plane);
  EXPECT_EQ(flat.status, MeshStatus::kDegenerate);
  EXPECT_EQ(flat.mesh.num_triangles(), 0);
}

TEST(MeshReconstruction, ThinningMatchesTheQuadraticGreedyReference) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  Eigen::Matrix3Xf xyz(3, 3000);
  for (int i = 0; i < xyz.cols(); ++i) xyz.col(i) = Eigen::Vector3f(u(rng), u(rng), u(rng) * 0.2f);
  const double spacing_m = 0.006;
  std::vector<std::uint32_t> kept;
  thin_by_spacing(static_cast<std::size_t>(xyz.cols()), xyz.data(), spacing_m, &kept);

  std::vector<std::uint32_t> reference;
  for (int i = 0; i < xyz.cols(); ++i) {
    bool near = false;
    for (std::uint32_t j : reference)
      if ((xyz.col(i).cast<double>() - xyz.col(j).cast<double>()).squaredNorm() < spacing_m * spacing_m) near = true;
    if (!near) reference.push_back(static_cast<std::uint32_t>(i));
  }
  EXPECT_EQ(kept, reference);
  EXPECT_GT(kept.size(), 100u);
}

TEST(MeshReconstruction, InvalidConfigNamesTheKey) {
  MeshConfig config;
  config.spacing_m = 0.0;
  std::string error;
  EXPECT_FALSE(config.is_valid(&error));
  EXPECT_NE(error.find("spacing_m"), std::string::npos);
  EXPECT_THROW(reconstruct_mesh(PointSet{}, config), std::invalid_argument);
  EXPECT_THROW(MeshStage{config}, std::invalid_argument);
  EXPECT_TRUE(MeshConfig{}.is_valid(&error));
}

TEST(MeshStage, ReadsTheModelAndWritesTheMesh) {
  MeshStage stage;
  EXPECT_EQ(stage.name(), "mesh");
  EXPECT_EQ(stage.reads(), buffer_names(buffer::kModel));
  EXPECT_EQ(stage.writes(), buffer_names(buffer::kMesh));
  BufferStore buffers;
  buffers.emplace(buffer::kModel);
  buffers.emplace(buffer::kMesh);
  stage.run(buffers);  // empty model
  EXPECT_EQ(buffers.get(buffer::kMesh).status, MeshStatus::kTooFewPoints);
  buffers.get(buffer::kModel) = sphere_points(5000, kSphereRadiusM, true, 9);
  stage.run(buffers);
  EXPECT_EQ(buffers.get(buffer::kMesh).status, MeshStatus::kOk);
  EXPECT_GT(buffers.get(buffer::kMesh).mesh.num_triangles(), 100);
}

}  // namespace
}  // namespace insitu

