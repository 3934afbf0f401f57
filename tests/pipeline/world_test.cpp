// The true world: ray casts and surface distances against hand-computed analytic answers.

#include "pipeline/sim/world.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "schemas/error.h"
#include "tests/support/shapes.h"

namespace insitu {
namespace {

using testing::box;
using testing::cylinder;
using testing::sphere;

constexpr double kExactM = 1e-9;  // double-precision refinement: well below a micrometre

Pose translation(double x, double y, double z) {
  Pose X = Pose::Identity();
  X.translation() << x, y, z;
  return X;
}

TEST(WorldTest, BoxFaceDistanceNormalAndIdentity) {
  Scene scene;
  scene.obstacles.push_back(box({2.0, 2.0, 0.5}, translation(0, 0, -0.25)));  // top face z = 0
  scene.objects.push_back(sphere(0.1, {5, 5, 5}));
  const World world(scene);
  EXPECT_EQ(world.num_objects(), 1);
  EXPECT_EQ(world.num_obstacles(), 1);
  EXPECT_EQ(world.num_triangles(), 12u);

  // Down onto the top face from 1.3 m at 30 degrees from vertical: distance 1.3 / cos 30.
  const double a = deg_to_rad(30.0);
  const Eigen::Vector3d d(std::sin(a), 0.0, -std::cos(a));
  Hit hit;
  ASSERT_TRUE(world.cast({0.1, 0.2, 1.3}, d, 10.0, &hit));
  EXPECT_NEAR(hit.distance_m, 1.3 / std::cos(a), kExactM);
  EXPECT_NEAR(hit.p_W.z(), 0.0, kExactM);
  EXPECT_NEAR((hit.normal_W - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_TRUE(hit.front_face);
  EXPECT_EQ(hit.set, ShapeSet::kObstacle);
  EXPECT_EQ(hit.shape_index, 0);

  // A direction that is not unit length gives the same metric distance.
  ASSERT_TRUE(world.cast({0.1, 0.2, 1.3}, 7.0 * d, 10.0, &hit));
  EXPECT_NEAR(hit.distance_m, 1.3 / std::cos(a), kExactM);

  // t_max below the distance: no hit; the far-away sphere is the object.
  EXPECT_FALSE(world.cast({0.1, 0.2, 1.3}, d, 1.4, &hit));
  EXPECT_FALSE(hit.hit());
  ASSERT_TRUE(world.cast({5, 5, 4}, {0, 0, 1}, 10.0, &hit));
  EXPECT_EQ(hit.set, ShapeSet::kObject);
  EXPECT_EQ(hit.shape_index, 0);
  EXPECT_NEAR(hit.distance_m, 0.9, kExactM);
}

TEST(WorldTest, SphereFromOutsideAndInside) {
  Scene scene;
  const Eigen::Vector3d c(0.3, -0.2, 1.7);
  const double r = 0.45;
  scene.objects.push_back(sphere(r, c));
  const World world(scene);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (int k = 0; k < 200; ++k) {
    // A ray from the origin aimed at a random point of the sphere's disc: ranges by the
    // textbook quadratic |t d - c|^2 = r^2.
    const Eigen::Vector3d target = c + 0.9 * r * Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Vector3d d = target.normalized();
    const double b = d.dot(c), disc = b * b - (c.squaredNorm() - r * r);
    Hit hit;
    if (disc < 0) {
      EXPECT_FALSE(world.cast(Eigen::Vector3d::Zero(), d, 10.0, &hit));
      continue;
    }
    ASSERT_TRUE(world.cast(Eigen::Vector3d::Zero(), d, 10.0, &hit));
    const double t = b - std::sqrt(disc);
    EXPECT_NEAR(hit.distance_m, t, kExactM);
    const Eigen::Vector3d n = (t * d - c) / r;
    EXPECT_NEAR((hit.normal_W - n).norm(), 0.0, 1e-9);
    EXPECT_TRUE(hit.front_face);
  }
  // From the centre every direction meets the inside at distance r, normal turned inward.
  Hit hit;
  ASSERT_TRUE(world.cast(c, {1, 2, 3}, 10.0, &hit));
  EXPECT_NEAR(hit.distance_m, r, kExactM);
  EXPECT_FALSE(hit.front_face);
  EXPECT_LT(hit.normal_W.dot(Eigen::Vector3d(1, 2, 3)), 0.0);
}

TEST(WorldTest, CylinderSideAndCaps) {
  Scene scene;
  // Axis along world x (rotated from local z), centred at (0, 0, 2), r = 0.25, h = 1.
  Pose X = translation(0, 0, 2);
  X.linear() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  scene.objects.push_back(cylinder(0.25, 1.0, X));
  const World world(scene);
  Hit hit;
  // Straight up into the side at y = 0.1: the circle x^2 + ... in the (y, z) plane.
  ASSERT_TRUE(world.cast({0.3, 0.1, 0.0}, {0, 0, 1}, 10.0, &hit));
  EXPECT_NEAR(hit.distance_m, 2.0 - std::sqrt(0.25 * 0.25 - 0.1 * 0.1), kExactM);
  EXPECT_NEAR(hit.normal_W.x(), 0.0, 1e-12);
  EXPECT_NEAR(hit.normal_W.norm(), 1.0, 1e-12);
  // Along the axis into the cap at x = -0.5.
  ASSERT_TRUE(world.cast({-3.0, 0.05, 2.1}, {1, 0, 0}, 10.0, &hit));
  EXPECT_NEAR(hit.distance_m, 2.5, kExactM);
  EXPECT_NEAR((hit.normal_W - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0, 1e-12);
  // Just past the end: misses; just outside the radius: misses.
  EXPECT_FALSE(world.cast({0.51, 0.0, 0.0}, {0, 0, 1}, 10.0, &hit));
  EXPECT_FALSE(world.cast({0.0, 0.26, 0.0}, {0, 0, 1}, 10.0, &hit));
}

TEST(WorldTest, BatchCastsAgreeWithSingle) {
  Scene scene;
  scene.obstacles.push_back(box({8, 8, 0.1}, translation(0, 0, -0.05)));
  scene.objects.push_back(sphere(0.2, {0, 0, 0.5}));
  Pose X = translation(0.5, 0.3, 0.3);
  X.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  scene.objects.push_back(cylinder(0.1, 0.4, X));
  const World world(scene);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 500;
  std::vector<Eigen::Vector3d> o(n), d(n);
  for (int i = 0; i < n; ++i) {
    o[i] = Eigen::Vector3d(u(rng), u(rng), 1.5 + u(rng));
    d[i] = Eigen::Vector3d(0.5 * u(rng), 0.5 * u(rng), -1.0).normalized();
  }
  std::vector<Hit> batch(n), fan(n);
  world.cast(n, o.data(), d.data(), 5.0, batch.data());
  world.cast_fan(o[0], n, d.data(), 5.0, fan.data());
  int hits = 0;
  for (int i = 0; i < n; ++i) {
    Hit single;
    const bool ok = world.cast(o[i], d[i], 5.0, &single);
    ASSERT_EQ(ok, batch[i].hit());
    hits += ok;
    if (ok) {
      EXPECT_EQ(single.distance_m, batch[i].distance_m);
      EXPECT_EQ(single.shape_index, batch[i].shape_index);
    }
    Hit from_first;
    ASSERT_EQ(world.cast(o[0], d[i], 5.0, &from_first), fan[i].hit());
    if (fan[i].hit()) {
      EXPECT_EQ(from_first.distance_m, fan[i].distance_m);
    }
  }
  EXPECT_EQ(hits, n);  // the floor catches every ray
}

TEST(WorldTest, DistanceToSurface) {
  Scene scene;
  scene.objects.push_back(sphere(0.5, {0, 0, 0}));
  scene.objects.push_back(box({1, 1, 1}, translation(3, 0, 0)));
  Pose X = translation(0, 3, 0);  // cylinder axis along z
  scene.objects.push_back(cylinder(0.5, 2.0, X));
  scene.obstacles.push_back(box({0.2, 0.2, 0.2}, translation(0, 0, 0.9)));
  const World world(scene);
  Eigen::Vector3d q;
  // Sphere: |p| - r, and the closest point on the ray to the centre.
  EXPECT_NEAR(world.distance_to_surface_m({0, 0, 1.2}, ShapeSet::kObject, 10.0, &q), 0.7, kExactM);
  EXPECT_NEAR((q - Eigen::Vector3d(0, 0, 0.5)).norm(), 0.0, kExactM);
  // The obstacle at z = 0.8 .. 1.0 is nearer but is not an object.
  EXPECT_NEAR(world.distance_to_surface_m({0, 0, 1.2}, ShapeSet::kObstacle), 0.2, kExactM);
  // Inside the sphere: distance to the surface, not zero.
  EXPECT_NEAR(world.distance_to_surface_m({0.1, 0, 0}, ShapeSet::kObject), 0.4, kExactM);
  // Box: off a face, off an edge, off a corner; inside.
  EXPECT_NEAR(world.distance_to_surface_m({4.0, 0.1, 0.2}, ShapeSet::kObject), 0.5, kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({4.0, 1.0, 0.0}, ShapeSet::kObject), std::sqrt(0.5), kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({4.5, 1.5, 1.5}, ShapeSet::kObject, 10.0, &q), std::sqrt(3.0), kExactM);
  EXPECT_NEAR((q - Eigen::Vector3d(3.5, 0.5, 0.5)).norm(), 0.0, kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({3.1, 0.0, 0.3}, ShapeSet::kObject), 0.2, kExactM);
  // Cylinder: beside the side, above a cap, beyond the rim, inside near the side.
  EXPECT_NEAR(world.distance_to_surface_m({0.0, 3.8, 0.3}, ShapeSet::kObject), 0.3, kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({0.1, 3.0, 1.4}, ShapeSet::kObject), 0.4, kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({0.0, 3.8, 1.4}, ShapeSet::kObject), 0.5, kExactM);
  EXPECT_NEAR(world.distance_to_surface_m({0.0, 3.4, 0.0}, ShapeSet::kObject), 0.1, kExactM);
  // Nothing within the limit: +inf.
  EXPECT_TRUE(std::isinf(world.distance_to_surface_m({0, 0, 1.2}, ShapeSet::kObject, 0.5)));
}

TEST(WorldTest, RejectsBadShapes) {
  Scene scene;
  scene.file = "scene.json";
  scene.objects.push_back(sphere(-0.1, {0, 0, 0}));
  scene.objects.back().json_path = "/objects/0";
  try {
    World world(scene);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "scene.json: /objects/0: sphere radius must be positive");
  }
  // A mesh shape whose file was never read (the scene reads it, World does not): a bug of
  // whoever built the scene, not bad input.
  Scene with_mesh;
  Shape mesh;
  mesh.kind = Shape::Kind::kMesh;
  mesh.mesh_file = "/nonexistent/chair.ply";
  with_mesh.obstacles.push_back(mesh);
  EXPECT_THROW(World{with_mesh}, std::logic_error);
}

TEST(WorldTest, EmptySceneMissesEverything) {
  const World world(Scene{});
  Hit hit;
  EXPECT_FALSE(world.cast({0, 0, 0}, {0, 0, 1}, 100.0, &hit));
  EXPECT_TRUE(std::isinf(world.distance_to_surface_m({0, 0, 0}, ShapeSet::kObject)));
}

}  // namespace
}  // namespace insitu
