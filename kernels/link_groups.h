#pragma once
/// @file
/// Single-linkage groups of points, and the facing of a normal: how the open parts of a run
/// (pipeline/open_parts.h) and the part tier of the view rule (stages/part_tier.h) split the
/// targets into sides of regions. Allocates (a hash of cells); deterministic.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace insitu {

/// Single-linkage groups of n points (xyz: 3 x n, metres): two points closer than link_m
/// (strictly) with the same label (labels: n entries; empty: all alike) share a group. Each
/// group lists its point indices ascending; groups are ordered by size, larger first, ties by
/// their smallest index.
std::vector<std::vector<std::uint32_t>> link_groups(const Eigen::Matrix3Xd& xyz, double link_m,
                                                    const std::vector<std::uint8_t>& labels = {});

/// The facing of a normal: the index (0..5 for +x, -x, +y, -y, +z, -z) of the axis direction
/// it is closest to, and its name.
std::uint8_t facing_index(const Eigen::Vector3d& normal);
const char* facing_name(std::uint8_t facing);
/// facing_index() of each column.
std::vector<std::uint8_t> facings(const Eigen::Matrix3Xd& normals);

/// A grid of cubic cells over points (keys of the cell coordinates), for neighbour searches.
struct CellGrid {
  double inverse_cell = 1.0;
  explicit CellGrid(double cell_m) : inverse_cell(1.0 / cell_m) {}
  std::array<std::int64_t, 3> cell_of(const Eigen::Vector3d& p) const;
  static std::uint64_t key_of(const std::array<std::int64_t, 3>& c);
  std::uint64_t key(const Eigen::Vector3d& p) const { return key_of(cell_of(p)); }

  /// Calls visit(entry) for every entry of `cells` (a map from key() to a vector of entries)
  /// in the 27 cells about p's.
  template <class Map, class Visit>
  void for_each_near(const Map& cells, const Eigen::Vector3d& p, Visit&& visit) const {
    const std::array<std::int64_t, 3> c = cell_of(p);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells.find(key_of({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells.end()) continue;
          for (const auto& entry : it->second) visit(entry);
        }
  }
};

}  // namespace insitu
