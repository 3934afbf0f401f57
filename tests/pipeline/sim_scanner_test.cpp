// The simulated scanner against independent analytic truth. Every expected range is computed
// here from the contract §5 formula (re-derived below, not through pixel_ray_S) and the
// textbook ray-plane, ray-sphere, ray-cylinder and ray-box (slab) intersections, in the scanner
// frame S; the shapes are posed in the world through a non-trivial scanner pose X_WS.

#include "pipeline/sim/sim_scanner.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace insitu {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Ranges are stored as float: a few ulps at up to 3 m.
constexpr double kFloatRangeM = 1e-6;  // 1 um
// Pixels whose truth lies this close to a decision boundary (range gate, breakdown angle,
// silhouette) are not judged: either answer is right.
constexpr double kBoundaryEps = 1e-7;

ScannerConfig test_config() {
  ScannerConfig c;
  c.width = 64;   // unequal sides catch a row/column mix-up
  c.height = 48;
  c.fov_rad = deg_to_rad(50.0);
  c.min_range_m = 0.05;
  c.max_range_m = 3.0;
  c.noise_sigma_m = 0.0;
  c.breakdown_angle_rad = deg_to_rad(70.0);
  return c;
}

// Contract §5, written out again: u, v in (-1, 1), alpha = u fov/2, beta = v fov/2.
Eigen::Vector3d ray_S(const ScannerConfig& c, int row, int col) {
  const double u = (2.0 * col + 1.0) / c.width - 1.0;
  const double v = (2.0 * row + 1.0) / c.height - 1.0;
  const double alpha = u * c.fov_rad / 2.0, beta = v * c.fov_rad / 2.0;
  return Eigen::Vector3d(std::sin(alpha) * std::cos(beta), std::sin(beta), std::cos(alpha) * std::cos(beta));
}

// A generic scanner pose, so that the world transform is exercised.
Pose scanner_pose() {
  Pose X = pose_from_xyz_rpy_deg({0.4, -0.3, 0.8}, {12.0, -20.0, 35.0});
  return X;
}

// The truth for one pixel in S: nearest surface distance (inf: none) and the cosine of the
// incidence angle there; `ambiguous` if the ray grazes an edge of the shape.
struct Truth {
  double t = kInf;
  double cos_incidence = 1.0;
  bool ambiguous = false;
};

// What the scanner must report for this truth, or nullopt if the pixel is on a boundary.
std::optional<double> expected_range(const Truth& truth, const ScannerConfig& c) {
  if (truth.ambiguous) return std::nullopt;
  if (std::isinf(truth.t)) return kInf;
  if (std::abs(truth.t - c.max_range_m) < kBoundaryEps || std::abs(truth.t - c.min_range_m) < kBoundaryEps ||
      std::abs(truth.cos_incidence - std::cos(c.breakdown_angle_rad)) < kBoundaryEps) {
    return std::nullopt;
  }
  if (truth.t > c.max_range_m) return kInf;
  if (truth.t < c.min_range_m) return 0.0;
  if (truth.cos_incidence < std::cos(c.breakdown_angle_rad)) return 0.0;
  return truth.t;
}

// Plane through p0 with unit normal n (any side), origin at 0.
Truth ray_plane(const Eigen::Vector3d& d, const Eigen::Vector3d& p0, const Eigen::Vector3d& n) {
  Truth tr;
  const double denom = n.dot(d);
  if (denom == 0.0) return tr;
  const double t = n.dot(p0) / denom;
  if (t > 0) { tr.t = t; tr.cos_incidence = std::abs(denom); }
  return tr;
}

Truth ray_sphere(const Eigen::Vector3d& d, const Eigen::Vector3d& c, double r) {
  Truth tr;
  const double b = d.dot(c), disc = b * b - (c.squaredNorm() - r * r);
  if (disc < 0) return tr;
  tr.ambiguous = disc < 1e-9;
  tr.t = b - std::sqrt(disc);
  tr.cos_incidence = std::abs(((tr.t * d - c) / r).dot(d));
  return tr;
}

// Capped cylinder with centre c, unit axis a, radius r, height h.
Truth ray_cylinder(const Eigen::Vector3d& d, const Eigen::Vector3d& c, const Eigen::Vector3d& a, double r, double h) {
  Truth tr;
  // Side: |(t d - c) - ((t d - c).a) a|^2 = r^2, i.e. |t d_p - c_p|^2 = r^2 with p the part
  // perpendicular to the axis.
  const Eigen::Vector3d dp = d - d.dot(a) * a, cp = c - c.dot(a) * a;
  const double A = dp.squaredNorm(), B = -2.0 * dp.dot(cp), C = cp.squaredNorm() - r * r;
  const double disc = B * B - 4 * A * C;
  if (A > 0 && disc >= 0) {
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    const double along = (t * d - c).dot(a);
    if (t > 0 && std::abs(along) <= h / 2) {
      tr.t = t;
      const Eigen::Vector3d radial = (t * d - c) - along * a;
      tr.cos_incidence = std::abs(radial.normalized().dot(d));
      tr.ambiguous = std::abs(std::abs(along) - h / 2) < 1e-6 || disc < 1e-9;
    }
  }
  for (double s : {-1.0, 1.0}) {
    const Eigen::Vector3d cap = c + s * (h / 2) * a;
    const Truth plane = ray_plane(d, cap, a);
    if (plane.t < tr.t) {
      const double rho = (plane.t * d - cap).norm();
      if (rho <= r) {
        tr = plane;
        tr.ambiguous = std::abs(rho - r) < 1e-6;
      }
    }
  }
  return tr;
}

// Box of half-extents e posed by X_SB (box frame in S): the slab method.
Truth ray_box(const Eigen::Vector3d& d_S, const Pose& X_SB, const Eigen::Vector3d& e) {
  Truth tr;
  const Eigen::Vector3d o = X_SB.inverse() * Eigen::Vector3d::Zero();
  const Eigen::Vector3d d = X_SB.linear().transpose() * d_S;
  double t_enter = -kInf, t_exit = kInf, second = -kInf;
  int enter_axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) {
      if (std::abs(o[k]) > e[k]) return tr;
      continue;
    }
    const double t1 = (-e[k] - o[k]) / d[k], t2 = (e[k] - o[k]) / d[k];
    const double lo = std::min(t1, t2), hi = std::max(t1, t2);
    if (lo > t_enter) { second = t_enter; t_enter = lo; enter_axis = k; }
    else second = std::max(second, lo);
    t_exit = std::min(t_exit, hi);
  }
  if (t_enter > t_exit || t_enter <= 0) return tr;
  tr.t = t_enter;
  tr.cos_incidence = std::abs(d[enter_axis]);
  // Near an edge (two slabs entered at nearly the same t) or a silhouette (enter ~ exit).
  tr.ambiguous = t_enter - second < 1e-7 || t_exit - t_enter < 1e-7;
  return tr;
}

Shape box_shape(const Eigen::Vector3d& size, const Pose& X_WO) {
  Shape s;
  s.kind = Shape::Kind::kBox;
  s.box_size_m = size;
  s.X_WO = X_WO;
  return s;
}

// A thin, wide box whose face nearest the scanner is the plane through p0_S with unit normal
// n_S (pointing back at the scanner), both in S.
Shape plane_shape(const Pose& X_WS, const Eigen::Vector3d& p0_S, const Eigen::Vector3d& n_S) {
  const double thickness = 0.02;
  Pose X_SO = Pose::Identity();
  // Local z along -n, so the box's -z face (outward normal n) faces the scanner.
  X_SO.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), -n_S).toRotationMatrix();
  X_SO.translation() = p0_S - 0.5 * thickness * n_S;
  return box_shape({40.0, 40.0, thickness}, X_WS * X_SO);
}

// Compares every judged pixel with the truth; returns how many were judged.
int compare(const RangeImage& image, const ScannerConfig& c, const std::function<Truth(const Eigen::Vector3d&)>& truth_of,
            double tolerance_m) {
  EXPECT_EQ(image.width, c.width);
  EXPECT_EQ(image.height, c.height);
  int judged = 0;
  for (int row = 0; row < c.height; ++row) {
    for (int col = 0; col < c.width; ++col) {
      const std::optional<double> expected = expected_range(truth_of(ray_S(c, row, col)), c);
      if (!expected) continue;
      ++judged;
      const float got = image.at(row, col);
      if (std::isinf(*expected)) {
        EXPECT_EQ(got, RangeImage::kBeyondRange) << "pixel " << row << ", " << col;
      } else if (*expected == 0.0) {
        EXPECT_EQ(got, RangeImage::kNoReturn) << "pixel " << row << ", " << col;
      } else {
        EXPECT_NEAR(got, *expected, tolerance_m) << "pixel " << row << ", " << col;
      }
    }
  }
  return judged;
}

struct Counts {
  int hits = 0, no_return = 0, beyond = 0;
};
Counts count(const RangeImage& image) {
  Counts n;
  for (float r : image.range_m) {
    if (RangeImage::is_hit(r)) ++n.hits;
    else if (r == RangeImage::kNoReturn) ++n.no_return;
    else if (r == RangeImage::kBeyondRange) ++n.beyond;
  }
  return n;
}

TEST(SimScannerTest, TiltedPlaneExactWithoutNoise) {
  const ScannerConfig c = test_config();
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d p0(0.0, 0.0, 1.2);
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, -1.0).normalized();  // tilted ~20 degrees
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, p0, n));
  const World world(scene);
  const SimScanner scanner(c, world);
  RangeImage image;
  scanner.scan(X_WS, 1, &image);
  const int judged = compare(image, c, [&](const Eigen::Vector3d& d) { return ray_plane(d, p0, n); }, kFloatRangeM);
  EXPECT_EQ(judged, c.width * c.height);
  EXPECT_EQ(count(image).hits, c.width * c.height);
}

TEST(SimScannerTest, TiltedPlaneWithinFourSigma) {
  ScannerConfig c = test_config();
  c.noise_sigma_m = 0.002;
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d p0(0.0, 0.0, 1.2);
  const Eigen::Vector3d n = Eigen::Vector3d(-0.25, 0.1, -1.0).normalized();
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, p0, n));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 42, &image);
  int beyond_4_sigma = 0;
  for (int row = 0; row < c.height; ++row) {
    for (int col = 0; col < c.width; ++col) {
      const double t = ray_plane(ray_S(c, row, col), p0, n).t;
      const double error = image.at(row, col) - t;
      EXPECT_LT(std::abs(error), 6.0 * c.noise_sigma_m);
      beyond_4_sigma += std::abs(error) > 4.0 * c.noise_sigma_m;
    }
  }
  // 3072 Gaussian samples: 0.2 expected beyond 4 sigma.
  EXPECT_LE(beyond_4_sigma, 2);
}

TEST(SimScannerTest, Sphere) {
  ScannerConfig c = test_config();
  c.breakdown_angle_rad = deg_to_rad(60.0);  // so that the rim gives no-returns
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d c_S(0.08, -0.05, 1.1);
  const double r = 0.35;
  Scene scene;
  Shape s;
  s.kind = Shape::Kind::kSphere;
  s.radius_m = r;
  s.X_WO.translation() = X_WS * c_S;
  scene.objects.push_back(s);
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 1, &image);
  compare(image, c, [&](const Eigen::Vector3d& d) { return ray_sphere(d, c_S, r); }, kFloatRangeM);
  const Counts n = count(image);
  EXPECT_GT(n.hits, 200);
  EXPECT_GT(n.no_return, 20);  // the grazing rim
  EXPECT_GT(n.beyond, 200);    // around it
}

TEST(SimScannerTest, TiltedCylinderSideAndCap) {
  const ScannerConfig c = test_config();
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d c_S(-0.05, 0.04, 1.0);
  const Eigen::Vector3d axis_S = Eigen::Vector3d(0.2, -0.9, -0.6).normalized();  // the -y cap faces the scanner
  const double r = 0.2, h = 0.45;
  Scene scene;
  Shape s;
  s.kind = Shape::Kind::kCylinder;
  s.radius_m = r;
  s.height_m = h;
  Pose X_SO = Pose::Identity();
  X_SO.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis_S).toRotationMatrix();
  X_SO.translation() = c_S;
  s.X_WO = X_WS * X_SO;
  scene.objects.push_back(s);
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 1, &image);
  int cap_pixels = 0, side_pixels = 0;
  compare(image, c, [&](const Eigen::Vector3d& d) {
    const Truth t = ray_cylinder(d, c_S, axis_S, r, h);
    if (std::isfinite(t.t)) {
      const double along = (t.t * d - c_S).dot(axis_S);
      (std::abs(std::abs(along) - h / 2) < 1e-9 ? cap_pixels : side_pixels)++;
    }
    return t;
  }, kFloatRangeM);
  EXPECT_GT(cap_pixels, 50);
  EXPECT_GT(side_pixels, 50);
}

TEST(SimScannerTest, BeyondMaxRangeIsInfinity) {
  const ScannerConfig c = test_config();
  const Pose X_WS = scanner_pose();
  // A plane at 5 m: every pixel beyond range.
  {
    Scene scene;
    scene.obstacles.push_back(plane_shape(X_WS, {0, 0, 5.0}, -Eigen::Vector3d::UnitZ()));
    const World world(scene);
    RangeImage image;
    SimScanner(c, world).scan(X_WS, 1, &image);
    EXPECT_EQ(count(image).beyond, c.width * c.height);
  }
  // A plane tilted so that it crosses max range inside the image.
  const Eigen::Vector3d p0(0, 0, 2.9), n = Eigen::Vector3d(0.0, -0.5, -1.0).normalized();
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, p0, n));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 1, &image);
  compare(image, c, [&](const Eigen::Vector3d& d) { return ray_plane(d, p0, n); }, kFloatRangeM);
  const Counts k = count(image);
  EXPECT_GT(k.hits, 300);
  EXPECT_GT(k.beyond, 300);
  // An empty world: nothing anywhere.
  const World empty(Scene{});
  SimScanner(c, empty).scan(X_WS, 1, &image);
  EXPECT_EQ(count(image).beyond, c.width * c.height);
}

TEST(SimScannerTest, BreakdownAngle) {
  ScannerConfig c = test_config();
  c.breakdown_angle_rad = deg_to_rad(60.0);
  const Pose X_WS = scanner_pose();
  // Tilted 55 degrees about the x axis: across the 50 degree field of view the incidence
  // runs from about 30 to 80 degrees, so the breakdown line crosses the image.
  const double tilt = deg_to_rad(55.0);
  const Eigen::Vector3d p0(0, 0, 1.0), n(0.0, std::sin(tilt), -std::cos(tilt));
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, p0, n));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 1, &image);
  int expected_no_return = 0;
  for (int row = 0; row < c.height; ++row) {
    for (int col = 0; col < c.width; ++col) {
      const Truth t = ray_plane(ray_S(c, row, col), p0, n);
      const auto e = expected_range(t, c);
      expected_no_return += e && *e == 0.0;
    }
  }
  compare(image, c, [&](const Eigen::Vector3d& d) { return ray_plane(d, p0, n); }, kFloatRangeM);
  EXPECT_GT(expected_no_return, 200);
  EXPECT_EQ(count(image).no_return, expected_no_return);
}

TEST(SimScannerTest, MinRangeAndNearOcclusion) {
  ScannerConfig c = test_config();
  c.min_range_m = 0.5;
  const Pose X_WS = scanner_pose();
  // A plane tilted across the min range.
  const Eigen::Vector3d p0(0, 0, 0.5), n = Eigen::Vector3d(-0.6, 0.0, -1.0).normalized();
  {
    Scene scene;
    scene.obstacles.push_back(plane_shape(X_WS, p0, n));
    const World world(scene);
    RangeImage image;
    SimScanner(c, world).scan(X_WS, 1, &image);
    compare(image, c, [&](const Eigen::Vector3d& d) { return ray_plane(d, p0, n); }, kFloatRangeM);
    const Counts k = count(image);
    EXPECT_GT(k.hits, 300);
    EXPECT_GT(k.no_return, 300);
  }
  // A small box nearer than min range in front of a wall at 1 m hides the wall: no-returns,
  // not the wall's range.
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, {0, 0, 1.0}, -Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d e(0.05, 0.05, 0.05);
  const Pose X_SB = Pose(Eigen::Translation3d(0.0, 0.0, 0.3));
  scene.objects.push_back(box_shape(2.0 * e, X_WS * X_SB));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 1, &image);
  compare(image, c, [&](const Eigen::Vector3d& d) {
    const Truth near = ray_box(d, X_SB, e);
    return std::isfinite(near.t) || near.ambiguous ? near : ray_plane(d, {0, 0, 1.0}, -Eigen::Vector3d::UnitZ());
  }, kFloatRangeM);
  EXPECT_GT(count(image).no_return, 50);
}

TEST(SimScannerTest, NoiseIsClampedToTheRangeInterval) {
  ScannerConfig c = test_config();
  c.noise_sigma_m = 0.02;
  const Pose X_WS = scanner_pose();
  Scene scene;
  // Perpendicular wall just inside max range (3 m at the centre, nearer than 3 m nowhere... the
  // corners are farther): the noise pushes many returns past 3 m, which must clamp to 3 m.
  scene.obstacles.push_back(plane_shape(X_WS, {0, 0, 2.99}, -Eigen::Vector3d::UnitZ()));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 5, &image);
  int at_max = 0;
  for (int row = 0; row < c.height; ++row) {
    for (int col = 0; col < c.width; ++col) {
      const double t = ray_plane(ray_S(c, row, col), {0, 0, 2.99}, -Eigen::Vector3d::UnitZ()).t;
      const float got = image.at(row, col);
      if (t > c.max_range_m) {
        EXPECT_EQ(got, RangeImage::kBeyondRange);
      } else {
        ASSERT_TRUE(RangeImage::is_hit(got));
        EXPECT_LE(got, static_cast<float>(c.max_range_m));
        at_max += got == static_cast<float>(c.max_range_m);
      }
    }
  }
  EXPECT_GT(at_max, 10);
}

TEST(SimScannerTest, SeedDeterminesNoise) {
  ScannerConfig c = test_config();
  c.noise_sigma_m = 0.001;
  const Pose X_WS = scanner_pose();
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, {0, 0, 1.0}, Eigen::Vector3d(0.1, 0.1, -1).normalized()));
  const World world(scene);
  const SimScanner scanner(c, world);
  RangeImage a, b, other;
  scanner.scan(X_WS, 17, &a);
  scanner.scan(X_WS, 17, &b);
  scanner.scan(X_WS, 18, &other);
  EXPECT_EQ(a.range_m, b.range_m);
  int differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differ += a.range_m[i] != other.range_m[i];
  EXPECT_GT(differ, static_cast<int>(0.99 * a.size()));
}

TEST(SimScannerTest, NoiseStatistics) {
  ScannerConfig c = test_config();
  c.width = 128;
  c.height = 96;
  c.noise_sigma_m = 0.01;
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d p0(0, 0, 1.5), n = -Eigen::Vector3d::UnitZ();
  Scene scene;
  scene.obstacles.push_back(plane_shape(X_WS, p0, n));
  const World world(scene);
  RangeImage image;
  SimScanner(c, world).scan(X_WS, 2024, &image);
  std::vector<double> e;
  for (int row = 0; row < c.height; ++row) {
    for (int col = 0; col < c.width; ++col) {
      e.push_back((image.at(row, col) - ray_plane(ray_S(c, row, col), p0, n).t) / c.noise_sigma_m);
    }
  }
  const double N = static_cast<double>(e.size());
  double mean = 0, var = 0, within_1 = 0, within_2 = 0, lag1 = 0;
  for (double x : e) mean += x / N;
  for (std::size_t i = 0; i < e.size(); ++i) {
    var += (e[i] - mean) * (e[i] - mean) / (N - 1);
    within_1 += std::abs(e[i]) < 1.0;
    within_2 += std::abs(e[i]) < 2.0;
    if (i + 1 < e.size()) lag1 += (e[i] - mean) * (e[i + 1] - mean);
  }
  lag1 /= (N - 1) * var;
  // N = 12288: the standard errors are 1/sqrt(N) = 0.009 for the mean, 0.0064 for the
  // standard deviation, 0.0042 for the fraction within 1 sigma, 0.009 for the correlation.
  EXPECT_NEAR(mean, 0.0, 0.04);
  EXPECT_NEAR(std::sqrt(var), 1.0, 0.03);
  EXPECT_NEAR(within_1 / N, 0.6827, 0.02);
  EXPECT_NEAR(within_2 / N, 0.9545, 0.01);
  EXPECT_NEAR(lag1, 0.0, 0.04);  // neighbouring pixels independent
}

TEST(CounterNormalTest, DistributionMatchesTheStandardNormal) {
  // One million draws against the normal CDF Phi(x) = erfc(-x / sqrt 2) / 2 and its moments.
  const int n = 1000000;
  const std::vector<double> edges = {-4.0, -3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0, 3.5, 4.0};
  std::vector<int> below(edges.size(), 0);
  double m1 = 0, m2 = 0, m3 = 0, m4 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = counter_normal(0x1234567890ABCDEFull, static_cast<std::uint64_t>(i));
    m1 += z; m2 += z * z; m3 += z * z * z; m4 += z * z * z * z;
    for (std::size_t k = 0; k < edges.size(); ++k) below[k] += z < edges[k];
  }
  m1 /= n; m2 /= n; m3 /= n; m4 /= n;
  EXPECT_NEAR(m1, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(m2, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(m3, 0.0, 5.0 * std::sqrt(15.0 / n));
  EXPECT_NEAR(m4, 3.0, 5.0 * std::sqrt(96.0 / n));
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const double p = 0.5 * std::erfc(-edges[k] / std::sqrt(2.0));
    const double sd = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(static_cast<double>(below[k]) / n, p, 5.0 * sd + 1e-6) << "P(z < " << edges[k] << ")";
  }
  // Pure function of its arguments.
  EXPECT_EQ(counter_normal(5, 77), counter_normal(5, 77));
  EXPECT_NE(counter_normal(5, 77), counter_normal(6, 77));
  EXPECT_NE(counter_normal(5, 77), counter_normal(5, 78));
}

// A chair-like scene with every kind of shape, with noise.
Scene mixed_scene(const std::filesystem::path& mesh_file) {
  Scene scene;
  scene.obstacles.push_back(box_shape({3, 3, 0.05}, Pose(Eigen::Translation3d(0, 0, -0.025))));
  scene.objects.push_back(box_shape({0.4, 0.4, 0.04}, Pose(Eigen::Translation3d(0, 0, 0.45))));
  for (double x : {-0.18, 0.18}) {
    for (double y : {-0.18, 0.18}) {
      scene.objects.push_back(box_shape({0.04, 0.04, 0.43}, Pose(Eigen::Translation3d(x, y, 0.215))));
    }
  }
  Shape ball;
  ball.kind = Shape::Kind::kSphere;
  ball.radius_m = 0.1;
  ball.X_WO.translation() << 0.5, 0.2, 0.1;
  scene.obstacles.push_back(ball);
  Shape can;
  can.kind = Shape::Kind::kCylinder;
  can.radius_m = 0.06;
  can.height_m = 0.3;
  can.X_WO.translation() << -0.4, 0.3, 0.15;
  scene.obstacles.push_back(can);
  if (!mesh_file.empty()) {
    const Shape mesh = mesh_shape(mesh_file, 0.2, pose_from_xyz_rpy_deg({0.3, -0.4, 0.1}, {0, 0, 30}));
    scene.obstacles.push_back(mesh);
  }
  return scene;
}

class SimScannerFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("insitu_sim_scanner_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // The unit cube [-0.5, 0.5]^3 as an OFF file, faces counter-clockwise from outside.
  std::filesystem::path write_cube_off() {
    const std::filesystem::path p = dir_ / "cube.off";
    std::ofstream out(p);
    out << "OFF\n8 6 0\n";
    for (int i = 0; i < 8; ++i) out << (i & 1) - 0.5 << " " << ((i >> 1) & 1) - 0.5 << " " << ((i >> 2) & 1) - 0.5 << "\n";
    out << "4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
    return p;
  }
  std::filesystem::path dir_;
};

TEST_F(SimScannerFileTest, MeshCubeGivesTheAnalyticBoxRanges) {
  ScannerConfig c = test_config();
  c.breakdown_angle_rad = deg_to_rad(80.0);
  const Pose X_WS = scanner_pose();
  const Eigen::Vector3d size(0.4, 0.3, 0.5);
  Pose X_SB = pose_from_xyz_rpy_deg({0.05, -0.03, 1.0}, {25, 35, -10});  // three faces in view
  // The mesh is the unit cube scaled by 0.4; for the other extents the box shape is used.
  const Shape mesh = mesh_shape(write_cube_off(), 0.4, X_WS * X_SB);
  for (const bool as_mesh : {true, false}) {
    SCOPED_TRACE(as_mesh ? "mesh" : "box");
    Scene scene;
    const Eigen::Vector3d e = as_mesh ? Eigen::Vector3d(0.2, 0.2, 0.2) : Eigen::Vector3d(0.5 * size);
    if (as_mesh) scene.objects.push_back(mesh);
    else scene.objects.push_back(box_shape(size, X_WS * X_SB));
    const World world(scene);
    RangeImage image;
    SimScanner(c, world).scan(X_WS, 1, &image);
    // Float vertices of the mesh: plane positions within ~3e-8 m.
    compare(image, c, [&](const Eigen::Vector3d& d) { return ray_box(d, X_SB, e); }, kFloatRangeM);
    const Counts k = count(image);
    EXPECT_GT(k.hits, 300);
    EXPECT_GT(k.beyond, 300);
  }
}

TEST_F(SimScannerFileTest, ParallelAndSerialAreIdentical) {
  ScannerConfig c = test_config();
  c.width = 96;
  c.height = 80;
  c.noise_sigma_m = 0.001;
  const World world(mixed_scene(write_cube_off()));
  const SimScanner scanner(c, world);
  Pose X_WS = Pose::Identity();
  X_WS.translation() << 0.9, -0.6, 1.1;
  X_WS.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(),
                                                     Eigen::Vector3d(-0.9, 0.6, -1.0).normalized())
                      .toRotationMatrix();
  RangeImage parallel, serial;
  for (std::uint64_t seed : {1u, 99u}) {
    scanner.scan(X_WS, seed, &parallel);
    scanner.scan_serial(X_WS, seed, &serial);
    EXPECT_EQ(parallel.range_m, serial.range_m);
  }
  const Counts k = count(parallel);
  EXPECT_GT(k.hits, 1000);  // the scene is in view
}

}  // namespace
}  // namespace insitu
