// The ray-integration kernel against independent truth: a brute-force segment/voxel overlap test
// for the traversed set, hand-worked cases, and the scalar reference for the optimised kernel.

#include "kernels/voxel_raycast.h"

#include <cstdint>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

using Voxel = std::tuple<int, int, int>;

Voxel key(const Eigen::Vector3i& v) { return {v.x(), v.y(), v.z()}; }

std::set<Voxel> voxels_in(const VoxelGrid& grid, std::uint8_t state) {
  std::set<Voxel> out;
  for (std::size_t i = 0; i < grid.size(); ++i)
    if (grid.states()[i] == state) out.insert(key(grid.voxel_of_index(i)));
  return out;
}

// Brute force: the voxels whose interior the segment o -> e overlaps over a positive length
// (slab test against every voxel of the grid).
std::set<Voxel> voxels_on_segment(const VoxelGrid& grid, const Eigen::Vector3d& o,
                                  const Eigen::Vector3d& e) {
  std::set<Voxel> out;
  const Eigen::Vector3d d = e - o;
  const double res = grid.resolution_m();
  for (int k = 0; k < grid.dims().z(); ++k)
    for (int j = 0; j < grid.dims().y(); ++j)
      for (int i = 0; i < grid.dims().x(); ++i) {
        const Eigen::Vector3d lo = grid.origin_W() + Eigen::Vector3d(i, j, k) * res;
        const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(res);
        double t0 = 0.0, t1 = 1.0;
        bool hit = true;
        for (int a = 0; a < 3 && hit; ++a) {
          if (d[a] == 0.0) {
            hit = o[a] >= lo[a] && o[a] < hi[a];
          } else {
            double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
          }
        }
        if (hit && t0 < t1) out.insert({i, j, k});
      }
  return out;
}

TEST(VoxelRaycast, AxisAlignedRayMarksExactlyItsVoxels) {
  // 10 x 10 x 10 voxels of 0.1 m over [0, 1]^3.
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  ASSERT_EQ(grid.dims(), Eigen::Vector3i(10, 10, 10));
  const Eigen::Vector3d origin(0.05, 0.55, 0.55);  // centre of voxel (0, 5, 5)
  const Eigen::Vector3d end(0.75, 0.55, 0.55);     // in voxel (7, 5, 5)
  const std::uint8_t hit = 1;
  integrate_rays(1, origin, &end, &hit, OccupiedPolicy::kLatestScanWins, {}, grid);

  std::set<Voxel> expected_free;
  for (int i = 0; i <= 6; ++i) expected_free.insert({i, 5, 5});
  EXPECT_EQ(voxels_in(grid, VoxelGrid::kFree), expected_free);
  EXPECT_EQ(voxels_in(grid, VoxelGrid::kOccupied), (std::set<Voxel>{{7, 5, 5}}));
  EXPECT_EQ(grid.count(VoxelGrid::kUnknown), 1000u - 8u);  // the region behind stays unknown
}

TEST(VoxelRaycast, NegativeDirectionAndFreeOnlyRay) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  // Along -z from voxel (3, 2, 9) to voxel (3, 2, 4), not a hit (e.g. beyond range).
  const Eigen::Vector3d origin(0.35, 0.25, 0.95), end(0.35, 0.25, 0.42);
  const std::uint8_t free_only = 0;
  integrate_rays(1, origin, &end, &free_only, OccupiedPolicy::kLatestScanWins, {}, grid);
  std::set<Voxel> expected_free;
  for (int k = 5; k <= 9; ++k) expected_free.insert({3, 2, k});
  EXPECT_EQ(voxels_in(grid, VoxelGrid::kFree), expected_free);
  EXPECT_EQ(grid.count(VoxelGrid::kOccupied), 0u);
  EXPECT_EQ(grid.state(3, 2, 4), VoxelGrid::kUnknown);  // the end voxel is not passed
}

TEST(VoxelRaycast, SameVoxelRayOnlyMarksItsHit) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  const Eigen::Vector3d origin(0.51, 0.52, 0.53), end(0.58, 0.57, 0.56);
  const std::uint8_t hit = 1;
  integrate_rays(1, origin, &end, &hit, OccupiedPolicy::kLatestScanWins, {}, grid);
  EXPECT_EQ(grid.count(VoxelGrid::kFree), 0u);
  EXPECT_EQ(voxels_in(grid, VoxelGrid::kOccupied), (std::set<Voxel>{{5, 5, 5}}));
}

TEST(VoxelRaycast, ClipsToTheGridBox) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  const std::uint8_t hit = 1;
  {  // From outside, through the box along +x, hitting beyond it: a full row free, no hit.
    const Eigen::Vector3d origin(-2.0, 0.15, 0.85), end(3.0, 0.15, 0.85);
    integrate_rays(1, origin, &end, &hit, OccupiedPolicy::kLatestScanWins, {}, grid);
    std::set<Voxel> expected_free;
    for (int i = 0; i < 10; ++i) expected_free.insert({i, 1, 8});
    EXPECT_EQ(voxels_in(grid, VoxelGrid::kFree), expected_free);
    EXPECT_EQ(grid.count(VoxelGrid::kOccupied), 0u);
  }
  grid.fill(VoxelGrid::kUnknown);
  {  // From outside to a hit inside: free from the entry voxel, the hit occupied.
    const Eigen::Vector3d origin(0.45, 0.45, -1.0), end(0.45, 0.45, 0.33);
    integrate_rays(1, origin, &end, &hit, OccupiedPolicy::kLatestScanWins, {}, grid);
    EXPECT_EQ(voxels_in(grid, VoxelGrid::kFree), (std::set<Voxel>{{4, 4, 0}, {4, 4, 1}, {4, 4, 2}}));
    EXPECT_EQ(voxels_in(grid, VoxelGrid::kOccupied), (std::set<Voxel>{{4, 4, 3}}));
  }
  grid.fill(VoxelGrid::kUnknown);
  {  // Entirely outside, and a ray stopping short of the box: nothing changes.
    const Eigen::Vector3d origins[2] = {{-1.0, 2.0, 0.5}, {0.5, 0.5, -1.0}};
    const Eigen::Vector3d ends[2] = {{2.0, 2.0, 0.5}, {0.5, 0.5, -0.2}};
    const std::uint8_t hits[2] = {1, 1};
    for (int r = 0; r < 2; ++r)
      integrate_rays(1, origins[r], &ends[r], &hits[r], OccupiedPolicy::kLatestScanWins, {}, grid);
    EXPECT_EQ(grid.count(VoxelGrid::kUnknown), grid.size());
  }
}

TEST(VoxelRaycast, HitWinsOverPassWithinAScanWhateverTheOrder) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  const Eigen::Vector3d origin(0.05, 0.55, 0.55);
  // Ray 0 ends (hits) in voxel (4, 5, 5); ray 1 passes it on its way to (8, 5, 5).
  const Eigen::Vector3d ends[2] = {{0.45, 0.55, 0.55}, {0.85, 0.55, 0.55}};
  const std::uint8_t hits[2] = {1, 1};
  for (int order = 0; order < 2; ++order) {
    grid.fill(VoxelGrid::kUnknown);
    const Eigen::Vector3d e[2] = {ends[order], ends[1 - order]};
    const std::uint8_t h[2] = {hits[order], hits[1 - order]};
    integrate_rays(2, origin, e, h, OccupiedPolicy::kLatestScanWins, {}, grid);
    EXPECT_EQ(grid.state(4, 5, 5), VoxelGrid::kOccupied) << "order " << order;
    EXPECT_EQ(grid.state(8, 5, 5), VoxelGrid::kOccupied);
    EXPECT_EQ(grid.state(5, 5, 5), VoxelGrid::kFree);
  }
}

TEST(VoxelRaycast, PolicyDecidesWhatALaterScanDoesToOccupiedVoxels) {
  const Eigen::Vector3d origin(0.05, 0.55, 0.55);
  const Eigen::Vector3d first_end(0.45, 0.55, 0.55), second_end(0.85, 0.55, 0.55);
  const std::uint8_t hit = 1;
  for (OccupiedPolicy policy : {OccupiedPolicy::kLatestScanWins, OccupiedPolicy::kKeepOccupied}) {
    VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
    integrate_rays(1, origin, &first_end, &hit, policy, {}, grid);
    ASSERT_EQ(grid.state(4, 5, 5), VoxelGrid::kOccupied);
    integrate_rays(1, origin, &second_end, &hit, policy, {}, grid);  // a later scan passes it
    EXPECT_EQ(grid.state(4, 5, 5), policy == OccupiedPolicy::kLatestScanWins
                                       ? VoxelGrid::kFree
                                       : VoxelGrid::kOccupied);
    EXPECT_EQ(grid.state(8, 5, 5), VoxelGrid::kOccupied);
  }
}

TEST(VoxelRaycast, TraversalMatchesBruteForceSegmentOverlap) {
  std::mt19937_64 rng(20240611);
  // A grid whose origin is not on any lattice, with anisotropic dims.
  VoxelGrid grid(Aabb{Eigen::Vector3d(-0.31, 0.17, -0.149), Eigen::Vector3d(0.6, 0.94, 0.48)},
                 0.07);
  const Aabb box = grid.box_W();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto random_point = [&](double margin_m) {
    Eigen::Vector3d p;
    for (int a = 0; a < 3; ++a)
      p[a] = box.min[a] - margin_m + unit(rng) * (box.max[a] - box.min[a] + 2 * margin_m);
    return p;
  };
  for (int trial = 0; trial < 600; ++trial) {
    const Eigen::Vector3d o = random_point(trial % 4 == 0 ? 0.5 : 0.0);
    Eigen::Vector3d e = random_point(0.3);
    // Rays parallel to one or two axes (zero direction components) too.
    if (trial % 5 == 1) e.y() = o.y();
    if (trial % 5 == 2) e.x() = o.x(), e.z() = o.z();
    const std::uint8_t is_hit = trial % 2;

    std::set<Voxel> expected_free = voxels_on_segment(grid, o, e);
    std::set<Voxel> expected_occupied;
    const Eigen::Vector3i end_voxel = grid.voxel_of(e);
    if (grid.contains(end_voxel)) {
      expected_free.erase(key(end_voxel));
      if (is_hit) expected_occupied.insert(key(end_voxel));
    }
    for (bool reference : {false, true}) {
      grid.fill(VoxelGrid::kUnknown);
      if (reference)
        integrate_rays_reference(1, o, &e, &is_hit, OccupiedPolicy::kLatestScanWins, grid);
      else
        integrate_rays(1, o, &e, &is_hit, OccupiedPolicy::kLatestScanWins, {}, grid);
      ASSERT_EQ(voxels_in(grid, VoxelGrid::kFree), expected_free)
          << "trial " << trial << (reference ? " (reference)" : "");
      ASSERT_EQ(voxels_in(grid, VoxelGrid::kOccupied), expected_occupied) << "trial " << trial;
    }
  }
}

TEST(VoxelRaycast, OptimisedKernelEqualsReferenceExactly) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  VoxelGrid initial(Aabb{Eigen::Vector3d(-0.503, -0.41, 0.007), Eigen::Vector3d(0.61, 0.52, 0.83)},
                    0.02);
  const Aabb box = initial.box_W();
  // Earlier scans' states, so that the policies matter.
  std::uniform_int_distribution<int> state(0, 2);
  for (auto& s : initial.mutable_states()) s = static_cast<std::uint8_t>(state(rng));

  for (int scan = 0; scan < 4; ++scan) {
    // Scan 3's origin is outside the grid.
    const Eigen::Vector3d origin =
        scan == 3 ? Eigen::Vector3d(-0.9, 0.1, 1.2)
                  : Eigen::Vector3d(box.min + (box.max - box.min).cwiseProduct(
                                                  Eigen::Vector3d(unit(rng), unit(rng), unit(rng))));
    const std::size_t n = 20000 + 777 * scan;
    std::vector<Eigen::Vector3d> ends(n);
    std::vector<std::uint8_t> hits(n);
    for (std::size_t r = 0; r < n; ++r) {
      for (int a = 0; a < 3; ++a)
        ends[r][a] = box.min[a] - 0.2 + unit(rng) * (box.max[a] - box.min[a] + 0.4);
      if (r % 50 == 7) ends[r].z() = origin.z();  // parallel to the xy plane
      if (r % 50 == 8) ends[r].x() = origin.x(), ends[r].y() = origin.y();  // along z
      hits[r] = unit(rng) < 0.8;
    }
    for (OccupiedPolicy policy : {OccupiedPolicy::kLatestScanWins, OccupiedPolicy::kKeepOccupied}) {
      VoxelGrid expected = initial;
      integrate_rays_reference(n, origin, ends.data(), hits.data(), policy, expected);
      ASSERT_NE(expected.count(VoxelGrid::kFree), initial.count(VoxelGrid::kFree));
      for (int threads : {1, 2, 3, 8}) {
        VoxelGrid got = initial;
        integrate_rays(n, origin, ends.data(), hits.data(), policy, Parallelism{threads}, got);
        ASSERT_TRUE(std::equal(got.states().begin(), got.states().end(),
                               expected.states().begin()))
            << "scan " << scan << " threads " << threads;
      }
    }
  }
}

TEST(VoxelRaycast, NonFiniteRaysOnlyLoseTheirFreeSpace) {
  VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d origin(0.05, 0.05, 0.05);
  const Eigen::Vector3d ends[3] = {{nan, 0.5, 0.5}, {inf, 0.5, 0.5}, {0.05, 0.05, 0.05}};
  const std::uint8_t hits[3] = {1, 1, 1};
  integrate_rays(3, origin, ends, hits, OccupiedPolicy::kLatestScanWins, {2}, grid);
  EXPECT_EQ(grid.count(VoxelGrid::kFree), 0u);
  EXPECT_EQ(voxels_in(grid, VoxelGrid::kOccupied), (std::set<Voxel>{{0, 0, 0}}));
}

}  // namespace
}  // namespace insitu
