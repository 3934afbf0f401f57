#pragma once
/// @file
/// VoxelGrid: the workspace map W of the paper (section 3.2) as a flat dense grid of voxels,
/// each unknown, free or occupied.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "schemas/pose.h"

namespace insitu {

/// A dense grid of cubic voxels over an axis-aligned box of the world frame W.
///
/// Shape and frame: dims() = (nx, ny, nz) voxels of edge resolution_m() metres; voxel (i, j, k)
/// is the half-open cube [origin_W + (i, j, k) * res, origin_W + (i + 1, j + 1, k + 1) * res)
/// of the world frame, axis-aligned. origin_W() is the workspace box's min corner; dims are
/// ceil(size / res), so the grid covers the whole box and its last layer on each axis may
/// reach up to one voxel past the box's max corner.
///
/// Storage: one uint8 per voxel, x fastest (index() is the single definition of the layout);
/// states() has size() = nx * ny * nz entries, each kUnknown, kFree or kOccupied. A new grid
/// is all unknown. Anything outside the grid reads as unknown (state_at()).
///
/// References and spans into states() stay valid for the grid's lifetime (it never resizes).
class VoxelGrid {
 public:
  static constexpr std::uint8_t kUnknown = 0;   ///< never observed
  static constexpr std::uint8_t kFree = 1;      ///< a ranging ray passed through it
  static constexpr std::uint8_t kOccupied = 2;  ///< a ranging ray ended in it

  VoxelGrid() = default;

  /// All-unknown grid over `box_W` (world frame, metres) at `resolution_m`.
  /// @throws std::invalid_argument if resolution_m <= 0, the box is empty or not finite, or
  /// the grid would exceed 2^31 voxels.
  VoxelGrid(const Aabb& box_W, double resolution_m);

  const Eigen::Vector3d& origin_W() const { return origin_W_; }
  double resolution_m() const { return resolution_m_; }
  const Eigen::Vector3i& dims() const { return dims_; }
  std::size_t size() const { return states_.size(); }
  /// The box the voxels cover: [origin_W, origin_W + dims * res], metres, world frame.
  Aabb box_W() const { return {origin_W_, origin_W_ + dims_.cast<double>() * resolution_m_}; }

  /// Strides of index() along x, y, z (x fastest).
  std::size_t stride_y() const { return static_cast<std::size_t>(dims_.x()); }
  std::size_t stride_z() const { return static_cast<std::size_t>(dims_.x()) * dims_.y(); }

  /// Linear index of voxel (i, j, k); precondition: contains(i, j, k).
  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) + stride_y() * static_cast<std::size_t>(j) +
           stride_z() * static_cast<std::size_t>(k);
  }
  std::size_t index(const Eigen::Vector3i& ijk) const { return index(ijk.x(), ijk.y(), ijk.z()); }
  /// Inverse of index(); precondition: linear < size().
  Eigen::Vector3i voxel_of_index(std::size_t linear) const {
    const auto nx = static_cast<std::size_t>(dims_.x());
    const auto ny = static_cast<std::size_t>(dims_.y());
    return {static_cast<int>(linear % nx), static_cast<int>(linear / nx % ny),
            static_cast<int>(linear / (nx * ny))};
  }

  bool contains(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims_.x() && j < dims_.y() && k < dims_.z();
  }
  bool contains(const Eigen::Vector3i& ijk) const { return contains(ijk.x(), ijk.y(), ijk.z()); }

  /// The voxel whose half-open cube holds p_W: floor((p_W - origin_W) / res) per axis. It may
  /// lie outside the grid (check contains()); coordinates beyond +-2^30 voxels saturate, and
  /// a NaN coordinate gives -2^30 (outside).
  Eigen::Vector3i voxel_of(const Eigen::Vector3d& p_W) const {
    Eigen::Vector3i ijk;
    for (int a = 0; a < 3; ++a) {
      const double v = std::floor((p_W[a] - origin_W_[a]) / resolution_m_);
      ijk[a] = v >= -1073741824.0 ? (v <= 1073741824.0 ? static_cast<int>(v) : 1073741824)
                                  : -1073741824;
    }
    return ijk;
  }
  /// Centre of voxel (i, j, k), world frame, metres (any i, j, k, inside the grid or not).
  Eigen::Vector3d center_W(const Eigen::Vector3i& ijk) const {
    return origin_W_ + (ijk.cast<double>().array() + 0.5).matrix() * resolution_m_;
  }

  /// State of voxel (i, j, k); kUnknown outside the grid.
  std::uint8_t state(int i, int j, int k) const {
    return contains(i, j, k) ? states_[index(i, j, k)] : kUnknown;
  }
  std::uint8_t state(const Eigen::Vector3i& ijk) const { return state(ijk.x(), ijk.y(), ijk.z()); }
  /// State of the voxel holding p_W; kUnknown outside the grid.
  std::uint8_t state_at(const Eigen::Vector3d& p_W) const { return state(voxel_of(p_W)); }

  /// All voxel states, size(), in index() order.
  std::span<const std::uint8_t> states() const { return states_; }
  std::span<std::uint8_t> mutable_states() { return states_; }

  void fill(std::uint8_t state);
  /// Number of voxels in `state`.
  std::size_t count(std::uint8_t state) const;

 private:
  Eigen::Vector3d origin_W_ = Eigen::Vector3d::Zero();
  double resolution_m_ = 1.0;
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  std::vector<std::uint8_t> states_;
};

}  // namespace insitu
