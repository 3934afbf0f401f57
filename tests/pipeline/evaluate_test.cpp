// Scoring against analytic truth: surface samples of primitives, observability of faces that
// rest on, are glued to or sunk into other shapes, coverage of part of a box, and accuracy of
// points moved off the surface by a known distance.

#include "pipeline/sim/evaluate.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "schemas/mesh_io.h"
#include "schemas/scene.h"
#include "tests/support/shapes.h"

namespace insitu {
namespace {

using testing::box;
using testing::cylinder;
using testing::sphere;

constexpr double kOnSurfaceM = 1e-9;      // samples are computed in double
constexpr double kFloatRoundingM = 1e-6;  // model points are float (~6e-8 m at 1 m)


Scene empty_scene() {
  Scene scene;
  scene.object_bbox.min = Eigen::Vector3d::Constant(-5.0);
  scene.object_bbox.max = Eigen::Vector3d::Constant(5.0);
  return scene;
}

// Is p (strictly, by more than margin) inside the axis-aligned box `b`?
bool inside(const Shape& b, const Eigen::Vector3d& p, double margin) {
  const Eigen::Vector3d local = (p - b.X_WO.translation()).cwiseAbs();
  return ((0.5 * b.box_size_m).array() - local.array() > margin).all();
}
// Distance from p to the nearest face of the axis-aligned box `b` (p on or in it).
double to_box_surface(const Shape& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = (p - b.X_WO.translation()).cwiseAbs();
  const Eigen::Vector3d gap = (local - 0.5 * b.box_size_m).cwiseMax(0.0);
  if (gap.squaredNorm() > 0) return gap.norm();
  return (0.5 * b.box_size_m - local).minCoeff();
}

PointSet points_of(const Eigen::Matrix3Xd& p_W) {
  PointSet points(static_cast<std::size_t>(p_W.cols()));
  points.mutable_xyz() = p_W.cast<float>();
  return points;
}

SurfaceSamplingConfig dense(double samples_per_m2, std::uint64_t seed) {
  SurfaceSamplingConfig c;
  c.samples_per_m2 = samples_per_m2;
  c.seed = seed;
  return c;
}

TEST(EscapeDirections, StartWithTheNormalAndStayInTheCone) {
  const double angle = deg_to_rad(70.0);
  const auto dirs = escape_directions(angle, 64);
  ASSERT_EQ(dirs.size(), 64u);
  EXPECT_EQ(dirs[0], Eigen::Vector3d::UnitZ());
  double max_angle = 0.0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& d : dirs) {
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    EXPECT_GE(d.z(), std::cos(angle) - 1e-12);
    max_angle = std::max(max_angle, std::acos(std::min(1.0, d.z())));
    mean += d;
  }
  EXPECT_GT(max_angle, deg_to_rad(65.0));  // they fill the cone...
  mean /= 64.0;
  EXPECT_LT(std::hypot(mean.x(), mean.y()), 0.05);  // ...evenly around the normal
  EXPECT_EQ(escape_directions(angle, 1).size(), 1u);
}

TEST(SurfaceSampler, SamplesLieOnThePrimitivesUniformlyByArea) {
  Scene scene = empty_scene();
  const Shape b = box({0.3, 0.2, 0.1}, {0, 0, 0});
  const Shape s = sphere(0.1, {1, 0, 0});
  Pose X_cyl = Pose::Identity();
  X_cyl.linear() = rotation_from_rpy(0.3, -0.4, 0.2);
  X_cyl.translation() << -1, 0, 0;
  const Shape c = cylinder(0.05, 0.2, X_cyl);
  scene.objects = {b, s, c};
  const double areas[3] = {2 * (0.3 * 0.2 + 0.2 * 0.1 + 0.3 * 0.1), 4 * kPi * 0.01,
                           2 * kPi * 0.05 * 0.2 + 2 * kPi * 0.0025};
  const World world(scene);
  const SurfaceSamples samples = sample_object_surfaces(scene, world, dense(2e5, 3));
  const double total = areas[0] + areas[1] + areas[2];
  EXPECT_NEAR(samples.area_m2, total, 1e-12);
  EXPECT_NEAR(object_surface_area_m2(scene), total, 1e-12);
  ASSERT_EQ(samples.size(), static_cast<std::size_t>(std::llround(total * 2e5)));

  std::size_t count[3] = {0, 0, 0};
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector3d p = samples.p_W.col(static_cast<Eigen::Index>(i));
    const Eigen::Vector3d n = samples.normal_W.col(static_cast<Eigen::Index>(i));
    const int k = samples.object_index[i];
    ASSERT_GE(k, 0);
    ++count[k];
    EXPECT_NEAR(n.norm(), 1.0, 1e-12);
    if (k == 0) {
      EXPECT_NEAR(to_box_surface(b, p), 0.0, kOnSurfaceM);
      EXPECT_GT(n.dot(p - b.X_WO.translation()), 0.0);  // outward
    } else if (k == 1) {
      EXPECT_NEAR((p - s.X_WO.translation()).norm(), 0.1, kOnSurfaceM);
      EXPECT_NEAR(n.dot((p - s.X_WO.translation()).normalized()), 1.0, 1e-12);
    } else {
      const Eigen::Vector3d local = X_cyl.inverse() * p;
      const double radial = std::hypot(local.x(), local.y()), axial = std::abs(local.z());
      EXPECT_NEAR(std::min(std::abs(radial - 0.05) + std::max(0.0, axial - 0.1),
                           std::abs(axial - 0.1) + std::max(0.0, radial - 0.05)),
                  0.0, kOnSurfaceM);
      EXPECT_GT(n.dot(p - X_cyl.translation()), 0.0);
    }
    // Nothing else in the scene near any of them: all observable.
    EXPECT_TRUE(samples.observable[i]) << i;
  }
  for (int k = 0; k < 3; ++k) {
    const double expected = samples.size() * areas[k] / total;
    EXPECT_NEAR(count[k], expected, 4.0 * std::sqrt(expected)) << k;  // binomial, 4 sigma
  }
  // Uniform over the sphere: each octant an eighth.
  int upper = 0, n_sphere = 0;
  for (std::size_t i = 0; i < samples.size(); ++i)
    if (samples.object_index[i] == 1) { ++n_sphere; upper += samples.p_W(2, i) > 0 ? 1 : 0; }
  EXPECT_NEAR(upper, 0.5 * n_sphere, 4.0 * std::sqrt(0.25 * n_sphere));
}

TEST(SurfaceSampler, BottomOfABoxOnTheFloorIsNotObservable) {
  Scene scene = empty_scene();
  scene.obstacles.push_back(box({2, 2, 0.02}, {0, 0, -0.01}));  // floor, top at z = 0
  scene.objects.push_back(box({0.2, 0.1, 0.05}, {0.1, 0.2, 0.025}));  // resting on it
  // A second box standing 1 mm above the floor: its bottom is not observable either (every
  // escape ray within 70 degrees of straight down meets the floor within 3 mm).
  scene.objects.push_back(box({0.1, 0.1, 0.1}, {-0.3, 0, 0.051}));
  const World world(scene);
  const SurfaceSamples samples = sample_object_surfaces(scene, world);
  std::size_t bottoms = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const bool bottom = samples.normal_W(2, i) < -0.5;
    bottoms += bottom ? 1 : 0;
    EXPECT_EQ(samples.observable[i], bottom ? 0 : 1) << i << " at " << samples.p_W.col(i).transpose();
  }
  EXPECT_GT(bottoms, 1000u);
  EXPECT_EQ(samples.num_observable, samples.size() - bottoms);
  const double area = 2 * (0.2 * 0.1 + 0.1 * 0.05 + 0.2 * 0.05) + 6 * 0.01;
  EXPECT_NEAR(samples.observable_area_m2(), area - 0.02 - 0.01, 0.01 * area);
}

TEST(SurfaceSampler, GluedCoveredAndSunkFacesAreNotObservable) {
  Scene scene = empty_scene();
  const Shape a = box({0.2, 0.2, 0.2}, {0, 0, 0.1});           // z in [0, 0.2], floating
  const Shape b = box({0.1, 0.1, 0.1}, {0, 0, 0.25});          // standing on a's top
  const Shape c = box({0.1, 0.05, 0.05}, {0.1, 0, 0.1});       // half sunk into a's +x face
  scene.objects = {a, b, c};
  const World world(scene);
  const SurfaceSamples samples = sample_object_surfaces(scene, world);
  // Expected: hidden if the point, pushed a hair outward, is inside another box (glued or
  // sunk); points within kMargin (along the surface) of the border of a hidden region are
  // skipped, where the answer hangs on rounding.
  constexpr double kMargin = 5e-4;
  const auto hidden_at = [&](const Eigen::Vector3d& q, int self) {
    for (int j = 0; j < 3; ++j)
      if (j != self && inside(scene.objects[j], q, 0.0)) return true;
    return false;
  };
  std::size_t checked = 0, hidden = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector3d p = samples.p_W.col(i);
    const Eigen::Vector3d n = samples.normal_W.col(i);
    const int k = samples.object_index[i];
    const Eigen::Vector3d q = p + 1e-5 * n;
    const bool expect_hidden = hidden_at(q, k);
    const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
    bool ambiguous = false;
    const Eigen::Vector3d d1 = (t1 + t2).normalized(), d2 = (t1 - t2).normalized();
    for (const Eigen::Vector3d& t : std::vector<Eigen::Vector3d>{t1, -t1, t2, -t2, d1, -d1, d2, -d2})
      if (hidden_at(q + kMargin * t, k) != expect_hidden) ambiguous = true;
    if (ambiguous) continue;
    ++checked;
    hidden += expect_hidden ? 1 : 0;
    EXPECT_EQ(samples.observable[i], expect_hidden ? 0 : 1) << k << " at " << p.transpose();
  }
  EXPECT_GT(checked, 0.95 * samples.size());
  // Hidden: b's bottom and a's top under b (0.01 m^2 each), c's part inside a (its inner end,
  // 0.0025 m^2, and half of its four sides, 0.01 m^2) and a's +x face inside c (0.0025 m^2).
  const double hidden_area = 0.01 + 0.01 + (2 * 0.05 * 0.05 + 2 * 0.05 * 0.05 + 0.0025) + 0.0025;
  EXPECT_NEAR(static_cast<double>(samples.size() - samples.num_observable) / samples.size() * samples.area_m2,
              hidden_area, 0.03 * hidden_area);
  EXPECT_GT(hidden, 1000u);
}

TEST(SurfaceSampler, OnlyTheObjectBoxIsObservable) {
  Scene scene = empty_scene();
  scene.objects.push_back(sphere(0.1, {0, 0, 0}));
  scene.object_bbox.min << -1, -1, 0.0;  // the upper half of the sphere only
  scene.object_bbox.max << 1, 1, 1;
  const World world(scene);
  const SurfaceSamples samples = sample_object_surfaces(scene, world);
  for (std::size_t i = 0; i < samples.size(); ++i)
    EXPECT_EQ(samples.observable[i], samples.p_W(2, i) >= 0.0 ? 1 : 0);
  EXPECT_NEAR(samples.observable_area_m2(), 2 * kPi * 0.01, 0.02 * 2 * kPi * 0.01);
}

TEST(SurfaceSampler, MeshesAreSeenFromEitherSide) {
  // An open sheet (two triangles, wound with the normal down) lying on a floor, so that only
  // its upper side can be seen, and a floating closed cube wound inside out: both are wholly
  // observable.
  const auto dir = std::filesystem::temp_directory_path() / "insitu_evaluate_test";
  std::filesystem::create_directories(dir);
  TriangleMesh sheet;
  sheet.vertices.resize(3, 4);
  sheet.vertices << 0, 1, 1, 0, 0, 0, 1, 1, 0, 0, 0, 0;
  sheet.triangles.resize(3, 2);
  sheet.triangles << 0, 0, 2, 3, 1, 2;  // (0,2,1) and (0,3,2): clockwise from above
  write_ply_mesh(dir / "sheet.ply", sheet);
  TriangleMesh cube;
  cube.vertices.resize(3, 8);
  for (int i = 0; i < 8; ++i) cube.vertices.col(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  const int faces[12][3] = {{0, 3, 2}, {0, 1, 3}, {4, 7, 5}, {4, 6, 7}, {0, 5, 1}, {0, 4, 5},
                            {2, 7, 6}, {2, 3, 7}, {0, 6, 4}, {0, 2, 6}, {1, 7, 3}, {1, 5, 7}};
  cube.triangles.resize(3, 12);
  for (int t = 0; t < 12; ++t) cube.triangles.col(t) << faces[t][0], faces[t][1], faces[t][2];
  write_ply_mesh(dir / "cube_inside_out.ply", cube);

  Scene scene = empty_scene();
  scene.obstacles.push_back(box({0.6, 0.6, 0.02}, {0.1, 0.1, -0.01}));  // under the sheet only
  scene.objects.push_back(mesh_shape(dir / "sheet.ply", 0.2));
  Pose X = Pose::Identity();
  X.translation() << 1, 0, 0;
  scene.objects.push_back(mesh_shape(dir / "cube_inside_out.ply", 0.2, X));
  const World world(scene);
  const SurfaceSamples samples = sample_object_surfaces(scene, world);
  EXPECT_NEAR(samples.area_m2, 0.04 + 6 * 0.04, 1e-7);  // the mesh is scaled in float
  EXPECT_EQ(samples.num_observable, samples.size());
  std::filesystem::remove_all(dir);
}

// A box, a sphere, a cylinder and the bundled mug, on a floor.
Scene mixed_scene() {
  Scene scene = empty_scene();
  scene.obstacles.push_back(box({3, 3, 0.02}, {0, 0, -0.01}));
  scene.objects.push_back(box({0.2, 0.1, 0.05}, {0.1, 0.2, 0.025}));
  scene.objects.push_back(sphere(0.06, {-0.2, 0.0, 0.3}));
  Pose X = Pose::Identity();
  X.translation() << 0.3, -0.2, 0.1;
  scene.objects.push_back(cylinder(0.04, 0.2, X));
  Pose X_mug = Pose::Identity();
  X_mug.translation() << -0.3, -0.3, 0.0;
  scene.objects.push_back(mesh_shape(std::filesystem::path(INSITU_DATASETS_DIR) / "meshes" / "mug.ply", 1.0, X_mug));
  return scene;
}

TEST(Evaluate, TheTrueSurfaceScoresFullCoverageAndZeroError) {
  const Scene scene = mixed_scene();
  const World world(scene);
  // The model: a denser, independent sampling of the same surfaces.
  const SurfaceSamples truth = sample_object_surfaces(scene, world, dense(1e6, 99));
  ModelEvaluator evaluator(scene, world);
  const Evaluation e = evaluator.evaluate(points_of(truth.p_W));
  EXPECT_GT(e.observable_samples, 10000u);
  EXPECT_LT(e.observable_samples, e.surface_samples);  // the bottoms on the floor
  EXPECT_EQ(e.coverage, 1.0);
  EXPECT_LT(e.accuracy_mean_m, kFloatRoundingM);
  EXPECT_LT(e.accuracy_p95_m, kFloatRoundingM);
  EXPECT_LT(e.accuracy_max_m, kFloatRoundingM);
  EXPECT_EQ(e.precision, 1.0);
  EXPECT_EQ(e.model_points, truth.size());
  EXPECT_EQ(e.covered_samples, e.observable_samples);
  EXPECT_NEAR(e.surface_area_m2, truth.area_m2, 1e-12);

  // The one-off function agrees with the evaluator (same default sampling).
  const Evaluation once = evaluate_model(scene, points_of(truth.p_W), 0.005);
  EXPECT_EQ(once.coverage, e.coverage);
  EXPECT_EQ(once.observable_samples, e.observable_samples);
  EXPECT_EQ(once.accuracy_mean_m, e.accuracy_mean_m);
}

TEST(Evaluate, PartOfABoxGivesTheAnalyticFraction) {
  // A floating box a x b x c (x, y, z) modelled on its +z and +x faces only, densely (a 1 mm
  // grid). An uncovered face's points within the tolerance of a covered face's edge count too:
  // strips of width tol along the 4 covered/uncovered edges of -z, -x and +y, -y (on +y and -y
  // the two strips overlap in a tol x tol corner).
  const double a = 0.3, b = 0.2, c = 0.1, tol = 0.005;
  Scene scene = empty_scene();
  scene.objects.push_back(box({a, b, c}, {0, 0, 0}));
  const World world(scene);
  std::vector<Eigen::Vector3d> model;
  constexpr double kStepM = 0.001;
  for (double x = -a / 2 + kStepM / 2; x < a / 2; x += kStepM)
    for (double y = -b / 2 + kStepM / 2; y < b / 2; y += kStepM) model.emplace_back(x, y, c / 2);
  for (double y = -b / 2 + kStepM / 2; y < b / 2; y += kStepM)
    for (double z = -c / 2 + kStepM / 2; z < c / 2; z += kStepM) model.emplace_back(a / 2, y, z);
  Eigen::Matrix3Xd p(3, static_cast<Eigen::Index>(model.size()));
  for (std::size_t i = 0; i < model.size(); ++i) p.col(static_cast<Eigen::Index>(i)) = model[i];

  EvaluateConfig config;
  config.tolerance_m = tol;
  config.sampling.samples_per_m2 = 2e6;  // 440k samples: binomial sigma 0.0008
  ModelEvaluator evaluator(scene, world, config);
  const Evaluation e = evaluator.evaluate(points_of(p));
  const double total = 2 * (a * b + b * c + a * c);
  const double covered = a * b + b * c + tol * (b + b) + 2 * (tol * (a + c) - tol * tol);
  RecordProperty("coverage", std::to_string(e.coverage));
  RecordProperty("analytic", std::to_string(covered / total));
  EXPECT_NEAR(e.coverage, covered / total, 0.004);
  EXPECT_EQ(e.observable_samples, e.surface_samples);
  EXPECT_NEAR(e.observable_area_m2, total, 1e-12);
  // Without the strips it would be (ab + bc) / total = 0.364; with them 0.391.
  EXPECT_GT(e.coverage, (a * b + b * c) / total + 0.02);
}

TEST(Evaluate, PointsThreeMillimetresOffTheSurfaceAreThreeMillimetresAccurate) {
  // Convex shapes: a point moved outward along the normal by d is at distance d exactly.
  Scene scene = empty_scene();
  scene.objects.push_back(box({0.2, 0.1, 0.05}, {0, 0, 0}));
  scene.objects.push_back(sphere(0.08, {0.5, 0, 0}));
  const World world(scene);
  const SurfaceSamples truth = sample_object_surfaces(scene, world, dense(1e6, 5));
  constexpr double kOffsetM = 0.003;
  const PointSet model = points_of(truth.p_W + kOffsetM * truth.normal_W);

  EvaluateConfig config;
  config.tolerance_m = 0.005;
  ModelEvaluator evaluator(scene, world, config);
  const Evaluation e = evaluator.evaluate(model);
  EXPECT_NEAR(e.accuracy_mean_m, kOffsetM, kFloatRoundingM);
  EXPECT_NEAR(e.accuracy_p95_m, kOffsetM, kFloatRoundingM);
  EXPECT_NEAR(e.accuracy_max_m, kOffsetM, kFloatRoundingM);
  EXPECT_EQ(e.precision, 1.0);
  EXPECT_GT(e.coverage, 0.999);  // 3 mm off, with neighbours within 4 mm along the surface

  config.tolerance_m = 0.002;  // below the offset: nothing covered, nothing precise
  ModelEvaluator strict(scene, world, config);
  const Evaluation s = strict.evaluate(model);
  EXPECT_EQ(s.coverage, 0.0);
  EXPECT_EQ(s.precision, 0.0);
  EXPECT_NEAR(s.accuracy_mean_m, kOffsetM, kFloatRoundingM);
}

TEST(Evaluate, EmptyModelAndJson) {
  Scene scene = empty_scene();
  scene.objects.push_back(sphere(0.1, {0, 0, 0}));
  const Evaluation e = evaluate_model(scene, PointSet{}, 0.005);
  EXPECT_EQ(e.coverage, 0.0);
  EXPECT_TRUE(std::isnan(e.accuracy_mean_m));
  const nlohmann::json j = to_json(e);
  EXPECT_EQ(j.at("coverage").get<double>(), 0.0);
  EXPECT_TRUE(j.at("accuracy_mean_m").is_null());
  EXPECT_EQ(j.at("tolerance_m").get<double>(), 0.005);
  for (const char* key : {"accuracy_p95_m", "precision", "model_points", "observable_samples",
                          "surface_samples", "covered_samples", "observable_area_m2", "surface_area_m2"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_THROW(evaluate_model(scene, PointSet{}, 0.0), std::invalid_argument);
}

TEST(Evaluate, SameResultAtAnyThreadCount) {
  const Scene scene = mixed_scene();
  const World world(scene);
  const SurfaceSamples truth = sample_object_surfaces(scene, world, dense(3e4, 7));
  // A noisy model: 2 mm Gaussian noise, so distances and coverage are not trivial.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0.0, 0.002);
  Eigen::Matrix3Xd p = truth.p_W;
  for (Eigen::Index i = 0; i < p.cols(); ++i) p.col(i) += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  ModelEvaluator one(scene, world, {}, Parallelism{1});
  ModelEvaluator four(scene, world, {}, Parallelism{4});
  EXPECT_EQ(one.samples().observable, four.samples().observable);
  const Evaluation a = one.evaluate(points_of(p)), b = four.evaluate(points_of(p));
  EXPECT_EQ(to_json(a).dump(), to_json(b).dump());
  EXPECT_GT(a.coverage, 0.3);
  EXPECT_LT(a.coverage, 1.0);
  // 3-D Gaussian noise: the distance to a plane is |N(0, sigma)|, mean sigma sqrt(2 / pi).
  EXPECT_NEAR(a.accuracy_mean_m, 0.002 * std::sqrt(2.0 / kPi), 0.0003);
}

TEST(Evaluate, BundledScenesModelledByTheirOwnSurfaces) {
  for (const char* name : {"chair", "mug", "table"}) {
    const Scene scene = load_scene(std::filesystem::path(INSITU_DATASETS_DIR) / "scenes" / (std::string(name) + ".json"));
    const World world(scene);
    const SurfaceSamples truth = sample_object_surfaces(scene, world, dense(1e6, 42));
    const Evaluation e = evaluate_model(scene, points_of(truth.p_W), 0.005);
    EXPECT_GT(e.coverage, 0.999) << name;
    EXPECT_LT(e.accuracy_mean_m, kFloatRoundingM) << name;
    EXPECT_GT(e.observable_area_m2, 0.5 * e.surface_area_m2) << name;
    EXPECT_LT(e.observable_area_m2, e.surface_area_m2) << name;
  }
}

}  // namespace
}  // namespace insitu
