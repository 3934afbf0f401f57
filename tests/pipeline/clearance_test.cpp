#include "pipeline/sim/clearance.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "pipeline/sim/surface_sampler.h"
#include "pipeline/sim/world.h"
#include "schemas/error.h"
#include "schemas/scene.h"
#include "tests/support/shapes.h"

namespace insitu {
namespace {

using testing::box;
using testing::cylinder;
using testing::sphere;

// UR5e numbers (schemas/robot_presets.cpp) used to place shapes by hand.
constexpr double kD1 = 0.1625, kA2 = 0.425, kA3 = 0.3922, kD4 = 0.1333;
constexpr double kUpperArmRadius = 0.070, kShoulderRadius = 0.075;
// GJK (tolerance 1e-9) agrees with the brute force to ~1e-8 m; penetration depth (MPR) is
// approximate.
constexpr double kDistanceTolerance_m = 1e-7;
constexpr double kDepthTolerance_m = 2e-3;

// Upright: upper arm and forearm straight up along z at y = -d4 (the shoulder offset), the
// upper arm's axis from z = d1 to z = d1 + |a2| (tests/kernels/arm_geometry_test.cpp).
const JointVector kUpright{0.0, -kPi / 2, 0.0, -kPi / 2, 0.0, 0.0};

Scene ur5e_scene() {
  Scene scene;
  scene.file = "test_scene.json";
  EXPECT_TRUE(robot_preset("ur5e", &scene.robot));
  return scene;
}


// A box beside the upper arm, on +x, spanning z in [0.25, 0.45] (within the upper arm's axis
// and away from the forearm and the shoulder housing), face at x = face_x.
Shape box_beside_upper_arm(double face_x) {
  return box({0.2, 1.0, 0.2}, {face_x + 0.1, -kD4, 0.35});
}

TEST(TrueClearance, BoxBesideTheUpperArm) {
  Scene scene = ur5e_scene();
  scene.obstacles.push_back(box_beside_upper_arm(0.3));
  const TrueClearance clearance(scene);
  const ClearanceQuery q = clearance.closest(kUpright);
  EXPECT_NEAR(q.distance_m, 0.3 - kUpperArmRadius, kDistanceTolerance_m);
  EXPECT_EQ(q.capsule, kCapsuleUpperArm);
  EXPECT_FALSE(q.shape_is_object);
  EXPECT_EQ(q.shape_index, 0);
  EXPECT_FALSE(clearance.in_collision(kUpright));
}

TEST(TrueClearance, SphereAndCylinder) {
  Scene scene = ur5e_scene();
  scene.objects.push_back(sphere(0.1, {0.4, -kD4, 0.35}));
  const TrueClearance with_sphere(scene);
  EXPECT_NEAR(with_sphere.min_distance_m(kUpright), 0.4 - 0.1 - kUpperArmRadius,
              kDistanceTolerance_m);
  EXPECT_TRUE(with_sphere.closest(kUpright).shape_is_object);

  scene.objects.clear();
  scene.obstacles.push_back(cylinder(0.05, 0.2, {0.5, -kD4, 0.35}));  // vertical, beside it
  const TrueClearance with_cylinder(scene);
  EXPECT_NEAR(with_cylinder.min_distance_m(kUpright), 0.5 - 0.05 - kUpperArmRadius,
              kDistanceTolerance_m);
}

TEST(TrueClearance, Penetration) {
  Scene scene = ur5e_scene();
  scene.obstacles.push_back(box_beside_upper_arm(0.05));  // 0.02 m into the upper arm
  const TrueClearance clearance(scene);
  EXPECT_TRUE(clearance.in_collision(kUpright));
  const double d = clearance.min_distance_m(kUpright);
  EXPECT_LE(d, 0.0);
  EXPECT_NEAR(d, -(kUpperArmRadius - 0.05), kDepthTolerance_m);

  Scene spheres = ur5e_scene();  // a sphere whose centre is 0.03 m from the upper arm's axis
  spheres.objects.push_back(sphere(0.02, {0.03, -kD4, 0.35}));
  const TrueClearance deep(spheres);
  EXPECT_TRUE(deep.in_collision(kUpright));
  EXPECT_NEAR(deep.min_distance_m(kUpright), -(kUpperArmRadius + 0.02 - 0.03),
              kDepthTolerance_m);
}

TEST(TrueClearance, FloorUnderTheBase) {
  Scene scene = ur5e_scene();
  scene.obstacles.push_back(box({3.0, 3.0, 0.02}, {0.0, 0.0, -0.01}));  // top face at z = 0
  const TrueClearance clearance(scene);
  // The shoulder column stands on the floor and does not count; the lowest counted point is
  // the shoulder housing's underside, d1 - r_0 up.
  EXPECT_FALSE(clearance.in_collision(kUpright));
  const ClearanceQuery q = clearance.closest(kUpright);
  EXPECT_NEAR(q.distance_m, kD1 - kShoulderRadius, kDistanceTolerance_m);
  EXPECT_EQ(q.capsule, kCapsuleShoulderHousing);
  // Folding the arm down into the floor is a collision.
  const JointVector down{0.0, kPi / 2, 0.0, 0.0, 0.0, 0.0};  // upper arm pointing down
  EXPECT_TRUE(clearance.in_collision(down));
  EXPECT_LT(clearance.min_distance_m(down), 0.0);
}

TEST(TrueClearance, ScannerBodyViaTheMount) {
  Scene scene = ur5e_scene();
  scene.scanner.X_FS.translation() = Eigen::Vector3d(0.0, 0.0, 0.15);
  // Upright, the flange looks along -y from O6 = (0, -d4 - d6, d1 + a2 + a3 + d5); the scanner
  // frame is 0.15 m further. A sphere 0.3 m in front of the scanner origin:
  const double d5 = 0.0997, d6 = 0.0996;
  const Eigen::Vector3d S(0.0, -kD4 - d6 - 0.15, kD1 + kA2 + kA3 + d5);
  scene.obstacles.push_back(sphere(0.05, S + Eigen::Vector3d(0.0, -0.3, 0.0)));
  const TrueClearance clearance(scene);
  const ClearanceQuery q = clearance.closest(kUpright);
  EXPECT_EQ(q.capsule, kCapsuleScanner);
  EXPECT_NEAR(q.distance_m, 0.3 - 0.05, kDistanceTolerance_m);  // the housing ends at S
}

TEST(TrueClearance, MeshMatchesTheSameBox) {
  const auto dir = std::filesystem::temp_directory_path() / "insitu_clearance_test";
  std::filesystem::create_directories(dir);
  const auto file = dir / "cube.off";
  {
    // Unit cube centred at the origin, outward counter-clockwise faces.
    std::ofstream out(file);
    out << "OFF\n8 12 0\n";
    for (int i = 0; i < 8; ++i) {
      out << ((i & 1) ? 0.5 : -0.5) << ' ' << ((i & 2) ? 0.5 : -0.5) << ' '
          << ((i & 4) ? 0.5 : -0.5) << '\n';
    }
    const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                              {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    for (const auto& f : faces) out << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
  }
  Scene scene = ur5e_scene();
  Shape mesh = mesh_shape(file, 0.2);  // a 0.2 m cube
  mesh.X_WO.translation() = Eigen::Vector3d(0.3 + 0.1, -kD4, 0.35);
  scene.objects.push_back(mesh);
  const TrueClearance clearance(scene);
  EXPECT_NEAR(clearance.min_distance_m(kUpright), 0.3 - kUpperArmRadius, kDistanceTolerance_m);
  EXPECT_FALSE(clearance.in_collision(kUpright));
  scene.objects[0].X_WO.translation().x() = 0.05 + 0.1;  // its face 0.02 m into the upper arm
  const TrueClearance touching(scene);
  EXPECT_TRUE(touching.in_collision(kUpright));
  EXPECT_LE(touching.min_distance_m(kUpright), 0.0);
  std::filesystem::remove_all(dir);
}

// The scene reads its mesh file once: with the file gone after load_scene(), the simulated
// world, the clearance check and the surface sampler are all built from the scene's triangles
// and give the 0.2 m cube's analytic answers.
TEST(TrueClearance, SceneMeshIsReadOnceByTheScene) {
  const auto dir = std::filesystem::temp_directory_path() / "insitu_clearance_read_once_test";
  std::filesystem::create_directories(dir);
  {
    std::ofstream out(dir / "cube.obj");  // the unit cube centred at the origin, outward quads
    for (int i = 0; i < 8; ++i) {
      out << "v " << ((i & 1) ? 0.5 : -0.5) << ' ' << ((i & 2) ? 0.5 : -0.5) << ' '
          << ((i & 4) ? 0.5 : -0.5) << '\n';
    }
    out << "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  }
  {
    std::ofstream out(dir / "scene.json");
    out << R"({"name": "cube", "robot": {"preset": "ur5e"},
      "workspace": {"min": [-1, -1, 0], "max": [1, 1, 1]},
      "object_bbox": {"min": [0.2, -0.4, 0.2], "max": [0.6, 0.2, 0.6]},
      "objects": [{"mesh": {"file": "cube.obj", "scale": 0.2}, "pose": {"xyz": [0.4, -0.1333, 0.35]}}]})";
  }
  const Scene scene = load_scene(dir / "scene.json");
  std::filesystem::remove_all(dir);
  ASSERT_EQ(scene.objects.size(), 1u);
  ASSERT_NE(scene.objects[0].mesh, nullptr);
  EXPECT_EQ(scene.objects[0].mesh->num_triangles(), 12);

  const World world(scene);
  Hit hit;
  ASSERT_TRUE(world.cast({0.4, -kD4, 1.0}, {0, 0, -1}, 2.0, &hit));
  EXPECT_NEAR(hit.distance_m, 1.0 - 0.45, 1e-6);  // the top face at z = 0.35 + 0.1
  const TrueClearance clearance(scene);
  EXPECT_NEAR(clearance.min_distance_m(kUpright), 0.3 - kUpperArmRadius, kDistanceTolerance_m);
  EXPECT_NEAR(sample_object_surfaces(scene, world).area_m2, 6 * 0.2 * 0.2, 1e-6);
}

TEST(TrueClearance, EmptySceneAndBadShapes) {
  const TrueClearance empty(ur5e_scene());
  EXPECT_EQ(empty.num_shapes(), 0);
  EXPECT_TRUE(std::isinf(empty.min_distance_m(kUpright)));
  EXPECT_FALSE(empty.in_collision(kUpright));

  Scene bad = ur5e_scene();
  bad.obstacles.push_back(sphere(-1.0, {1, 1, 1}));
  bad.obstacles.back().json_path = "/obstacles/0";
  try {
    TrueClearance clearance(bad);
    FAIL() << "a negative radius was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/obstacles/0");
  }
}

// Brute-force truth for spheres: the capsule-sphere gap is the segment-to-centre distance minus
// both radii.
double segment_point_distance(const Capsule& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = c.b_W - c.a_W;
  const double t =
      ab.squaredNorm() > 0 ? std::clamp((p - c.a_W).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  return (c.a_W + t * ab - p).norm();
}

// Brute-force truth for an axis-aligned box: the point-to-box distance is convex along the
// segment, so a golden-section search finds the segment's nearest point exactly enough.
double point_box_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                          const Eigen::Vector3d& hi) {
  return (p.cwiseMax(lo).cwiseMin(hi) - p).norm();
}
double capsule_box_distance(const Capsule& c, const Eigen::Vector3d& lo,
                            const Eigen::Vector3d& hi) {
  auto f = [&](double t) { return point_box_distance(c.a_W + t * (c.b_W - c.a_W), lo, hi); };
  double a = 0.0, b = 1.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 200; ++it) {
    const double m1 = b - g * (b - a), m2 = a + g * (b - a);
    if (f(m1) < f(m2)) {
      b = m2;
    } else {
      a = m1;
    }
  }
  return std::min({f(0.0), f(1.0), f(0.5 * (a + b))}) - c.radius_m;
}

TEST(TrueClearance, RandomConfigurationsAgainstBruteForce) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene scene = ur5e_scene();
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> radii;
  for (int i = 0; i < 6; ++i) {
    centres.emplace_back(0.8 * u(rng), 0.8 * u(rng), 0.5 + 0.4 * u(rng));
    radii.push_back(0.05 + 0.05 * std::abs(u(rng)));
    scene.obstacles.push_back(sphere(radii.back(), centres.back()));
  }
  const Eigen::Vector3d box_lo(0.5, -0.3, 0.0), box_hi(0.7, 0.3, 0.4);
  scene.objects.push_back(box(box_hi - box_lo, 0.5 * (box_lo + box_hi)));
  // A tilted box: the brute force works in its own frame O.
  Shape tilted = box({0.3, 0.2, 0.1}, {-0.4, 0.4, 0.6});
  tilted.X_WO.linear() = rotation_from_rpy(0.3, -0.4, 0.8);
  scene.obstacles.push_back(tilted);
  const Pose X_OW = tilted.X_WO.inverse();
  const Eigen::Vector3d tilted_half(0.15, 0.1, 0.05);
  const TrueClearance clearance(scene);

  int separated = 0, colliding = 0;
  for (int trial = 0; trial < 600; ++trial) {
    JointVector q;
    for (double& v : q) v = kPi * u(rng);
    const auto caps = clearance.capsules(q);
    double truth = std::numeric_limits<double>::infinity();
    for (int c = kCapsuleShoulderHousing; c < kNumArmCapsules; ++c) {
      for (std::size_t s = 0; s < centres.size(); ++s) {
        truth = std::min(truth, segment_point_distance(caps[c], centres[s]) - caps[c].radius_m -
                                    radii[s]);
      }
      truth = std::min(truth, capsule_box_distance(caps[c], box_lo, box_hi));
      const Capsule in_O{X_OW * caps[c].a_W, X_OW * caps[c].b_W, caps[c].radius_m};
      truth = std::min(truth, capsule_box_distance(in_O, -tilted_half, tilted_half));
    }
    const double d = clearance.min_distance_m(q);
    if (truth > 1e-4) {
      ++separated;
      EXPECT_NEAR(d, truth, kDistanceTolerance_m) << "trial " << trial;
      EXPECT_FALSE(clearance.in_collision(q)) << "trial " << trial;
    } else if (truth < -1e-4) {
      ++colliding;
      EXPECT_LE(d, 0.0) << "trial " << trial;
      EXPECT_TRUE(clearance.in_collision(q)) << "trial " << trial;
    }
  }
  EXPECT_GT(separated, 30);
  EXPECT_GT(colliding, 15);
}

}  // namespace
}  // namespace insitu
