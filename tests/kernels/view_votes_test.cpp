// The vote kernel (kernels/view_votes.h) against a brute-force reference written here: for every
// one of the m * 32^4 viewpoints and every target, the direct geometric test of the kernel's
// contract (dot products in double, a plain per-voxel Amanatides-Woo walk in world coordinates
// with no hierarchy), plus analytic cases. The selection's tests are in view_selection_test.cpp.

#include "kernels/view_votes.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kernels/view_selection.h"
#include "schemas/view_tensor.h"
#include "schemas/voxel_grid.h"
#include "tests/support/view_votes_reference.h"

namespace insitu {
namespace {

using ::testing::HasSubstr;

// ---------------------------------------------------------------------------------------------
// The reference.

using testing::reference_segment_clear;
using testing::reference_votes;

// ---------------------------------------------------------------------------------------------
// Inputs.

// A map of the box [-0.6, 0.6] x [-0.6, 0.6] x [-0.25, 0.75] at 2 cm, all free: the view spheres
// below (centre (0, 0, 0.1), radii 0.3 .. 0.6) reach outside it, below and sideways.
VoxelGrid free_map() {
  VoxelGrid map(Aabb{Eigen::Vector3d(-0.6, -0.6, -0.25), Eigen::Vector3d(0.6, 0.6, 0.75)}, 0.02);
  map.fill(VoxelGrid::kFree);
  return map;
}

ViewSpace test_space() { return ViewSpace(Eigen::Vector3d(0.0, 0.0, 0.1), {0.3, 0.4, 0.5, 0.6}); }

void set_box(VoxelGrid* map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
             std::uint8_t state) {
  const Eigen::Vector3i a = map->voxel_of(lo), b = map->voxel_of(hi);
  for (int z = std::max(0, a.z()); z <= std::min(map->dims().z() - 1, b.z()); ++z)
    for (int y = std::max(0, a.y()); y <= std::min(map->dims().y() - 1, b.y()); ++y)
      for (int x = std::max(0, a.x()); x <= std::min(map->dims().x() - 1, b.x()); ++x)
        map->mutable_states()[map->index(x, y, z)] = state;
}

// Random boxes of `state` (5-15 cm), centred within 35 cm of the sphere centre.
void add_random_boxes(VoxelGrid* map, int count, std::uint8_t state, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> centre(-0.35, 0.35), half(0.025, 0.075);
  for (int k = 0; k < count; ++k) {
    const Eigen::Vector3d c(centre(rng), centre(rng), 0.1 + centre(rng));
    const Eigen::Vector3d h(half(rng), half(rng), half(rng));
    set_box(map, c - h, c + h, state);
  }
}

// n targets within 15 cm of the sphere centre, with random unit normals; targets whose voxel
// is occupied are moved until it is not (a target lies in unknown or free space).
TargetSet random_targets(std::size_t n, const VoxelGrid& map, std::mt19937_64& rng) {
  TargetSet t(n);
  std::uniform_real_distribution<float> u(-0.15f, 0.15f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<Eigen::Index>(i);
    Eigen::Vector3f p;
    do {
      p = Eigen::Vector3f(u(rng), u(rng), 0.1f + u(rng));
    } while (map.state_at(p.cast<double>()) == VoxelGrid::kOccupied);
    t.mutable_position_W().col(c) = p;
    Eigen::Vector3f n3(g(rng), g(rng), g(rng));
    t.mutable_normal_W().col(c) = n3.normalized();
  }
  return t;
}

// Kernel tensor at `threads`, compared with the reference; returns the number of differing
// counters (and prints the first few).
std::size_t count_differences(const std::vector<std::uint32_t>& expected, const ViewTensor& got) {
  std::size_t diff = 0;
  for (std::size_t k = 0; k < expected.size(); ++k)
    if (expected[k] != got.votes()[k]) {
      if (diff < 5) {
        const ViewIndex v = ViewTensor::unravel(k);
        ADD_FAILURE() << "viewpoint (" << v.s << ", " << v.ip << ", " << v.jp << ", " << v.io
                      << ", " << v.jo << "): reference " << expected[k] << ", kernel "
                      << got.votes()[k];
      }
      ++diff;
    }
  return diff;
}

void expect_kernel_equals_reference(const TargetSet& targets, const VoxelGrid& map,
                                    const ViewSpace& space, const ViewVoteConfig& config) {
  const std::vector<std::uint32_t> expected = reference_votes(targets, map, space, config);
  std::uint64_t sum = 0;
  for (std::uint32_t v : expected) sum += v;
  ASSERT_GT(sum, 0u) << "the case must have votes to be a test";
  ViewTensor first;
  // Both segment walks: the AVX-512 one (where the CPU has it) and the portable one.
  for (bool vector_walk : {true, false})
    for (int threads : {1, 2, 3}) {
      SCOPED_TRACE("threads " + std::to_string(threads) +
                   (vector_walk ? ", vector walk" : ", scalar walk"));
      ViewVoter voter(Parallelism{threads});
      voter.set_vector_walk(vector_walk);
      ViewTensor tensor;
      const ViewVoteStats stats = voter.vote(targets, map, space, config, &tensor);
      EXPECT_EQ(count_differences(expected, tensor), 0u);
      EXPECT_EQ(stats.votes, sum);
      EXPECT_EQ(stats.targets, targets.size());
      if (first.size() == 0) {
        first = tensor;
      } else {
        EXPECT_TRUE(
            std::equal(first.votes().begin(), first.votes().end(), tensor.votes().begin()));
      }
    }
}

// ---------------------------------------------------------------------------------------------
// Exactness against the reference.

TEST(ViewVotes, EqualsReferenceOnEmptyMap) {
  std::mt19937_64 rng(1);
  const VoxelGrid map = free_map();
  const TargetSet targets = random_targets(24, map, rng);
  expect_kernel_equals_reference(targets, map, test_space(), ViewVoteConfig{});
}

TEST(ViewVotes, EqualsReferenceWithOccludingBoxes) {
  std::mt19937_64 rng(2);
  VoxelGrid map = free_map();
  add_random_boxes(&map, 12, VoxelGrid::kOccupied, rng);
  // A floor: the positions under it are outside the usable space, those in it occupied.
  set_box(&map, Eigen::Vector3d(-1, -1, -0.25), Eigen::Vector3d(1, 1, -0.13), VoxelGrid::kOccupied);
  const TargetSet targets = random_targets(30, map, rng);
  ViewVoteConfig config;
  config.breakdown_angle_rad = deg_to_rad(80.0);
  expect_kernel_equals_reference(targets, map, test_space(), config);
}

TEST(ViewVotes, EqualsReferenceWithUnknownOccluding) {
  std::mt19937_64 rng(3);
  VoxelGrid map = free_map();
  add_random_boxes(&map, 8, VoxelGrid::kUnknown, rng);
  add_random_boxes(&map, 6, VoxelGrid::kOccupied, rng);
  const TargetSet targets = random_targets(30, map, rng);
  ViewVoteConfig config;
  for (bool unknown : {false, true}) {
    SCOPED_TRACE(unknown ? "unknown occludes" : "unknown does not occlude");
    config.unknown_occludes = unknown;
    expect_kernel_equals_reference(targets, map, test_space(), config);
  }
}

TEST(ViewVotes, EqualsReferenceWithTargetsOutsideTheMapAndNarrowRange) {
  // A small map: many positions outside it, some targets outside it too (their segments
  // enter the map on the way), a range band that cuts the spheres, a narrow FOV.
  std::mt19937_64 rng(4);
  VoxelGrid map(Aabb{Eigen::Vector3d(-0.45, -0.5, -0.1), Eigen::Vector3d(0.5, 0.1, 0.6)}, 0.03);
  map.fill(VoxelGrid::kFree);
  add_random_boxes(&map, 6, VoxelGrid::kOccupied, rng);
  add_random_boxes(&map, 4, VoxelGrid::kUnknown, rng);
  TargetSet targets = random_targets(28, map, rng);
  for (Eigen::Index i = 0; i < 4; ++i) targets.mutable_position_W()(1, i) = 0.12f + 0.01f * i;
  ViewVoteConfig config;
  config.min_range_m = 0.35;
  config.max_range_m = 0.6;
  config.fov_rad = deg_to_rad(30.0);
  config.occlusion_start_m = 0.02;
  for (bool unknown : {false, true}) {
    SCOPED_TRACE(unknown ? "unknown occludes" : "unknown does not occlude");
    config.unknown_occludes = unknown;
    expect_kernel_equals_reference(targets, map, test_space(), config);
  }
}

TEST(ViewVotes, EqualsReferenceInClutter) {
  // Many small occluders of both kinds around and between the targets: most segments step
  // through several bricks with occluders and jump between them, and the vector walk's lanes
  // end and take new segments at every few steps.
  std::mt19937_64 rng(7);
  VoxelGrid map(Aabb{Eigen::Vector3d(-0.62, -0.58, -0.25), Eigen::Vector3d(0.6, 0.62, 0.75)},
                0.02);  // 61 x 60 x 50 voxels: partial bricks on two axes
  map.fill(VoxelGrid::kFree);
  std::uniform_real_distribution<double> centre(-0.5, 0.5), half(0.01, 0.03);
  for (int k = 0; k < 90; ++k) {
    const Eigen::Vector3d c(centre(rng), centre(rng), 0.1 + 0.8 * centre(rng));
    const Eigen::Vector3d h(half(rng), half(rng), half(rng));
    set_box(&map, c - h, c + h, k % 3 == 0 ? VoxelGrid::kUnknown : VoxelGrid::kOccupied);
  }
  const TargetSet targets = random_targets(36, map, rng);
  ViewVoteConfig config;
  config.breakdown_angle_rad = deg_to_rad(85.0);
  for (bool unknown : {false, true}) {
    SCOPED_TRACE(unknown ? "unknown occludes" : "unknown does not occlude");
    config.unknown_occludes = unknown;
    expect_kernel_equals_reference(targets, map, test_space(), config);
  }
}

TEST(ViewVotes, VectorWalkGivesTheScalarWalksTensorOnRandomTargetSets) {
  // Sets too large for the reference (hundreds of targets), in maps from empty to dense
  // clutter of both kinds: the AVX-512 walk and the portable one must give the same tensor and
  // statistics, bit for bit, at any thread count.
  if (!ViewVoter().vector_walk()) GTEST_SKIP() << "this CPU has no AVX-512 (F, VL, DQ, BW)";
  int cases = 0;
  for (std::uint64_t seed : {11u, 12u, 13u}) {
    std::mt19937_64 rng(seed);
    VoxelGrid map(Aabb{Eigen::Vector3d(-0.62, -0.58, -0.25), Eigen::Vector3d(0.6, 0.62, 0.75)},
                  0.02);
    map.fill(seed == 13u ? VoxelGrid::kUnknown : VoxelGrid::kFree);
    std::uniform_real_distribution<double> centre(-0.5, 0.5), half(0.01, 0.04);
    const int boxes = seed == 11u ? 0 : 160;
    for (int k = 0; k < boxes; ++k) {
      const Eigen::Vector3d c(centre(rng), centre(rng), 0.1 + 0.8 * centre(rng));
      const Eigen::Vector3d h(half(rng), half(rng), half(rng));
      set_box(&map, c - h, c + h,
              k % 4 == 0 ? VoxelGrid::kUnknown
                         : (k % 4 == 1 ? VoxelGrid::kFree : VoxelGrid::kOccupied));
    }
    const TargetSet targets = random_targets(seed == 12u ? 700 : 400, map, rng);
    ViewVoteConfig config;
    config.breakdown_angle_rad = deg_to_rad(80.0);
    for (bool unknown : {false, true}) {
      SCOPED_TRACE("seed " + std::to_string(seed) + (unknown ? ", unknown occludes" : ""));
      config.unknown_occludes = unknown;
      ViewVoter scalar(Parallelism{1});
      scalar.set_vector_walk(false);
      ASSERT_FALSE(scalar.vector_walk());
      ViewTensor expected;
      const ViewVoteStats s = scalar.vote(targets, map, test_space(), config, &expected);
      if (s.visible_pairs == 0 || s.visible_pairs == s.cap_pairs) continue;  // no walk decides
      ++cases;
      for (int threads : {1, 2}) {
        ViewVoter vector(Parallelism{threads});
        ASSERT_TRUE(vector.vector_walk());
        ViewTensor got;
        const ViewVoteStats v = vector.vote(targets, map, test_space(), config, &got);
        EXPECT_EQ(v.cap_pairs, s.cap_pairs);
        EXPECT_EQ(v.visible_pairs, s.visible_pairs);
        EXPECT_EQ(v.votes, s.votes);
        EXPECT_TRUE(std::equal(expected.votes().begin(), expected.votes().end(),
                               got.votes().begin()))
            << "threads " << threads;
      }
    }
  }
  EXPECT_GE(cases, 4) << "too few cases where occlusion decides anything";
}

TEST(ViewVotes, EqualsReferenceWithWideFovAndHalfSpaceCap) {
  // A 60 degree field of view (another pattern table, wider runs) and a 90 degree breakdown
  // angle (the cap is a half space).
  std::mt19937_64 rng(6);
  VoxelGrid map = free_map();
  add_random_boxes(&map, 8, VoxelGrid::kOccupied, rng);
  const TargetSet targets = random_targets(20, map, rng);
  ViewVoteConfig config;
  config.fov_rad = deg_to_rad(60.0);
  config.breakdown_angle_rad = deg_to_rad(90.0);
  expect_kernel_equals_reference(targets, map, test_space(), config);
}

TEST(ViewVotes, EqualsReferenceForNearlyVerticalRays) {
  // Targets straight below positions of the top rows and above those of the bottom rows: their
  // rays are within ~1e-8 rad of -z or +z (float targets), where the kernel evaluates the
  // orientations row by row instead of with its pattern table.
  const VoxelGrid map = free_map();
  const ViewSpace space = test_space();
  TargetSet targets(0);
  for (int jp = 0; jp < kViewBins; jp += 5)
    for (int s : {0, 2}) {
      for (int ip : {0, 1, 31}) {
        const Eigen::Vector3d p = space.position_W(s, ip, jp);
        TargetSet one(1);
        const double dz = ip < 16 ? -0.25 : 0.25;
        one.mutable_position_W().col(0) = Eigen::Vector3d(p.x(), p.y(), p.z() + dz).cast<float>();
        one.mutable_normal_W().col(0) = Eigen::Vector3f(0.0f, 0.0f, ip < 16 ? 1.0f : -1.0f);
        if (!map.contains(map.voxel_of(one.position_W().col(0).cast<double>()))) continue;
        targets.push_back_from(one, 0);
      }
    }
  ASSERT_GT(targets.size(), 10u);
  expect_kernel_equals_reference(targets, map, space, ViewVoteConfig{});
}

TEST(ViewVotes, SameBestViewpointAsReferenceOnHundredsOfTargets) {
  std::mt19937_64 rng(5);
  VoxelGrid map = free_map();
  add_random_boxes(&map, 10, VoxelGrid::kOccupied, rng);
  add_random_boxes(&map, 5, VoxelGrid::kUnknown, rng);
  // Targets clustered like those of a scan: on the faces of a 20 cm cube, normals outward.
  TargetSet targets(300);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  std::uniform_int_distribution<int> face(0, 5);
  for (Eigen::Index i = 0; i < 300; ++i) {
    const int f = face(rng);
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    p[f / 2] = f % 2 ? 0.11f : -0.11f;
    n[f / 2] = f % 2 ? 1.0f : -1.0f;
    targets.mutable_position_W().col(i) = p + Eigen::Vector3f(0, 0, 0.1f);
    targets.mutable_normal_W().col(i) = n;
  }
  set_box(&map, Eigen::Vector3d(-0.1, -0.1, 0.0), Eigen::Vector3d(0.1, 0.1, 0.2),
          VoxelGrid::kOccupied);
  const ViewSpace space = test_space();
  const ViewVoteConfig config;
  const std::vector<std::uint32_t> expected = reference_votes(targets, map, space, config);
  ViewVoter voter(Parallelism{2});
  ViewTensor tensor;
  voter.vote(targets, map, space, config, &tensor);
  const auto best = std::max_element(expected.begin(), expected.end());
  const Viewpoint got = best_viewpoint(tensor, space);
  EXPECT_EQ(got.flat_index, static_cast<std::size_t>(best - expected.begin()));
  EXPECT_EQ(got.votes, *best);
  EXPECT_GT(got.votes, 30u);
  EXPECT_EQ(count_differences(expected, tensor), 0u);
}

// ---------------------------------------------------------------------------------------------
// Analytic cases.

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0));
}

TEST(ViewVotes, SingleTargetVotesExactlyItsCapAndLooksBackAtIt) {
  const VoxelGrid map = free_map();
  const ViewSpace space = test_space();
  TargetSet target(1);
  const Eigen::Vector3d tp(0.03, -0.02, 0.12);
  target.mutable_position_W().col(0) = tp.cast<float>();
  target.mutable_normal_W().col(0) = Eigen::Vector3f::UnitX();
  const ViewVoteConfig config;
  ViewVoter voter(Parallelism{2});
  ViewTensor tensor;
  const ViewVoteStats stats = voter.vote(target, map, space, config, &tensor);
  const double tp_to_float_m = (tp - tp.cast<float>().cast<double>()).norm();
  ASSERT_LT(tp_to_float_m, 1e-7);

  std::size_t cap = 0;
  for (int s = 0; s < 4; ++s)
    for (int ip = 0; ip < kViewBins; ++ip)
      for (int jp = 0; jp < kViewBins; ++jp) {
        const Eigen::Vector3d p = space.position_W(s, ip, jp);
        const Eigen::Vector3d ray = tp - p;
        const double off_normal = angle_between(p - tp, Eigen::Vector3d::UnitX());
        const bool in_cap =
            off_normal <= config.breakdown_angle_rad && map.contains(map.voxel_of(p));
        if (std::abs(off_normal - config.breakdown_angle_rad) < 1e-6) continue;  // undecidable here
        const auto counts = tensor.position_votes(ViewSpace::position_index(s, ip, jp));
        const std::uint32_t total =
            static_cast<std::uint32_t>(std::count(counts.begin(), counts.end(), 1u));
        EXPECT_EQ(
            std::count_if(counts.begin(), counts.end(), [](std::uint32_t v) { return v > 1; }), 0);
        if (!in_cap) {
          EXPECT_EQ(total, 0u) << s << " " << ip << " " << jp;
          continue;
        }
        ++cap;
        // Every voted orientation is within fov/2 of the ray, and the bin holding the ray's
        // own direction votes.
        for (int io = 0; io < kViewBins; ++io)
          for (int jo = 0; jo < kViewBins; ++jo) {
            if (counts[static_cast<std::size_t>(ViewSpace::orientation_index(io, jo))] != 0) {
              EXPECT_LE(angle_between(ViewSpace::axis_W(io, jo), ray), config.fov_rad / 2 + 1e-9);
            }
          }
        const Eigen::Vector3d u = ray.normalized();
        const double theta = std::acos(u.z());
        double phi = std::atan2(u.y(), u.x());
        if (phi < 0) phi += 2 * kPi;
        const int io = std::min(31, static_cast<int>(theta / (kPi / 32)));
        const int jo = std::min(31, static_cast<int>(phi / (2 * kPi / 32)));
        EXPECT_EQ(counts[static_cast<std::size_t>(ViewSpace::orientation_index(io, jo))], 1u);
        // A cone of 22.5 degrees covers about 3.8% of the sphere: 20-100 bins of 1024.
        EXPECT_GT(total, 10u);
        EXPECT_LT(total, 120u);
      }
  EXPECT_GT(cap, 500u);
  EXPECT_EQ(stats.visible_pairs, stats.cap_pairs);  // nothing occludes
}

TEST(ViewVotes, WallHidesThePositionsBehindIt) {
  VoxelGrid map = free_map();
  // Target at the origin facing +x; an occupied wall x in [0.20, 0.22], y > 0 only.
  set_box(&map, Eigen::Vector3d(0.201, 0.001, -1), Eigen::Vector3d(0.219, 1, 1),
          VoxelGrid::kOccupied);
  const ViewSpace space(Eigen::Vector3d::Zero(), {0.45});
  TargetSet target(1);
  target.mutable_position_W().col(0) = Eigen::Vector3f(0.0f, -0.001f, 0.011f);
  target.mutable_normal_W().col(0) = Eigen::Vector3f::UnitX();
  ViewVoter voter(Parallelism{1});
  ViewTensor tensor;
  voter.vote(target, map, space, ViewVoteConfig{}, &tensor);
  const Eigen::Vector3d tp = target.position_W().col(0).cast<double>();
  int hidden = 0, seen = 0;
  for (int ip = 0; ip < kViewBins; ++ip)
    for (int jp = 0; jp < kViewBins; ++jp) {
      const Eigen::Vector3d p = space.position_W(0, ip, jp);
      if (angle_between(p - tp, Eigen::Vector3d::UnitX()) > deg_to_rad(69.0)) continue;
      if (!map.contains(map.voxel_of(p))) continue;
      // Where the ray crosses the wall's planes x = 0.20 and 0.22.
      const auto counts = tensor.position_votes(ViewSpace::position_index(0, ip, jp));
      const bool voted =
          std::any_of(counts.begin(), counts.end(), [](std::uint32_t v) { return v > 0; });
      const double y_at_20 = tp.y() + (p.y() - tp.y()) * (0.20 - tp.x()) / (p.x() - tp.x());
      const double y_at_22 = tp.y() + (p.y() - tp.y()) * (0.22 - tp.x()) / (p.x() - tp.x());
      if (p.x() > 0.23 && std::min(y_at_20, y_at_22) > 0.03) {
        EXPECT_FALSE(voted) << ip << " " << jp;
        ++hidden;
      } else if (std::max(y_at_20, y_at_22) < -0.03 || p.x() < 0.18) {
        EXPECT_TRUE(voted) << ip << " " << jp;
        ++seen;
      }
    }
  EXPECT_GT(hidden, 20);
  EXPECT_GT(seen, 20);
}

TEST(ViewVotes, ConfigValidation) {
  std::string error;
  EXPECT_TRUE(ViewVoteConfig{}.is_valid(&error));
  ViewVoteConfig c;
  c.occlusion_start_m = 0.06;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_THAT(error, HasSubstr("occlusion_start_m"));
  c = {};
  c.breakdown_angle_rad = 2.0;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_THAT(error, HasSubstr("breakdown_angle_rad"));
  c = {};
  c.max_range_m = 0.01;
  EXPECT_FALSE(c.is_valid(&error));
  EXPECT_THAT(error, HasSubstr("max_range_m"));
  ScannerConfig scanner;
  scanner.fov_rad = deg_to_rad(30.0);
  scanner.max_range_m = 2.0;
  const ViewVoteConfig s = ViewVoteConfig::for_scanner(scanner);
  EXPECT_EQ(s.fov_rad, scanner.fov_rad);
  EXPECT_EQ(s.max_range_m, 2.0);
  EXPECT_EQ(s.breakdown_angle_rad, scanner.breakdown_angle_rad);
  ViewVoter voter;
  ViewTensor tensor;
  EXPECT_THROW(voter.vote(TargetSet(), free_map(), test_space(), c, &tensor),
               std::invalid_argument);
}

TEST(ViewVotes, NoTargetsGiveAnAllZeroTensor) {
  ViewVoter voter;
  ViewTensor tensor(4);
  tensor.mutable_votes()[12345] = 7;  // overwritten
  const ViewVoteStats stats =
      voter.vote(TargetSet(), free_map(), test_space(), ViewVoteConfig{}, &tensor);
  EXPECT_EQ(stats.votes, 0u);
  EXPECT_EQ(std::count(tensor.votes().begin(), tensor.votes().end(), 0u),
            static_cast<std::ptrdiff_t>(tensor.size()));
}

// ---------------------------------------------------------------------------------------------
// The viewpoint space.

TEST(ViewSpace, LayoutAndTables) {
  const ViewSpace space = test_space();
  EXPECT_EQ(space.size(), 4u * 32 * 32 * 32 * 32);
  EXPECT_EQ(ViewTensor(4).size(), space.size());
  std::mt19937_64 rng(9);
  std::uniform_int_distribution<int> bin(0, 31), sphere(0, 3);
  for (int k = 0; k < 200; ++k) {
    const ViewIndex v{sphere(rng), bin(rng), bin(rng), bin(rng), bin(rng)};
    const std::size_t flat = ViewTensor::index(v);
    EXPECT_EQ(ViewTensor::unravel(flat), v);
    EXPECT_EQ(flat / kViewOrientations, ViewSpace::position_index(v.s, v.ip, v.jp));
    const double th = (v.ip + 0.5) * kPi / 32, ph = (v.jp + 0.5) * kPi / 16;
    const Eigen::Vector3d expect =
        space.centre_W() +
        space.radii_m()[static_cast<std::size_t>(v.s)] *
            Eigen::Vector3d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    EXPECT_LT((space.position_W(v.s, v.ip, v.jp) - expect).norm(), 1e-12);
    EXPECT_NEAR(ViewSpace::axis_W(v.io, v.jo).norm(), 1.0, 1e-12);
  }
  // Bin 0 is next to +z, the last bin of phi just below +x (from +x toward +y).
  EXPECT_GT(ViewSpace::axis_W(0, 0).z(), 0.99);
  EXPECT_LT(ViewSpace::axis_W(31, 0).z(), -0.99);
  EXPECT_GT(ViewSpace::axis_W(16, 0).x(), 0.99);
  EXPECT_GT(ViewSpace::axis_W(16, 0).y(), 0.0);
  EXPECT_LT(ViewSpace::axis_W(16, 31).y(), 0.0);
  EXPECT_THROW(ViewSpace(Eigen::Vector3d::Zero(), {}), std::invalid_argument);
  EXPECT_THROW(ViewSpace(Eigen::Vector3d::Zero(), {0.3, -1.0}), std::invalid_argument);
}

TEST(ViewSpace, DefaultRadii) {
  ScannerConfig scanner;  // 0.05 .. 3 m
  // A small object (5 cm half-diagonal): the paper's 30/40/50/60 cm.
  Aabb small{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.06, 0.06, 0.05)};
  std::vector<double> r = default_sphere_radii_m(small, scanner);
  ASSERT_EQ(r.size(), 4u);
  EXPECT_NEAR(r[0], 0.30, 1e-12);
  EXPECT_NEAR(r[3], 0.60, 1e-12);
  EXPECT_NEAR(r[1], 0.40, 1e-12);
  EXPECT_NEAR(r[2], 0.50, 1e-12);
  // A box of the table's size (0.21 x 0.37 x 0.245 m, half-diagonal 0.245 m) is inside the
  // paper's second sphere by more than the minimum range: the paper's radii too.
  Aabb table{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.21, 0.37, 0.245)};
  r = default_sphere_radii_m(table, scanner, 4);
  EXPECT_NEAR(r[0], 0.30, 1e-12);
  EXPECT_NEAR(r[1], 0.40, 1e-12);
  EXPECT_NEAR(r[3], 0.60, 1e-12);
  // A long box (0.8 x 0.1 x 0.1 m, half-diagonal 0.41 m) would cut the second sphere: spheres
  // 1-3 move out to clear it by the minimum range, 10 cm apart.
  Aabb bar{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.8, 0.1, 0.1)};
  const double bar_clear = scanner.min_range_m + 0.5 * bar.size().norm() + 0.01;
  r = default_sphere_radii_m(bar, scanner, 4);
  EXPECT_NEAR(r[0], 0.30, 1e-12);
  EXPECT_NEAR(r[1], bar_clear, 1e-12);
  EXPECT_NEAR(r[3], bar_clear + 0.20, 1e-12);
  // A tall box (the chair's, half-diagonal 0.579 m): the inner sphere stays at 0.30 m (under the
  // seat), the next one clears the box by the minimum range, the others 10 cm further each.
  Aabb chair{Eigen::Vector3d(0.545, -0.255, 0.005), Eigen::Vector3d(1.055, 0.255, 0.91)};
  const double h = 0.5 * chair.size().norm();
  r = default_sphere_radii_m(chair, scanner, 4);
  EXPECT_NEAR(r[0], 0.30, 1e-12);
  EXPECT_NEAR(r[1], scanner.min_range_m + h + 0.01, 1e-12);
  EXPECT_NEAR(r[2], r[1] + 0.10, 1e-12);
  EXPECT_NEAR(r[3], r[1] + 0.20, 1e-12);
  // One sphere: the one beyond the box.
  r = default_sphere_radii_m(chair, scanner, 1);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_NEAR(r[0], scanner.min_range_m + h + 0.01, 1e-12);
  // A short-range scanner clamps them.
  scanner.max_range_m = 0.5;
  r = default_sphere_radii_m(chair, scanner, 4);
  EXPECT_NEAR(r[0], 0.30, 1e-12);
  EXPECT_DOUBLE_EQ(r[2], 0.5);
  EXPECT_DOUBLE_EQ(r[3], 0.5);
  // A long minimum range lifts them: the inner sphere beyond it, the outer one beyond the box.
  scanner = ScannerConfig{};
  scanner.min_range_m = 0.5;
  r = default_sphere_radii_m(small, scanner, 2);
  EXPECT_NEAR(r[0], 0.60, 1e-12);
  EXPECT_GT(r[1], 0.5 + 0.5 * small.size().norm());
  const ViewSpace space = ViewSpace::for_object(chair, ScannerConfig{});
  EXPECT_TRUE(space.centre_W().isApprox(chair.center()));
  EXPECT_EQ(space.sphere_count(), 4);
}

}  // namespace
}  // namespace insitu
