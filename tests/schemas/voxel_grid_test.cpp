// VoxelGrid's layout and conversions, checked against hand-worked values.

#include "schemas/voxel_grid.h"

#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

namespace insitu {
namespace {

TEST(VoxelGrid, DimsCoverTheBoxAndExactMultiplesStayExact) {
  // 2.0 / 0.02 is 100.00000000000001 in floating point: still 100 voxels.
  const VoxelGrid exact(Aabb{Eigen::Vector3d(-1.0, -1.0, 0.0), Eigen::Vector3d(1.0, 1.0, 2.0)}, 0.02);
  EXPECT_EQ(exact.dims(), Eigen::Vector3i(100, 100, 100));
  EXPECT_EQ(exact.size(), 1000000u);
  // A box that is not a multiple: rounded up, the last layer passing the max corner.
  const VoxelGrid grid(Aabb{Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(0.25, 0.1, 0.05)}, 0.1);
  EXPECT_EQ(grid.dims(), Eigen::Vector3i(3, 1, 1));
  EXPECT_TRUE(grid.box_W().max.isApprox(Eigen::Vector3d(0.3, 0.1, 0.1)));
  EXPECT_EQ(grid.count(VoxelGrid::kUnknown), grid.size());
}

TEST(VoxelGrid, IndexIsXFastestAndInvertible) {
  const VoxelGrid grid(Aabb{Eigen::Vector3d::Zero(), Eigen::Vector3d(0.4, 0.3, 0.2)}, 0.1);
  ASSERT_EQ(grid.dims(), Eigen::Vector3i(4, 3, 2));
  EXPECT_EQ(grid.index(0, 0, 0), 0u);
  EXPECT_EQ(grid.index(1, 0, 0), 1u);
  EXPECT_EQ(grid.index(0, 1, 0), 4u);
  EXPECT_EQ(grid.index(0, 0, 1), 12u);
  EXPECT_EQ(grid.index(3, 2, 1), 23u);
  for (std::size_t i = 0; i < grid.size(); ++i) EXPECT_EQ(grid.index(grid.voxel_of_index(i)), i);
}

TEST(VoxelGrid, WorldVoxelConversions) {
  VoxelGrid grid(Aabb{Eigen::Vector3d(-0.5, 1.0, 0.2), Eigen::Vector3d(0.5, 2.0, 1.2)}, 0.05);
  EXPECT_EQ(grid.voxel_of({-0.5, 1.0, 0.2}), Eigen::Vector3i(0, 0, 0));  // min corner: voxel 0
  EXPECT_EQ(grid.voxel_of({-0.474, 1.126, 0.299}), Eigen::Vector3i(0, 2, 1));
  EXPECT_EQ(grid.voxel_of({-0.51, 1.0, 0.2}), Eigen::Vector3i(-1, 0, 0));  // outside
  EXPECT_TRUE(grid.center_W({0, 2, 1}).isApprox(Eigen::Vector3d(-0.475, 1.125, 0.275)));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(grid.contains(grid.voxel_of({nan, 1.5, 0.5})));
  EXPECT_FALSE(grid.contains(grid.voxel_of({1e300, 1.5, 0.5})));

  grid.mutable_states()[grid.index(3, 4, 5)] = VoxelGrid::kOccupied;
  EXPECT_EQ(grid.state_at(grid.center_W({3, 4, 5})), VoxelGrid::kOccupied);
  EXPECT_EQ(grid.state(3, 4, 5), VoxelGrid::kOccupied);
  // Outside the grid reads as unknown.
  EXPECT_EQ(grid.state(-1, 4, 5), VoxelGrid::kUnknown);
  EXPECT_EQ(grid.state_at({0.0, 5.0, 0.5}), VoxelGrid::kUnknown);
  EXPECT_EQ(grid.count(VoxelGrid::kOccupied), 1u);
  grid.fill(VoxelGrid::kFree);
  EXPECT_EQ(grid.count(VoxelGrid::kFree), grid.size());
}

TEST(VoxelGrid, RejectsBadGeometry) {
  const Aabb box{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()};
  EXPECT_THROW(VoxelGrid(box, 0.0), std::invalid_argument);
  EXPECT_THROW(VoxelGrid(box, -0.1), std::invalid_argument);
  EXPECT_THROW(VoxelGrid(Aabb{Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero()}, 0.1),
               std::invalid_argument);
  EXPECT_THROW(VoxelGrid(box, 1e-4), std::invalid_argument);  // 10^12 voxels
}

}  // namespace
}  // namespace insitu
