// The arm-versus-map status against independent truth: FCL (each non-free voxel an fcl::Box,
// each counted capsule an fcl::Capsule, the outside of the grid six slabs), a brute-force
// convex minimisation of the segment-to-box distance (ternary search), hand-placed tangent
// cases; and the fast kernels against the scalar reference.

#include "kernels/arm_map_check.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include <fcl/fcl.h>
#include <gtest/gtest.h>

#include "kernels/arm_geometry.h"

namespace insitu {
namespace {

// FCL's GJK (tolerance 1e-9) is good to ~1e-8 m (pipeline/sim/clearance.h); pairs whose
// segment-to-box distance is within this of the inflated radius are near-tangent: FCL cannot
// tell them, so the configuration is left out of the comparison (and counted).
constexpr double kFclTangentBand_m = 1e-7;
// The brute-force distance is exact to rounding; this band excludes tangencies from the
// kernel-versus-brute-force comparisons.
constexpr double kTangentBand_m = 1e-9;

RobotConfig ur10e() {
  RobotConfig robot;
  EXPECT_TRUE(robot_preset("ur10e", &robot));
  return robot;
}

Pose chair_mount() {
  Pose X_FS = Pose::Identity();
  X_FS.translation() = Eigen::Vector3d(0.0, 0.0, 0.05);
  return X_FS;
}

JointVector random_q(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-kPi, kPi);
  JointVector q;
  for (double& v : q) v = u(rng);
  return q;
}

std::array<Capsule, kNumArmCapsules> capsules_at(const RobotConfig& robot, const JointVector& q) {
  std::array<Capsule, kNumArmCapsules> c;
  arm_capsules(robot, chair_mount(), q, c.data());
  return c;
}

// --- Independent brute force ---------------------------------------------------------------

double point_box_distance_sq(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                             const Eigen::Vector3d& hi) {
  return (p - p.cwiseMax(lo).cwiseMin(hi)).squaredNorm();
}

// min over t of |a + t (b - a) - box|: convex in t, so a ternary search finds it.
double brute_segment_box_distance(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                  const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  auto f = [&](double t) { return point_box_distance_sq(a + t * (b - a), lo, hi); };
  double t0 = 0.0, t1 = 1.0;
  for (int it = 0; it < 200; ++it) {
    const double m1 = t0 + (t1 - t0) / 3.0, m2 = t1 - (t1 - t0) / 3.0;
    if (f(m1) < f(m2))
      t1 = m2;
    else
      t0 = m1;
  }
  return std::sqrt(std::min({f(0.0), f(1.0), f(0.5 * (t0 + t1))}));
}

double point_segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                              const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  const double t =
      d.squaredNorm() > 0 ? std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
  return (a + t * d - p).norm();
}

Eigen::Vector3d voxel_lo(const VoxelGrid& g, const Eigen::Vector3i& v) {
  return g.origin_W() + v.cast<double>() * g.resolution_m();
}
Eigen::Vector3d voxel_hi(const VoxelGrid& g, const Eigen::Vector3i& v) {
  return voxel_lo(g, v) + Eigen::Vector3d::Constant(g.resolution_m());
}

// Brute-force "met" of one voxel; sets *tangent when within kTangentBand_m of the radius.
bool brute_met(const VoxelGrid& g, const Capsule& c, double margin, const Eigen::Vector3i& v,
               bool* tangent) {
  const double r = c.radius_m + margin;
  const Eigen::Vector3d centre = g.center_W(v);
  // Far voxels by the triangle inequality (no minimisation needed).
  if (point_segment_distance(centre, c.a_W, c.b_W) > r + g.resolution_m() + 1e-6) return false;
  const double d = brute_segment_box_distance(c.a_W, c.b_W, voxel_lo(g, v), voxel_hi(g, v));
  if (std::abs(d - r) < kTangentBand_m) *tangent = true;
  return d <= r;
}

bool brute_leaves(const VoxelGrid& g, const Capsule& c, double margin, bool* tangent) {
  const double r = c.radius_m + margin;
  const Aabb box = g.box_W();
  bool leaves = false;
  for (int a = 0; a < 3; ++a) {
    const double lo = std::min(c.a_W[a], c.b_W[a]) - r, hi = std::max(c.a_W[a], c.b_W[a]) + r;
    if (std::abs(lo - box.min[a]) < kTangentBand_m || std::abs(hi - box.max[a]) < kTangentBand_m)
      *tangent = true;
    leaves = leaves || lo <= box.min[a] || hi >= box.max[a];
  }
  return leaves;
}

// The brute-force status by scanning every grid voxel; sets *tangent if any decision was
// within the band.
ConfigStatus brute_status(const VoxelGrid& g, const std::array<Capsule, kNumArmCapsules>& caps,
                          double margin, bool* tangent) {
  bool occupied = false, unknown = false;
  for (int c = 0; c < kNumArmCapsules; ++c) {
    if (c == kCapsuleShoulderColumn) continue;
    unknown = brute_leaves(g, caps[c], margin, tangent) || unknown;
    for (std::size_t i = 0; i < g.size(); ++i) {
      const std::uint8_t s = g.states()[i];
      if (s == VoxelGrid::kFree) continue;
      if (!brute_met(g, caps[c], margin, g.voxel_of_index(i), tangent)) continue;
      (s == VoxelGrid::kOccupied ? occupied : unknown) = true;
    }
  }
  return occupied ? ConfigStatus::kCollision
                  : (unknown ? ConfigStatus::kUnknown : ConfigStatus::kFree);
}

// --- FCL -----------------------------------------------------------------------------------

// FCL's view of a grid: every non-free voxel a box, plus six 20 m slabs for the outside.
struct FclMap {
  struct Item {
    std::shared_ptr<fcl::Boxd> box;
    fcl::Transform3d X = fcl::Transform3d::Identity();
    Eigen::Vector3d lo, hi;
    bool occupied = false;
  };
  std::vector<Item> items;

  explicit FclMap(const VoxelGrid& g) {
    const double res = g.resolution_m();
    for (std::size_t i = 0; i < g.size(); ++i) {
      const std::uint8_t s = g.states()[i];
      if (s == VoxelGrid::kFree) continue;
      const Eigen::Vector3i v = g.voxel_of_index(i);
      add(voxel_lo(g, v), voxel_hi(g, v), s == VoxelGrid::kOccupied);
      (void)res;
    }
    const Aabb box = g.box_W();
    const Eigen::Vector3d big = Eigen::Vector3d::Constant(20.0);
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d lo = box.min - big, hi = box.max + big;
      hi[a] = box.min[a];
      add(lo, hi, false);
      lo = box.min - big;
      hi = box.max + big;
      lo[a] = box.max[a];
      add(lo, hi, false);
    }
  }
  void add(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool occupied) {
    Item item;
    const Eigen::Vector3d size = hi - lo;
    item.box = std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z());
    item.X.translation() = 0.5 * (lo + hi);
    item.lo = lo;
    item.hi = hi;
    item.occupied = occupied;
    items.push_back(std::move(item));
  }

  // Status per FCL. Each capsule is given to FCL at HALF its inflated radius r: then the
  // segment-to-box distance is d_fcl + r/2 for separated pairs, and a pair FCL sees colliding
  // is far inside (distance < r/2), so one GJK distance per pair decides "met" (d <= r) and
  // measures the tangent band.
  ConfigStatus status(const std::array<Capsule, kNumArmCapsules>& caps, double margin,
                      bool* tangent) const {
    bool occupied = false, unknown = false;
    fcl::DistanceRequestd request;
    request.gjk_solver_type = fcl::GST_INDEP;
    request.distance_tolerance = 1e-9;
    for (int c = 0; c < kNumArmCapsules; ++c) {
      if (c == kCapsuleShoulderColumn) continue;
      const Capsule& cap = caps[c];
      const double r = cap.radius_m + margin;
      const Eigen::Vector3d axis = cap.b_W - cap.a_W;
      const double length = axis.norm();
      std::shared_ptr<fcl::CollisionGeometryd> geometry;
      fcl::Transform3d X = fcl::Transform3d::Identity();
      X.translation() = 0.5 * (cap.a_W + cap.b_W);
      if (length > 1e-9) {
        geometry = std::make_shared<fcl::Capsuled>(0.5 * r, length);
        X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis / length)
                         .toRotationMatrix();
      } else {
        geometry = std::make_shared<fcl::Sphered>(0.5 * r);
      }
      const Eigen::Vector3d cap_lo = cap.a_W.cwiseMin(cap.b_W).array() - r - 1e-6;
      const Eigen::Vector3d cap_hi = cap.a_W.cwiseMax(cap.b_W).array() + r + 1e-6;
      for (const Item& item : items) {
        if ((item.lo.array() > cap_hi.array()).any() || (item.hi.array() < cap_lo.array()).any())
          continue;  // bounding boxes apart: certainly not met
        fcl::DistanceResultd result;
        const double d_half =
            fcl::distance(geometry.get(), X, item.box.get(), item.X, request, result);
        bool met;
        if (d_half <= 1e-6) {
          met = true;  // touching or overlapping at half radius
        } else {
          const double d = d_half + 0.5 * r;
          if (std::abs(d - r) < kFclTangentBand_m) *tangent = true;
          met = d <= r;
        }
        if (met) (item.occupied ? occupied : unknown) = true;
      }
    }
    return occupied ? ConfigStatus::kCollision
                    : (unknown ? ConfigStatus::kUnknown : ConfigStatus::kFree);
  }
};

// --- Maps ----------------------------------------------------------------------------------

// A small grid around the UR10e (base at the origin) with an odd origin and dims that are not
// multiples of the brick size; mostly free, with sparse random occupied and unknown voxels, so
// that random configurations give every status.
VoxelGrid sparse_random_grid(std::uint64_t seed, double res, double p_occupied, double p_unknown) {
  const Aabb box{Eigen::Vector3d(-1.013, -0.987, 0.021), Eigen::Vector3d(1.04, 0.99, 1.47)};
  VoxelGrid g(box, res);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& s : g.mutable_states()) {
    const double x = u(rng);
    s = x < p_occupied ? VoxelGrid::kOccupied
                       : (x < p_occupied + p_unknown ? VoxelGrid::kUnknown : VoxelGrid::kFree);
  }
  return g;
}

// A map like one in mid-run: free around the arm, an occupied floor layer, random occupied
// and unknown blocks, unknown beyond a random plane.
VoxelGrid blocky_random_grid(std::uint64_t seed, double res) {
  const Aabb box{Eigen::Vector3d(-1.21, -1.17, -0.03), Eigen::Vector3d(1.23, 1.19, 1.52)};
  VoxelGrid g(box, res);
  g.fill(VoxelGrid::kFree);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3i& n = g.dims();
  auto set_block = [&](std::uint8_t state) {
    Eigen::Vector3i lo, size;
    for (int a = 0; a < 3; ++a) {
      size[a] = 1 + static_cast<int>(u(rng) * 6);
      lo[a] = static_cast<int>(u(rng) * n[a]);
    }
    for (int k = lo.z(); k < std::min(n.z(), lo.z() + size.z()); ++k)
      for (int j = lo.y(); j < std::min(n.y(), lo.y() + size.y()); ++j)
        for (int i = lo.x(); i < std::min(n.x(), lo.x() + size.x()); ++i)
          g.mutable_states()[g.index(i, j, k)] = state;
  };
  const Eigen::Vector3d normal =
      Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
  const double offset = 0.4 + 0.6 * u(rng);
  for (std::size_t i = 0; i < g.size(); ++i)
    if (normal.dot(g.center_W(g.voxel_of_index(i))) > offset)
      g.mutable_states()[i] = VoxelGrid::kUnknown;
  for (int i = 0; i < n.x(); ++i)
    for (int j = 0; j < n.y(); ++j) g.mutable_states()[g.index(i, j, 0)] = VoxelGrid::kOccupied;
  for (int b = 0; b < 25; ++b) set_block(VoxelGrid::kOccupied);
  for (int b = 0; b < 40; ++b) set_block(VoxelGrid::kUnknown);
  return g;
}

// The witness really has the reported meaning (checked with the brute-force distance).
void expect_valid_witness(const VoxelGrid& g, const std::array<Capsule, kNumArmCapsules>& caps,
                          double margin, const ConfigCheck& check, const char* who) {
  bool tangent = false;
  bool any_leaves = false;
  for (int c = 0; c < kNumArmCapsules; ++c)
    if (c != kCapsuleShoulderColumn)
      any_leaves = brute_leaves(g, caps[c], margin, &tangent) || any_leaves;
  auto met_by_some = [&](std::int64_t w) {
    for (int c = 0; c < kNumArmCapsules; ++c)
      if (c != kCapsuleShoulderColumn &&
          brute_met(g, caps[c], margin, g.voxel_of_index(static_cast<std::size_t>(w)), &tangent))
        return true;
    return false;
  };
  switch (check.status) {
    case ConfigStatus::kFree:
      EXPECT_EQ(check.witness, ConfigCheck::kNone) << who;
      break;
    case ConfigStatus::kCollision:
      ASSERT_GE(check.witness, 0) << who;
      ASSERT_LT(check.witness, static_cast<std::int64_t>(g.size())) << who;
      EXPECT_EQ(g.states()[check.witness], VoxelGrid::kOccupied) << who;
      EXPECT_TRUE(met_by_some(check.witness)) << who;
      break;
    case ConfigStatus::kUnknown:
      if (any_leaves) {
        EXPECT_EQ(check.witness, ConfigCheck::kOutsideGrid) << who;
      } else {
        ASSERT_GE(check.witness, 0) << who;
        ASSERT_LT(check.witness, static_cast<std::int64_t>(g.size())) << who;
        EXPECT_EQ(g.states()[check.witness], VoxelGrid::kUnknown) << who;
        EXPECT_TRUE(met_by_some(check.witness)) << who;
      }
      break;
  }
}

// --- Tests ---------------------------------------------------------------------------------

TEST(SegmentBoxDistance, MatchesBruteForceOnRandomPairs) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20000; ++trial) {
    const Eigen::Vector3d a(u(rng), u(rng), u(rng));
    // Some segments axis-parallel, some points, the rest generic.
    Eigen::Vector3d b(u(rng), u(rng), u(rng));
    if (trial % 7 == 1) b = a;
    if (trial % 7 == 2) b = a + Eigen::Vector3d(u(rng), 0.0, 0.0);
    if (trial % 7 == 3) b = a + Eigen::Vector3d(0.0, u(rng), u(rng));
    const Eigen::Vector3d c(0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng));
    const Eigen::Vector3d h(0.3 * std::abs(u(rng)), 0.3 * std::abs(u(rng)), 0.3 * std::abs(u(rng)));
    const double expected = brute_segment_box_distance(a, b, c - h, c + h);
    const double got = std::sqrt(segment_box_distance_sq(a, b, c - h, c + h));
    ASSERT_NEAR(got, expected, 1e-12) << "trial " << trial;
  }
}

TEST(SegmentBoxDistance, HandWorked) {
  const Eigen::Vector3d lo(0, 0, 0), hi(1, 1, 1);
  // Parallel to a face, 0.5 above it.
  EXPECT_DOUBLE_EQ(segment_box_distance_sq({-1, 0.5, 1.5}, {2, 0.5, 1.5}, lo, hi), 0.25);
  // Passing an edge diagonally: closest at the edge x = 1, y = 1 (the point (1.5, 1.5)).
  EXPECT_NEAR(segment_box_distance_sq({2.5, 0.5, 0.5}, {0.5, 2.5, 0.5}, lo, hi), 0.5, 1e-15);
  // Through the box.
  EXPECT_EQ(segment_box_distance_sq({-1, -1, -1}, {2, 2, 2}, lo, hi), 0.0);
  // A point beyond a corner.
  EXPECT_DOUBLE_EQ(segment_box_distance_sq({2, 2, 2}, {2, 2, 2}, lo, hi), 3.0);
}

// A grid of 0.25 m voxels (exact in binary) with one occupied voxel: a capsule whose inflated
// surface exactly touches it meets it; a hair thinner does not.
TEST(ArmMapCheck, TangentVoxelIsMetAndCollisionBeatsUnknown) {
  VoxelGrid g(Aabb{Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2)}, 0.25);
  g.fill(VoxelGrid::kFree);
  const Eigen::Vector3i target(10, 10, 10);  // cube [0.5, 0.75]^3
  g.mutable_states()[g.index(target)] = VoxelGrid::kOccupied;
  std::array<Capsule, kNumArmCapsules> caps;
  for (auto& c : caps)
    c = Capsule{Eigen::Vector3d(-1.5, -1.5, -1.5), Eigen::Vector3d(-1.5, -1.5, -1.25), 0.0};
  // Wrist 1 along x at y = 0.25, z = 0.625: 0.25 below the cube's y = 0.5 face.
  caps[kCapsuleWrist1] =
      Capsule{Eigen::Vector3d(-0.5, 0.25, 0.625), Eigen::Vector3d(1.5, 0.25, 0.625), 0.125};
  const ArmMapCheckConfig touching{0.125};
  const ArmMapChecker checker(g, touching);
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), touching),
        capsules_status_reference(g, caps.data(), touching), checker.check(caps.data())}) {
    EXPECT_EQ(r.status, ConfigStatus::kCollision);
    EXPECT_EQ(r.witness, static_cast<std::int64_t>(g.index(target)));
  }
  const ArmMapCheckConfig apart{0.124};
  const ArmMapChecker checker_apart(g, apart);
  EXPECT_EQ(capsules_status(g, caps.data(), apart).status, ConfigStatus::kFree);
  EXPECT_EQ(capsules_status_reference(g, caps.data(), apart).status, ConfigStatus::kFree);
  EXPECT_EQ(checker_apart.check(caps.data()).status, ConfigStatus::kFree);

  // An unknown voxel met by an earlier capsule does not hide the collision.
  g.mutable_states()[g.index(6, 6, 6)] = VoxelGrid::kUnknown;  // cube [-0.5, -0.25]^3
  caps[kCapsuleUpperArm] =
      Capsule{Eigen::Vector3d(-0.375, -0.375, -0.375), Eigen::Vector3d(-0.375, -0.375, -0.3), 0.05};
  const ArmMapChecker checker2(g, touching);
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), touching),
        capsules_status_reference(g, caps.data(), touching), checker2.check(caps.data())})
    EXPECT_EQ(r.status, ConfigStatus::kCollision);
  caps[kCapsuleWrist1].radius_m = 0.0;  // away from the occupied voxel now
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), touching),
        capsules_status_reference(g, caps.data(), touching), checker2.check(caps.data())}) {
    EXPECT_EQ(r.status, ConfigStatus::kUnknown);
    EXPECT_EQ(r.witness, static_cast<std::int64_t>(g.index(6, 6, 6)));
  }

  // The shoulder column is not counted, however it lies.
  caps[kCapsuleUpperArm] = caps[kCapsuleWrist2];
  caps[kCapsuleShoulderColumn] =
      Capsule{Eigen::Vector3d(0.6, 0.6, 0.6), Eigen::Vector3d(0.6, 0.6, 0.7), 0.1};
  EXPECT_EQ(capsules_status(g, caps.data(), touching).status, ConfigStatus::kFree);
  EXPECT_EQ(checker2.check(caps.data()).status, ConfigStatus::kFree);
}

TEST(ArmMapCheck, TouchingTheGridBoundaryLeavesTheGrid) {
  VoxelGrid g(Aabb{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2, 2, 2)}, 0.25);
  g.fill(VoxelGrid::kFree);
  g.mutable_states()[g.index(7, 7, 7)] = VoxelGrid::kOccupied;
  std::array<Capsule, kNumArmCapsules> caps;
  for (auto& c : caps) c = Capsule{Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1.25), 0.125};
  caps[kCapsuleScanner] = Capsule{Eigen::Vector3d(0.25, 1, 1), Eigen::Vector3d(1, 1, 1), 0.125};
  const ArmMapCheckConfig touching{0.125};  // reaches x = 0 exactly
  const ArmMapChecker checker(g, touching);
  EXPECT_TRUE(capsule_leaves_grid(g, caps[kCapsuleScanner], 0.125));
  EXPECT_FALSE(capsule_leaves_grid(g, caps[kCapsuleScanner], 0.124));
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), touching),
        capsules_status_reference(g, caps.data(), touching), checker.check(caps.data())}) {
    EXPECT_EQ(r.status, ConfigStatus::kUnknown);
    EXPECT_EQ(r.witness, ConfigCheck::kOutsideGrid);
  }
  // Outside the grid never hides a collision.
  caps[kCapsuleWrist3] =
      Capsule{Eigen::Vector3d(1.9, 1.9, 1.9), Eigen::Vector3d(1.8, 1.8, 1.8), 0.0};
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), touching),
        capsules_status_reference(g, caps.data(), touching), checker.check(caps.data())}) {
    EXPECT_EQ(r.status, ConfigStatus::kCollision);
    EXPECT_EQ(r.witness, static_cast<std::int64_t>(g.index(7, 7, 7)));
  }
}

TEST(ArmMapCheck, EmptyAndNanBodies) {
  VoxelGrid g(Aabb{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2, 2, 2)}, 0.25);
  g.fill(VoxelGrid::kOccupied);
  std::array<Capsule, kNumArmCapsules> caps;
  for (auto& c : caps) c = Capsule{Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1.25), 0.01};
  // A negative inflated radius is an empty body: it meets nothing, even in an occupied map.
  const ArmMapCheckConfig shrink{-0.02};
  EXPECT_EQ(capsules_status(g, caps.data(), shrink).status, ConfigStatus::kFree);
  EXPECT_EQ(capsules_status_reference(g, caps.data(), shrink).status, ConfigStatus::kFree);
  EXPECT_EQ(met_voxels(g, caps.data(), -0.02, VoxelGrid::kOccupied, 0, nullptr), 0u);
  // A NaN body is never free.
  g.fill(VoxelGrid::kFree);
  caps[kCapsuleForearm].b_W.x() = std::nan("");
  const ArmMapCheckConfig config{0.03};
  for (const ConfigCheck& r :
       {capsules_status(g, caps.data(), config), capsules_status_reference(g, caps.data(), config),
        ArmMapChecker(g, config).check(caps.data())}) {
    EXPECT_EQ(r.status, ConfigStatus::kUnknown);
    EXPECT_EQ(r.witness, ConfigCheck::kOutsideGrid);
  }
}

// The kernel's statuses against FCL's on random UR10e configurations and random grids.
TEST(ArmMapCheck, AgreesWithFclOnRandomConfigurations) {
  const RobotConfig robot = ur10e();
  std::mt19937_64 rng(2024);
  int counts[3] = {0, 0, 0};
  int excluded = 0, compared = 0;
  for (int map_seed = 0; map_seed < 4; ++map_seed) {
    const VoxelGrid g = sparse_random_grid(100 + map_seed, 0.05, 0.0003, 0.0003);
    const FclMap fcl_map(g);
    const ArmMapCheckConfig config{0.01 * map_seed + 0.02};
    const ArmMapChecker checker(g, config);
    for (int n = 0; n < 500; ++n) {
      const auto caps = capsules_at(robot, random_q(rng));
      bool tangent = false;
      const ConfigStatus truth = fcl_map.status(caps, config.margin_m, &tangent);
      if (tangent) {
        ++excluded;
        continue;
      }
      ++compared;
      ++counts[static_cast<int>(truth)];
      const ConfigCheck fast = checker.check(caps.data());
      const ConfigCheck free_fn = capsules_status(g, caps.data(), config);
      const ConfigCheck reference = capsules_status_reference(g, caps.data(), config);
      ASSERT_EQ(fast.status, truth) << "map " << map_seed << " config " << n;
      ASSERT_EQ(free_fn.status, truth) << "map " << map_seed << " config " << n;
      ASSERT_EQ(reference.status, truth) << "map " << map_seed << " config " << n;
      expect_valid_witness(g, caps, config.margin_m, fast, "checker");
      expect_valid_witness(g, caps, config.margin_m, free_fn, "capsules_status");
      expect_valid_witness(g, caps, config.margin_m, reference, "reference");
    }
  }
  // Meaningful only if every status occurs often; near-tangent exclusions are rare.
  EXPECT_GT(counts[0], compared / 10);
  EXPECT_GT(counts[1], compared / 10);
  EXPECT_GT(counts[2], compared / 10);
  EXPECT_LT(excluded, 20);
  std::printf(
      "FCL comparison: %d configurations (free %d, unknown %d, collision %d), %d near-tangent "
      "excluded\n",
      compared, counts[0], counts[1], counts[2], excluded);
}

// The fast kernels against the reference on mid-run-like maps, at a finer resolution.
TEST(ArmMapCheck, FastMatchesReferenceOnBlockyMaps) {
  const RobotConfig robot = ur10e();
  std::mt19937_64 rng(99);
  int counts[3] = {0, 0, 0};
  for (int map_seed = 0; map_seed < 3; ++map_seed) {
    const VoxelGrid g = blocky_random_grid(map_seed, 0.03);
    const ArmMapCheckConfig config{0.03};
    const ArmMapChecker checker(g, config);
    for (int n = 0; n < 1000; ++n) {
      const auto caps = capsules_at(robot, random_q(rng));
      const ConfigCheck reference = capsules_status_reference(g, caps.data(), config);
      const ConfigCheck fast = checker.check(caps.data());
      const ConfigCheck free_fn = capsules_status(g, caps.data(), config);
      ++counts[static_cast<int>(reference.status)];
      ASSERT_EQ(fast.status, reference.status) << "map " << map_seed << " config " << n;
      ASSERT_EQ(free_fn.status, reference.status) << "map " << map_seed << " config " << n;
      if (n % 10 == 0) {
        expect_valid_witness(g, caps, config.margin_m, fast, "checker");
        expect_valid_witness(g, caps, config.margin_m, free_fn, "capsules_status");
      }
    }
  }
  EXPECT_GT(counts[0], 100);
  EXPECT_GT(counts[1], 100);
  EXPECT_GT(counts[2], 100);
  std::printf("reference comparison: free %d, unknown %d, collision %d\n", counts[0], counts[1],
              counts[2]);
}

// At the map resolution of the paper (2 cm: whole bricks lie inside the capsules, and the
// super-bricks matter), salt-and-pepper occupied and unknown voxels probe every part of the
// block search; a grid bigger than the arm's reach, so that the in-grid witnesses occur.
TEST(ArmMapCheck, FastMatchesReferenceAtTwoCentimetres) {
  const RobotConfig robot = ur10e();
  VoxelGrid g(Aabb{Eigen::Vector3d(-1.61, -1.59, -1.5), Eigen::Vector3d(1.6, 1.62, 1.81)}, 0.02);
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& s : g.mutable_states()) {
    const double x = u(rng);
    s = x < 3e-5 ? VoxelGrid::kOccupied : (x < 6e-5 ? VoxelGrid::kUnknown : VoxelGrid::kFree);
  }
  const ArmMapCheckConfig config{0.03};
  const ArmMapChecker checker(g, config);
  int counts[3] = {0, 0, 0}, in_grid_unknown = 0;
  for (int n = 0; n < 1500; ++n) {
    const auto caps = capsules_at(robot, random_q(rng));
    const ConfigCheck reference = capsules_status_reference(g, caps.data(), config);
    const ConfigCheck fast = checker.check(caps.data());
    ++counts[static_cast<int>(reference.status)];
    ASSERT_EQ(fast.status, reference.status) << n;
    ASSERT_EQ(capsules_status(g, caps.data(), config).status, reference.status) << n;
    if (fast.status == ConfigStatus::kUnknown && fast.witness >= 0) ++in_grid_unknown;
    if (fast.status != ConfigStatus::kFree)
      expect_valid_witness(g, caps, config.margin_m, fast, "checker");
  }
  EXPECT_GT(counts[0], 150);
  EXPECT_GT(counts[1], 150);
  EXPECT_GT(counts[2], 150);
  EXPECT_GT(in_grid_unknown, 100);
  std::printf("2 cm comparison: free %d, unknown %d (%d in the grid), collision %d\n", counts[0],
              counts[1], in_grid_unknown, counts[2]);
}

// Probes at the body's surface, at 2 cm: the shell of voxels just outside every inflated
// capsule (gap in (0, 2 res]) must not be met, one just inside (gap in [-2 res, 0)) must be,
// wherever they fall in the bricks and super-bricks (whole bricks inside a capsule, bricks
// straddling it). The gap is from segment_box_distance_sq(), itself checked against a brute force
// above.
TEST(ArmMapCheck, SurfaceProbesAtTwoCentimetres) {
  const RobotConfig robot = ur10e();
  const ArmMapCheckConfig config{0.03};
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int trials = 0;
  for (int n = 0; n < 150; ++n) {
    const auto caps = capsules_at(robot, random_q(rng));
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
    for (int c = 0; c < kNumArmCapsules; ++c) {
      if (c == kCapsuleShoulderColumn) continue;
      const double r = caps[c].radius_m + config.margin_m;
      const Eigen::Vector3d pad = Eigen::Vector3d::Constant(r + 0.1);
      lo = lo.cwiseMin(Eigen::Vector3d(caps[c].a_W.cwiseMin(caps[c].b_W) - pad));
      hi = hi.cwiseMax(Eigen::Vector3d(caps[c].a_W.cwiseMax(caps[c].b_W) + pad));
    }
    const Eigen::Vector3d shift(0.013 * u(rng), 0.013 * u(rng), 0.013 * u(rng));
    VoxelGrid g(Aabb{lo - shift, hi}, 0.02);
    g.fill(VoxelGrid::kFree);
    // The signed gap of each voxel near the surface: min over capsules of distance - radius.
    std::vector<std::uint32_t> outside, inside;
    for (std::size_t i = 0; i < g.size(); ++i) {
      const Eigen::Vector3i v = g.voxel_of_index(i);
      double gap = 1e9;
      for (int c = 0; c < kNumArmCapsules; ++c) {
        if (c == kCapsuleShoulderColumn) continue;
        const double r = caps[c].radius_m + config.margin_m;
        const double dc = point_segment_distance(g.center_W(v), caps[c].a_W, caps[c].b_W);
        if (dc - r > 0.06 || dc - r < -0.06) {
          gap = std::min(gap, dc - r);  // far from this surface: the sign is all that matters
          continue;
        }
        gap = std::min(gap, std::sqrt(segment_box_distance_sq(caps[c].a_W, caps[c].b_W,
                                                              voxel_lo(g, v), voxel_hi(g, v))) -
                                r);
      }
      if (gap > 1e-9 && gap <= 0.04) outside.push_back(static_cast<std::uint32_t>(i));
      if (gap < -1e-9 && gap >= -0.04) inside.push_back(static_cast<std::uint32_t>(i));
    }
    ASSERT_FALSE(outside.empty());
    ASSERT_FALSE(inside.empty());
    for (const std::uint8_t state : {VoxelGrid::kOccupied, VoxelGrid::kUnknown}) {
      g.fill(VoxelGrid::kFree);
      for (const std::uint32_t i : outside) g.mutable_states()[i] = state;  // a 4 cm shell
      EXPECT_EQ(ArmMapChecker(g, config).check(caps.data()).status, ConfigStatus::kFree) << n;
      EXPECT_EQ(capsules_status(g, caps.data(), config).status, ConfigStatus::kFree) << n;
      const std::uint32_t probe = inside[rng() % inside.size()];
      g.mutable_states()[probe] = state;
      const ConfigStatus expected =
          state == VoxelGrid::kOccupied ? ConfigStatus::kCollision : ConfigStatus::kUnknown;
      const ConfigCheck fast = ArmMapChecker(g, config).check(caps.data());
      EXPECT_EQ(fast.status, expected) << n;
      EXPECT_EQ(fast.witness, probe) << n;
      const ConfigCheck free_fn = capsules_status(g, caps.data(), config);
      EXPECT_EQ(free_fn.status, expected) << n;
      EXPECT_EQ(free_fn.witness, probe) << n;
      ++trials;
    }
  }
  EXPECT_EQ(trials, 300);
}

// Inside the grid everywhere (a grid bigger than the arm's reach): the unknown witnesses are
// voxels, and the brute-force status over every voxel agrees.
TEST(ArmMapCheck, MatchesBruteForceInsideALargeGrid) {
  const RobotConfig robot = ur10e();
  VoxelGrid g(Aabb{Eigen::Vector3d(-1.7, -1.7, -1.6), Eigen::Vector3d(1.7, 1.7, 1.8)}, 0.1);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& s : g.mutable_states())
    s = u(rng) < 0.004 ? VoxelGrid::kOccupied
                       : (u(rng) < 0.01 ? VoxelGrid::kUnknown : VoxelGrid::kFree);
  const ArmMapCheckConfig config{0.03};
  const ArmMapChecker checker(g, config);
  int unknown_in_grid = 0, excluded = 0;
  for (int n = 0; n < 300; ++n) {
    const auto caps = capsules_at(robot, random_q(rng));
    bool tangent = false;
    const ConfigStatus truth = brute_status(g, caps, config.margin_m, &tangent);
    if (tangent) {
      ++excluded;
      continue;
    }
    const ConfigCheck fast = checker.check(caps.data());
    ASSERT_EQ(fast.status, truth) << n;
    ASSERT_EQ(capsules_status(g, caps.data(), config).status, truth) << n;
    expect_valid_witness(g, caps, config.margin_m, fast, "checker");
    if (fast.status == ConfigStatus::kUnknown && fast.witness >= 0) ++unknown_in_grid;
  }
  EXPECT_GT(unknown_in_grid, 20);
  EXPECT_LT(excluded, 5);
}

TEST(ArmMapCheck, ConfigStatusUsesTheArmCapsules) {
  const RobotConfig robot = ur10e();
  const VoxelGrid g = blocky_random_grid(3, 0.04);
  const ArmMapCheckConfig config{0.03};
  const ArmMapChecker checker(g, config);
  std::mt19937_64 rng(3);
  for (int n = 0; n < 200; ++n) {
    const JointVector q = random_q(rng);
    const auto caps = capsules_at(robot, q);
    const ConfigCheck a = config_status(g, robot, chair_mount(), q, config);
    const ConfigCheck b = capsules_status(g, caps.data(), config);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.witness, b.witness);
    const ConfigCheck c = checker.check(robot, chair_mount(), q);
    const ConfigCheck d = checker.check(caps.data());
    EXPECT_EQ(c.status, d.status);
    EXPECT_EQ(c.witness, d.witness);
  }
}

TEST(ArmMapChecker, SameResultsAtAnyThreadCountAndAfterRefresh) {
  const RobotConfig robot = ur10e();
  VoxelGrid g = blocky_random_grid(11, 0.03);
  const ArmMapCheckConfig config{0.03};
  ArmMapChecker one(g, config, Parallelism{1});
  const ArmMapChecker two(g, config, Parallelism{2});
  const ArmMapChecker three(g, config, Parallelism{3});
  std::mt19937_64 rng(12);
  std::vector<JointVector> qs(500);
  for (auto& q : qs) q = random_q(rng);
  for (const auto& q : qs) {
    const auto caps = capsules_at(robot, q);
    const ConfigCheck a = one.check(caps.data()), b = two.check(caps.data()),
                      c = three.check(caps.data());
    ASSERT_EQ(a.status, b.status);
    ASSERT_EQ(a.witness, b.witness);
    ASSERT_EQ(a.status, c.status);
    ASSERT_EQ(a.witness, c.witness);
  }
  // Change the map: after refresh() the checker follows it.
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& s : g.mutable_states())
    if (u(rng) < 0.05) s = static_cast<std::uint8_t>(u(rng) * 3) % 3;
  one.refresh(Parallelism{3});
  for (const auto& q : qs) {
    const auto caps = capsules_at(robot, q);
    ASSERT_EQ(one.check(caps.data()).status,
              capsules_status_reference(g, caps.data(), config).status);
  }
}

TEST(ArmMapChecker, RejectsABadMargin) {
  const VoxelGrid g(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  EXPECT_THROW((void)ArmMapChecker(g, ArmMapCheckConfig{-0.01}), std::invalid_argument);
  EXPECT_THROW((void)ArmMapChecker(g, ArmMapCheckConfig{std::nan("")}), std::invalid_argument);
}

TEST(MetVoxels, MatchesBruteForceAndCountsFirst) {
  const RobotConfig robot = ur10e();
  const VoxelGrid g = sparse_random_grid(7, 0.06, 0.2, 0.4);  // dense: all three states everywhere
  std::mt19937_64 rng(8);
  int excluded = 0, nonempty = 0;
  std::vector<std::uint32_t> out(g.size());
  for (int n = 0; n < 40; ++n) {
    const auto caps = capsules_at(robot, random_q(rng));
    const double margin = 0.03;
    for (const std::uint8_t state : {VoxelGrid::kUnknown, VoxelGrid::kFree, VoxelGrid::kOccupied}) {
      std::vector<std::uint32_t> expected;
      bool tangent = false;
      for (std::size_t i = 0; i < g.size(); ++i) {
        if (g.states()[i] != state) continue;
        for (int c = 0; c < kNumArmCapsules; ++c) {
          if (c != kCapsuleShoulderColumn &&
              brute_met(g, caps[c], margin, g.voxel_of_index(i), &tangent)) {
            expected.push_back(static_cast<std::uint32_t>(i));
            break;
          }
        }
      }
      if (tangent) {
        ++excluded;
        continue;
      }
      const std::size_t count = met_voxels(g, caps.data(), margin, state, out.size(), out.data());
      ASSERT_EQ(count, expected.size());
      ASSERT_TRUE(std::equal(expected.begin(), expected.end(), out.begin()));
      if (!expected.empty()) ++nonempty;
      // Count first: a short buffer gets the first entries, the count is the total.
      std::uint32_t few[3] = {0, 0, 0};
      ASSERT_EQ(met_voxels(g, caps.data(), margin, state, 3, few), expected.size());
      for (std::size_t i = 0; i < std::min<std::size_t>(3, expected.size()); ++i)
        EXPECT_EQ(few[i], expected[i]);
      ASSERT_EQ(met_voxels(g, caps.data(), margin, state, 0, nullptr), expected.size());
    }
  }
  EXPECT_GT(nonempty, 60);
  EXPECT_LT(excluded, 3);
}

TEST(FreeBodyRegion, FreesExactlyTheUnknownVoxelsTheBodyMeets) {
  const RobotConfig robot = ur10e();
  const double margin = 0.05;
  VoxelGrid g(Aabb{Eigen::Vector3d(-1.5, -1.5, -0.1), Eigen::Vector3d(1.5, 1.5, 1.6)}, 0.04);
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& s : g.mutable_states()) s = u(rng) < 0.01 ? VoxelGrid::kFree : VoxelGrid::kUnknown;
  g.mutable_states()[0] = VoxelGrid::kOccupied;  // far from the arm
  const auto caps = capsules_at(robot, robot.home_rad);
  const VoxelGrid before = g;
  // Unknown at home before; free after, with the count of changed voxels returned.
  EXPECT_EQ(capsules_status(g, caps.data(), {margin}).status, ConfigStatus::kUnknown);
  const std::size_t changed = free_body_region(&g, caps.data(), margin);
  std::size_t expected = 0, differ = 0;
  bool tangent = false;
  for (std::size_t i = 0; i < g.size(); ++i) {
    bool met = false;
    for (int c = 0; c < kNumArmCapsules; ++c)
      met = met || (c != kCapsuleShoulderColumn &&
                    brute_met(g, caps[c], margin, g.voxel_of_index(i), &tangent));
    const bool should_change = met && before.states()[i] == VoxelGrid::kUnknown;
    expected += should_change;
    differ += before.states()[i] != g.states()[i];
    ASSERT_EQ(g.states()[i], should_change ? VoxelGrid::kFree : before.states()[i]) << i;
  }
  ASSERT_FALSE(tangent);
  EXPECT_GT(expected, 500u);
  EXPECT_EQ(changed, expected);
  EXPECT_EQ(differ, expected);
  EXPECT_EQ(capsules_status(g, caps.data(), {margin}).status, ConfigStatus::kFree);
  EXPECT_EQ(ArmMapChecker(g, {margin}).check(caps.data()).status, ConfigStatus::kFree);
  // A second call changes nothing.
  EXPECT_EQ(free_body_region(&g, caps.data(), margin), 0u);
}

}  // namespace
}  // namespace insitu
