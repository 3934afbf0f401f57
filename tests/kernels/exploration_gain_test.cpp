// The MER exploration gain against independent truth: hand-worked rays (k unknown voxels before
// the target, an occupied one, outside the cone, out of range, outside the grid), a brute-force
// segment/voxel overlap over the unbounded lattice, and the scalar reference for both fast forms.

#include "kernels/exploration_gain.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace insitu {
namespace {

// The three implementations on the same input.
struct Gains {
  std::vector<double> fast, scratch, reference;
};

Gains all_gains(const VoxelGrid& map, const std::vector<std::uint32_t>& index,
                const std::vector<float>& weight, const std::vector<Pose>& poses,
                const ExplorationGainConfig& config, int threads = 2) {
  Gains g;
  g.fast.assign(poses.size(), -1.0);
  g.scratch.assign(poses.size(), -1.0);
  g.reference.assign(poses.size(), -1.0);
  exploration_gain(map, index.size(), index.data(), weight.data(), poses.size(), poses.data(),
                   config, Parallelism{threads}, g.fast.data());
  ExplorationGain scorer;
  scorer.compute(map, index.size(), index.data(), weight.data(), poses.size(), poses.data(),
                 config, Parallelism{threads}, g.scratch.data());
  exploration_gain_reference(map, index.size(), index.data(), weight.data(), poses.size(),
                             poses.data(), config, g.reference.data());
  return g;
}

// A scanner at o_W looking along +x_W (z_S = x_W).
Pose looking_along_x(const Eigen::Vector3d& o_W) {
  Pose X = Pose::Identity();
  X.linear().col(0) = Eigen::Vector3d::UnitY();
  X.linear().col(1) = Eigen::Vector3d::UnitZ();
  X.linear().col(2) = Eigen::Vector3d::UnitX();
  X.translation() = o_W;
  return X;
}

Pose look_at(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W) {
  const Eigen::Vector3d z = (target_W - eye_W).normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(z);
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
  x.normalize();
  Pose X = Pose::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = z.cross(x);
  X.linear().col(2) = z;
  X.translation() = eye_W;
  return X;
}

class AnalyticRay : public ::testing::Test {
 protected:
  // 40 x 10 x 10 voxels of 0.1 m over [0, 4] x [0, 1] x [0, 1], all free; the scanner in the
  // centre of voxel (1, 5, 5) looking along +x; the target voxel (30, 5, 5), 2.9 m ahead.
  AnalyticRay() : map_(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d(4, 1, 1)}, 0.1) {
    map_.fill(VoxelGrid::kFree);
    config_.fov_rad = deg_to_rad(45.0);
    config_.min_range_m = 0.05;
    config_.max_range_m = 3.5;
    config_.prior_occupancy = 0.3;
    target_ = static_cast<std::uint32_t>(map_.index(30, 5, 5));
    map_.mutable_states()[target_] = VoxelGrid::kUnknown;
    pose_ = looking_along_x({0.15, 0.55, 0.55});
  }
  void set(int i, int j, int k, std::uint8_t state) {
    map_.mutable_states()[map_.index(i, j, k)] = state;
  }
  // gain of pose_ with the target alone at weight w, checked equal across the three versions.
  double gain(const Pose& pose, float w = 2.5f) {
    const Gains g = all_gains(map_, {target_}, {w}, {pose}, config_);
    EXPECT_NEAR(g.fast[0], g.reference[0], 1e-15);
    EXPECT_NEAR(g.scratch[0], g.reference[0], 1e-15);
    return g.reference[0];
  }
  double gain() { return gain(pose_); }

  VoxelGrid map_;
  ExplorationGainConfig config_;
  std::uint32_t target_;
  Pose pose_;
};

TEST_F(AnalyticRay, FreeLineOfSightSeesTheWholeWeight) { EXPECT_DOUBLE_EQ(gain(), 2.5); }

TEST_F(AnalyticRay, KUnknownVoxelsBeforeTheTargetGiveWTimesOneMinusPToTheK) {
  const double q = 1.0 - config_.prior_occupancy;
  for (int k : {1, 3, 7}) {
    map_.fill(VoxelGrid::kFree);
    set(30, 5, 5, VoxelGrid::kUnknown);
    for (int i = 0; i < k; ++i) set(12 + 2 * i, 5, 5, VoxelGrid::kUnknown);
    EXPECT_NEAR(gain(), 2.5 * std::pow(q, k), 1e-14) << k;
  }
  // Unknown voxels beside the ray, behind the target, and the target's own state change nothing.
  map_.fill(VoxelGrid::kFree);
  set(20, 6, 5, VoxelGrid::kUnknown);
  set(20, 5, 4, VoxelGrid::kOccupied);
  set(31, 5, 5, VoxelGrid::kOccupied);
  set(30, 5, 5, VoxelGrid::kOccupied);
  EXPECT_DOUBLE_EQ(gain(), 2.5);
  // The scanner's own voxel is the first on the ray.
  set(1, 5, 5, VoxelGrid::kUnknown);
  EXPECT_NEAR(gain(), 2.5 * q, 1e-15);
}

TEST_F(AnalyticRay, ThickUnknownRegionsCrossedInBlocks) {
  // Voxels 8..29 of the row unknown, in whole 8^3 blocks and beyond: 22 unknown voxels.
  const double q = 1.0 - config_.prior_occupancy;
  for (int i = 8; i < 30; ++i)
    for (int j = 0; j < 10; ++j)
      for (int k = 0; k < 10; ++k) set(i, j, k, VoxelGrid::kUnknown);
  EXPECT_NEAR(gain(), 2.5 * std::pow(q, 22), 1e-15);
  // Unknown up to the end of the row: the target's whole 8^3 block is unknown too.
  for (int i = 30; i < 40; ++i)
    for (int j = 0; j < 10; ++j)
      for (int k = 0; k < 10; ++k) set(i, j, k, VoxelGrid::kUnknown);
  EXPECT_NEAR(gain(), 2.5 * std::pow(q, 22), 1e-15);
  // A whole occupied block on the way.
  for (int i = 16; i < 24; ++i)
    for (int j = 0; j < 8; ++j)
      for (int k = 0; k < 8; ++k) set(i, j, k, VoxelGrid::kOccupied);
  EXPECT_EQ(gain(), 0.0);
}

TEST_F(AnalyticRay, AnOccupiedVoxelBeforeTheTargetHidesIt) {
  set(17, 5, 5, VoxelGrid::kOccupied);
  EXPECT_EQ(gain(), 0.0);
  set(17, 5, 5, VoxelGrid::kFree);
  set(2, 5, 5, VoxelGrid::kOccupied);  // right in front of the scanner
  EXPECT_EQ(gain(), 0.0);
}

TEST_F(AnalyticRay, OutsideTheConeOrTheRangeSeesNothing) {
  // The target's centre is 2.9 m ahead on the axis. Turn the scanner by 23 deg (> 22.5) about
  // y: outside; by 22 deg: inside.
  auto turned = [&](double deg) {
    Pose X = pose_;
    X.linear() = Eigen::AngleAxisd(deg_to_rad(deg), Eigen::Vector3d::UnitY()).toRotationMatrix() *
                 pose_.linear();
    return X;
  };
  EXPECT_EQ(gain(turned(23.0)), 0.0);
  EXPECT_DOUBLE_EQ(gain(turned(22.0)), 2.5);
  EXPECT_EQ(gain(turned(180.0)), 0.0);  // looking away
  // Range: 2.9 m from the scanner.
  config_.max_range_m = 2.85;
  EXPECT_EQ(gain(), 0.0);
  config_.max_range_m = 2.95;
  EXPECT_DOUBLE_EQ(gain(), 2.5);
  config_.min_range_m = 2.92;
  EXPECT_EQ(gain(), 0.0);
  // A wide cone (fov = pi) sees a half-space.
  config_ = ExplorationGainConfig{};
  config_.fov_rad = kPi;
  EXPECT_DOUBLE_EQ(gain(turned(89.0)), 2.5);
  EXPECT_EQ(gain(turned(91.0)), 0.0);
}

TEST_F(AnalyticRay, VoxelsOutsideTheGridAreUnknown) {
  // The scanner 0.55 m before the grid's x = 0 face: 6 voxels of the lattice outside (x indices
  // -6 .. -1) before the ray enters; the target is then 3.45 m away.
  const double q = 1.0 - config_.prior_occupancy;
  config_.max_range_m = 4.0;
  EXPECT_NEAR(gain(looking_along_x({-0.55, 0.55, 0.55})), 2.5 * std::pow(q, 6), 1e-15);
  // Outside through another face: from below, up through z = 0 to voxel (30, 5, 5).
  Pose up = look_at({3.05, 0.55, -0.25}, map_.center_W({30, 5, 5}));
  EXPECT_NEAR(gain(up), 2.5 * std::pow(q, 3), 1e-15);
}

TEST_F(AnalyticRay, PriorZeroAndOne) {
  for (int i = 10; i < 20; ++i) set(i, 5, 5, VoxelGrid::kUnknown);
  config_.prior_occupancy = 0.0;
  EXPECT_DOUBLE_EQ(gain(), 2.5);
  config_.prior_occupancy = 1.0;
  EXPECT_EQ(gain(), 0.0);
}

// Brute force over the unbounded lattice: every voxel in the segment's bounding box whose
// interior the segment o -> c overlaps over a positive length (slab test), v excluded.
double see_brute_force(const VoxelGrid& map, const Eigen::Vector3d& o, const Eigen::Vector3i& v,
                       double prior) {
  const Eigen::Vector3d c = map.center_W(v);
  const Eigen::Vector3d d = c - o;
  const double res = map.resolution_m();
  const Eigen::Vector3i a = map.voxel_of(o);
  Eigen::Vector3i lo, hi;
  for (int x = 0; x < 3; ++x) lo[x] = std::min(a[x], v[x]), hi[x] = std::max(a[x], v[x]);
  double see = 1.0;
  for (int k = lo.z(); k <= hi.z(); ++k)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int i = lo.x(); i <= hi.x(); ++i) {
        if (Eigen::Vector3i(i, j, k) == v) continue;
        const Eigen::Vector3d vlo = map.origin_W() + Eigen::Vector3d(i, j, k) * res;
        double t0 = 0.0, t1 = 1.0;
        for (int x = 0; x < 3; ++x) {
          if (d[x] == 0.0) {
            if (!(o[x] >= vlo[x] && o[x] < vlo[x] + res)) t1 = -1.0;
            continue;
          }
          double ta = (vlo[x] - o[x]) / d[x], tb = (vlo[x] + res - o[x]) / d[x];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
        }
        if (!(t0 < t1)) continue;
        const std::uint8_t s = map.state(i, j, k);
        if (s == VoxelGrid::kOccupied) return 0.0;
        if (s == VoxelGrid::kUnknown) see *= 1.0 - prior;
      }
  return see;
}

// A map with large free, unknown and occupied regions (whole blocks and ragged borders) and
// scattered voxels of each state.
VoxelGrid structured_map(const Aabb& box, double res, std::uint64_t seed) {
  VoxelGrid map(box, res);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3i n = map.dims();
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        // Free on the low-x side (a wavy border), unknown beyond.
        const double border = 0.45 * n.x() + 3.0 * std::sin(0.3 * j) * std::cos(0.2 * k);
        std::uint8_t s = i < border ? VoxelGrid::kFree : VoxelGrid::kUnknown;
        // Scattered voxels of every state in the lower third only, so that the rest has
        // whole blocks of one state (the scratch form skips those).
        const double r = k < n.z() / 3 ? u(rng) : 1.0;
        if (r < 0.01) s = VoxelGrid::kOccupied;
        else if (r < 0.03) s = VoxelGrid::kFree;
        else if (r < 0.05) s = VoxelGrid::kUnknown;
        map.mutable_states()[map.index(i, j, k)] = s;
      }
  // Two occupied boxes.
  for (int k = n.z() / 4; k < n.z() / 2; ++k)
    for (int j = n.y() / 3; j < n.y() / 2; ++j)
      for (int i = n.x() / 5; i < n.x() / 3; ++i)
        map.mutable_states()[map.index(i, j, k)] = VoxelGrid::kOccupied;
  for (int k = n.z() / 2; k < 3 * n.z() / 4; ++k)
    for (int j = n.y() / 2; j < 2 * n.y() / 3; ++j)
      for (int i = 2 * n.x() / 3; i < 3 * n.x() / 4; ++i)
        map.mutable_states()[map.index(i, j, k)] = VoxelGrid::kOccupied;
  return map;
}

struct Problem {
  std::vector<std::uint32_t> index;
  std::vector<float> weight;
  std::vector<Pose> poses;
};

// Listed voxels in the unknown part (input order shuffled), poses around the map (some outside
// it) looking roughly at the unknown part.
Problem random_problem(const VoxelGrid& map, std::size_t voxels, std::size_t poses,
                       std::uint64_t seed) {
  Problem pr;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<std::size_t> any(0, map.size() - 1);
  while (pr.index.size() < voxels) {
    const std::size_t i = any(rng);
    if (map.states()[i] != VoxelGrid::kUnknown && u(rng) > 0.05) continue;
    pr.index.push_back(static_cast<std::uint32_t>(i));
    pr.weight.push_back(static_cast<float>(1 + static_cast<int>(8 * u(rng))));
  }
  const Aabb box = map.box_W();
  const Eigen::Vector3d look = box.min + Eigen::Vector3d(0.7, 0.5, 0.5).cwiseProduct(box.size());
  for (std::size_t p = 0; p < poses; ++p) {
    // Eyes over the box grown by 20 % on each side (some outside the grid).
    Eigen::Vector3d eye;
    for (int a = 0; a < 3; ++a)
      eye[a] = box.min[a] + (-0.2 + 1.4 * u(rng) * (a == 0 ? 0.6 : 1.0)) * box.size()[a];
    Eigen::Vector3d target = look;
    for (int a = 0; a < 3; ++a) target[a] += (u(rng) - 0.5) * 0.4 * box.size()[a];
    pr.poses.push_back(look_at(eye, target));
  }
  return pr;
}

TEST(ExplorationGain, BruteForceSegmentOverlapGivesTheSameVisibility) {
  const VoxelGrid map = structured_map(Aabb{Eigen::Vector3d(-0.3, 0.1, 0.0),
                                            Eigen::Vector3d(0.9, 0.9, 0.7)}, 0.04, 11);
  ExplorationGainConfig config;
  config.fov_rad = deg_to_rad(60.0);
  config.max_range_m = 2.0;
  config.prior_occupancy = 0.2;
  const Problem pr = random_problem(map, 60, 12, 12);
  int seen = 0;
  for (std::size_t p = 0; p < pr.poses.size(); ++p)
    for (std::size_t i = 0; i < pr.index.size(); ++i) {
      const Gains g = all_gains(map, {pr.index[i]}, {1.0f}, {pr.poses[p]}, config, 1);
      const Eigen::Vector3i v = map.voxel_of_index(pr.index[i]);
      const Eigen::Vector3d d = map.center_W(v) - pr.poses[p].translation();
      const bool in_view = d.norm() >= config.min_range_m && d.norm() <= config.max_range_m &&
                           pr.poses[p].linear().col(2).dot(d.normalized()) >=
                               std::cos(0.5 * config.fov_rad);
      const double truth =
          in_view ? see_brute_force(map, pr.poses[p].translation(), v, config.prior_occupancy)
                  : 0.0;
      seen += truth > 0.0;
      EXPECT_NEAR(g.reference[0], truth, 1e-12 * std::max(truth, 1e-300)) << p << " " << i;
      EXPECT_NEAR(g.fast[0], truth, 1e-12 * std::max(truth, 1e-300)) << p << " " << i;
      EXPECT_NEAR(g.scratch[0], truth, 1e-12 * std::max(truth, 1e-300)) << p << " " << i;
    }
  EXPECT_GT(seen, 20);  // the case is not vacuous
}

TEST(ExplorationGain, FastFormsMatchTheReference) {
  const VoxelGrid map = structured_map(Aabb{Eigen::Vector3d(-1.0, -0.8, 0.0),
                                            Eigen::Vector3d(1.3, 1.4, 1.6)}, 0.04, 21);
  const Problem pr = random_problem(map, 3000, 60, 22);
  for (double prior : {0.0, 0.1, 0.5, 0.9}) {
    ExplorationGainConfig config;
    config.prior_occupancy = prior;
    const Gains g = all_gains(map, pr.index, pr.weight, pr.poses, config);
    int nonzero = 0;
    for (std::size_t p = 0; p < pr.poses.size(); ++p) {
      const double tol = 1e-9 * std::abs(g.reference[p]);
      EXPECT_NEAR(g.fast[p], g.reference[p], tol) << prior << " pose " << p;
      EXPECT_NEAR(g.scratch[p], g.reference[p], tol) << prior << " pose " << p;
      nonzero += g.reference[p] > 0.0;
    }
    EXPECT_GT(nonzero, 30) << prior;
  }
}

TEST(ExplorationGain, SameBitsAtAnyThreadCount) {
  const VoxelGrid map = structured_map(Aabb{Eigen::Vector3d(-1.0, -0.8, 0.0),
                                            Eigen::Vector3d(1.3, 1.4, 1.6)}, 0.04, 31);
  const Problem pr = random_problem(map, 2000, 101, 32);
  const ExplorationGainConfig config;
  std::vector<double> fast1(pr.poses.size()), scratch1(pr.poses.size());
  exploration_gain(map, pr.index.size(), pr.index.data(), pr.weight.data(), pr.poses.size(),
                   pr.poses.data(), config, Parallelism{1}, fast1.data());
  ExplorationGain scorer;
  scorer.compute(map, pr.index.size(), pr.index.data(), pr.weight.data(), pr.poses.size(),
                 pr.poses.data(), config, Parallelism{1}, scratch1.data());
  EXPECT_GT(*std::max_element(fast1.begin(), fast1.end()), 0.0);
  for (int threads : {2, 3}) {
    std::vector<double> fast(pr.poses.size()), scratch(pr.poses.size());
    exploration_gain(map, pr.index.size(), pr.index.data(), pr.weight.data(), pr.poses.size(),
                     pr.poses.data(), config, Parallelism{threads}, fast.data());
    scorer.compute(map, pr.index.size(), pr.index.data(), pr.weight.data(), pr.poses.size(),
                   pr.poses.data(), config, Parallelism{threads}, scratch.data());
    EXPECT_EQ(fast, fast1) << threads;  // exact: bit-identical
    EXPECT_EQ(scratch, scratch1) << threads;
  }
}

TEST(ExplorationGain, ScratchIsReusedAcrossMapsAndInputs) {
  // A second call with another map and fewer voxels must not see the first call's scratch.
  ExplorationGain scorer;
  const VoxelGrid big = structured_map(Aabb{Eigen::Vector3d(-1, -1, 0), Eigen::Vector3d(1, 1, 1)},
                                       0.04, 41);
  const VoxelGrid small = structured_map(Aabb{Eigen::Vector3d(0, 0, 0),
                                              Eigen::Vector3d(0.8, 0.6, 0.5)}, 0.02, 42);
  const ExplorationGainConfig config;
  for (const VoxelGrid* map : {&big, &small, &big}) {
    const Problem pr = random_problem(*map, map == &small ? 300 : 1500, 20, 43);
    std::vector<double> got(pr.poses.size()), want(pr.poses.size());
    scorer.compute(*map, pr.index.size(), pr.index.data(), pr.weight.data(), pr.poses.size(),
                   pr.poses.data(), config, Parallelism{2}, got.data());
    exploration_gain_reference(*map, pr.index.size(), pr.index.data(), pr.weight.data(),
                               pr.poses.size(), pr.poses.data(), config, want.data());
    for (std::size_t p = 0; p < got.size(); ++p)
      EXPECT_NEAR(got[p], want[p], 1e-9 * std::abs(want[p]));
  }
}

TEST(ExplorationGain, RepeatedVoxelsAddTheirWeightsAndEdgeInputs) {
  VoxelGrid map(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, 0.1);
  map.fill(VoxelGrid::kUnknown);
  const ExplorationGainConfig config;
  const std::uint32_t v = static_cast<std::uint32_t>(map.index(8, 5, 5));
  const std::vector<Pose> poses = {looking_along_x({0.15, 0.55, 0.55})};
  const Gains twice = all_gains(map, {v, v}, {1.0f, 2.0f}, poses, config);
  const Gains once = all_gains(map, {v}, {3.0f}, poses, config);
  EXPECT_GT(once.reference[0], 0.0);
  EXPECT_DOUBLE_EQ(twice.reference[0], once.reference[0]);
  EXPECT_DOUBLE_EQ(twice.fast[0], once.reference[0]);
  EXPECT_DOUBLE_EQ(twice.scratch[0], once.reference[0]);
  // No voxels: every pose scores 0 (the outputs are overwritten).
  const Gains none = all_gains(map, {}, {}, poses, config);
  EXPECT_EQ(none.fast[0], 0.0);
  EXPECT_EQ(none.scratch[0], 0.0);
  EXPECT_EQ(none.reference[0], 0.0);
  // A pose with a NaN scores 0.
  Pose bad = poses[0];
  bad.translation().x() = std::nan("");
  const Gains nan = all_gains(map, {v}, {3.0f}, {bad, poses[0]}, config);
  EXPECT_EQ(nan.fast[0], 0.0);
  EXPECT_EQ(nan.scratch[0], 0.0);
  EXPECT_EQ(nan.reference[0], 0.0);
  EXPECT_DOUBLE_EQ(nan.fast[1], once.reference[0]);
  // No poses: nothing written, nothing read.
  exploration_gain(map, 1, &v, nullptr, 0, nullptr, config, {}, nullptr);
  ExplorationGain().compute(map, 1, &v, nullptr, 0, nullptr, config, {}, nullptr);
}

TEST(ExplorationGainConfig, ValidatesEveryField) {
  std::string error;
  EXPECT_TRUE(ExplorationGainConfig{}.is_valid(&error)) << error;
  // The defaults are the scanner's (contract §2) and the documented prior.
  EXPECT_DOUBLE_EQ(ExplorationGainConfig{}.fov_rad, deg_to_rad(45.0));
  EXPECT_DOUBLE_EQ(ExplorationGainConfig{}.min_range_m, 0.05);
  EXPECT_DOUBLE_EQ(ExplorationGainConfig{}.max_range_m, 3.0);
  EXPECT_DOUBLE_EQ(ExplorationGainConfig{}.prior_occupancy, 0.1);
  auto invalid = [](auto edit) {
    ExplorationGainConfig c;
    edit(c);
    std::string e;
    EXPECT_FALSE(c.is_valid(&e));
    return e;
  };
  EXPECT_THAT(invalid([](auto& c) { c.fov_rad = 0.0; }), ::testing::StartsWith("fov_rad:"));
  EXPECT_THAT(invalid([](auto& c) { c.fov_rad = 4.0; }), ::testing::StartsWith("fov_rad:"));
  EXPECT_THAT(invalid([](auto& c) { c.min_range_m = -0.1; }),
              ::testing::StartsWith("min_range_m:"));
  EXPECT_THAT(invalid([](auto& c) { c.max_range_m = 0.01; }),
              ::testing::StartsWith("max_range_m:"));
  EXPECT_THAT(invalid([](auto& c) { c.max_range_m = INFINITY; }),
              ::testing::StartsWith("max_range_m:"));
  EXPECT_THAT(invalid([](auto& c) { c.prior_occupancy = 1.5; }),
              ::testing::StartsWith("prior_occupancy:"));
  EXPECT_THAT(invalid([](auto& c) { c.prior_occupancy = NAN; }),
              ::testing::StartsWith("prior_occupancy:"));
}

}  // namespace
}  // namespace insitu
