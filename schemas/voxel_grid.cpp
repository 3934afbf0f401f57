#include "schemas/voxel_grid.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace insitu {

VoxelGrid::VoxelGrid(const Aabb& box_W, double resolution_m) {
  if (!(resolution_m > 0.0) || !std::isfinite(resolution_m))
    throw std::invalid_argument("VoxelGrid: resolution_m must be > 0, got " +
                                std::to_string(resolution_m));
  const Eigen::Vector3d size_m = box_W.size();
  if (!box_W.min.allFinite() || !box_W.max.allFinite() || !(size_m.array() > 0.0).all())
    throw std::invalid_argument("VoxelGrid: the box must be finite with min < max");
  double total = 1.0;
  for (int a = 0; a < 3; ++a) {
    // The tolerance keeps a box of exactly n voxels (2.0 / 0.02 = 100.00000000000001) at n.
    const double n = std::max(1.0, std::ceil(size_m[a] / resolution_m - 1e-6));
    if (n > 1073741824.0) throw std::invalid_argument("VoxelGrid: too many voxels");
    dims_[a] = static_cast<int>(n);
    total *= n;
  }
  if (total > 2147483648.0)
    throw std::invalid_argument("VoxelGrid: " + std::to_string(total) +
                                " voxels exceed the limit of 2^31");
  origin_W_ = box_W.min;
  resolution_m_ = resolution_m;
  states_.assign(static_cast<std::size_t>(total), kUnknown);
}

void VoxelGrid::fill(std::uint8_t state) { std::fill(states_.begin(), states_.end(), state); }

std::size_t VoxelGrid::count(std::uint8_t state) const {
  return static_cast<std::size_t>(std::count(states_.begin(), states_.end(), state));
}

}  // namespace insitu
