// MapOracle's cells, against brute force: every voxel a configuration's body meets (whatever
// its state, by met_voxels) lies in a cell check_with_cells() reports, and
// cells_turned_occupied() is the set of cells of the voxels that went from free to occupied; and
// recheck_with_cells() of a configuration free before some voxels turned occupied gives what
// the full check_with_cells() gives.

#include "stages/roadmap_stage.h"

#include <algorithm>
#include <array>
#include <random>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "schemas/voxel_grid.h"

namespace insitu {
namespace {

std::uint32_t cell_of(const VoxelGrid& map, std::size_t voxel) {
  const Eigen::Vector3i ijk = map.voxel_of_index(voxel);
  constexpr int kC = MapOracle::kCellVoxels;
  const Eigen::Vector3i dims = (map.dims().array() + kC - 1) / kC;
  const Eigen::Vector3i c = ijk / kC;
  return static_cast<std::uint32_t>(c.x() + dims.x() * (c.y() + dims.y() * c.z()));
}

TEST(MapOracle, CellsHoldEveryVoxelTheBodyMeets) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  // A grid smaller than the arm's reach, so bodies also leave it; states random.
  VoxelGrid map({Eigen::Vector3d(-0.6, -0.9, -0.1), Eigen::Vector3d(1.3, 0.9, 1.2)}, 0.02);
  std::mt19937_64 rng(11);
  for (std::uint8_t& s : map.mutable_states()) s = static_cast<std::uint8_t>(rng() % 3);
  const ArmMapCheckConfig check{.margin_m = 0.03};
  const ArmMapChecker checker(map, check);
  const Pose X_FS = Pose(Eigen::Translation3d(0.0, 0.0, 0.05));
  const MapOracle oracle(checker, robot, X_FS);

  std::uniform_real_distribution<double> angle(-kPi, kPi);
  std::vector<std::uint32_t> met(200000);
  std::size_t nonempty = 0;
  for (int trial = 0; trial < 60; ++trial) {
    JointVector q;
    for (double& v : q) v = angle(rng);
    std::vector<std::uint32_t> cells;
    const ConfigCheck with = oracle.check_with_cells(q, &cells);
    const ConfigCheck plain = oracle.check(q);
    EXPECT_EQ(with.status, plain.status);
    EXPECT_EQ(with.witness, plain.witness);
    const std::set<std::uint32_t> reported(cells.begin(), cells.end());
    std::array<Capsule, kNumArmCapsules> capsules;
    arm_capsules(robot, X_FS, q, capsules.data());
    for (std::uint8_t state : {VoxelGrid::kUnknown, VoxelGrid::kFree, VoxelGrid::kOccupied}) {
      const std::size_t n =
          met_voxels(map, capsules.data(), check.margin_m, state, met.size(), met.data());
      ASSERT_LE(n, met.size());
      nonempty += n > 0 ? 1 : 0;
      for (std::size_t i = 0; i < n; ++i)
        ASSERT_TRUE(reported.count(cell_of(map, met[i])))
            << "trial " << trial << ": voxel " << met[i] << " met but its cell not reported";
    }
    // Coarse, not everything: a body reaches far fewer cells than the grid has.
    const Eigen::Vector3i dims =
        (map.dims().array() + MapOracle::kCellVoxels - 1) / MapOracle::kCellVoxels;
    EXPECT_LT(reported.size(), static_cast<std::size_t>(dims.prod()));
  }
  EXPECT_GT(nonempty, 60u);
}

TEST(MapOracle, CellsTurnedOccupiedAreTheFreeToOccupiedVoxels) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  VoxelGrid map({Eigen::Vector3d(-0.5, -0.5, 0.0), Eigen::Vector3d(0.9, 0.7, 0.8)}, 0.02);
  std::mt19937_64 rng(5);
  for (std::uint8_t& s : map.mutable_states()) s = static_cast<std::uint8_t>(rng() % 3);
  const std::vector<std::uint8_t> was(map.states().begin(), map.states().end());
  std::set<std::uint32_t> expected;
  for (std::size_t i = 0; i < map.size(); ++i) {
    if (rng() % 500 != 0) continue;
    map.mutable_states()[i] = VoxelGrid::kOccupied;
    if (was[i] == VoxelGrid::kFree) expected.insert(cell_of(map, i));
  }
  // Occupied turning free and unknown turning anything do not block.
  for (std::size_t i = 0; i < map.size(); i += 7)
    if (was[i] == VoxelGrid::kOccupied) map.mutable_states()[i] = VoxelGrid::kFree;
  ASSERT_FALSE(expected.empty());
  const ArmMapChecker checker(map, ArmMapCheckConfig{});
  const MapOracle oracle(checker, robot, Pose::Identity());
  const std::vector<std::uint32_t> got = oracle.cells_turned_occupied(was);
  EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
  EXPECT_EQ(std::set<std::uint32_t>(got.begin(), got.end()), expected);
  EXPECT_EQ(std::set<std::uint32_t>(got.begin(), got.end()).size(), got.size());
  EXPECT_TRUE(oracle.cells_turned_occupied(std::vector<std::uint8_t>(3, 0)).empty());
}

TEST(MapOracle, RecheckOfAFreeConfigurationEqualsTheFullCheck) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  // All free, and large enough to hold the arm in most configurations.
  VoxelGrid map({Eigen::Vector3d(-1.5, -1.5, -0.3), Eigen::Vector3d(1.5, 1.5, 1.7)}, 0.04);
  std::fill(map.mutable_states().begin(), map.mutable_states().end(), VoxelGrid::kFree);
  const ArmMapCheckConfig check{.margin_m = 0.03};
  ArmMapChecker checker(map, check);
  const Pose X_FS = Pose(Eigen::Translation3d(0.0, 0.0, 0.05));
  MapOracle oracle(checker, robot, X_FS);

  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  std::vector<JointVector> free_before;
  while (free_before.size() < 400) {
    JointVector q;
    for (double& v : q) v = angle(rng);
    if (oracle.check(q).status == ConfigStatus::kFree) free_before.push_back(q);
  }
  // Some voxels turn occupied: scattered ones, and blocks of them where the arm often is.
  const std::vector<std::uint8_t> was(map.states().begin(), map.states().end());
  for (std::size_t i = 0; i < map.size(); ++i)
    if (rng() % 3000 == 0) map.mutable_states()[i] = VoxelGrid::kOccupied;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector3i c(20 + static_cast<int>(rng() % 35), 20 + static_cast<int>(rng() % 35),
                            8 + static_cast<int>(rng() % 30));
    for (int dz = 0; dz < 3; ++dz)
      for (int dy = 0; dy < 3; ++dy)
        for (int dx = 0; dx < 3; ++dx)
          map.mutable_states()[map.index(c + Eigen::Vector3i(dx, dy, dz))] = VoxelGrid::kOccupied;
  }
  checker.refresh();
  oracle.note_turned_occupied(was);
  ASSERT_FALSE(oracle.blocked_cells().empty());

  int still_free = 0, now_blocked = 0;
  for (const JointVector& q : free_before) {
    std::vector<std::uint32_t> full_cells, re_cells;
    const ConfigCheck full = oracle.check_with_cells(q, &full_cells);
    const ConfigCheck re = oracle.recheck_with_cells(q, &re_cells);
    EXPECT_EQ(re.status, full.status);
    EXPECT_EQ(re.witness, full.witness);
    EXPECT_EQ(re_cells, full_cells);
    (full.status == ConfigStatus::kFree ? still_free : now_blocked) += 1;
  }
  // Both outcomes occur, so the shortcut was taken and refused.
  EXPECT_GT(still_free, 20);
  EXPECT_GT(now_blocked, 20);
}

}  // namespace
}  // namespace insitu
