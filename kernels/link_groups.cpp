#include "kernels/link_groups.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace insitu {
namespace {

std::uint32_t find(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

std::array<std::int64_t, 3> CellGrid::cell_of(const Eigen::Vector3d& p) const {
  return {static_cast<std::int64_t>(std::floor(p.x() * inverse_cell)),
          static_cast<std::int64_t>(std::floor(p.y() * inverse_cell)),
          static_cast<std::int64_t>(std::floor(p.z() * inverse_cell))};
}

std::uint64_t CellGrid::key_of(const std::array<std::int64_t, 3>& c) {
  std::uint64_t key = 0;
  for (const std::int64_t v : c)
    key = key * 0x100000001B3ull + static_cast<std::uint64_t>(v + (1ll << 40));
  return key;
}

std::uint8_t facing_index(const Eigen::Vector3d& normal) {
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(normal[a]) > std::abs(normal[axis])) axis = a;
  return static_cast<std::uint8_t>(2 * axis + (normal[axis] < 0 ? 1 : 0));
}

const char* facing_name(std::uint8_t facing) {
  static const char* const kNames[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
  return facing < 6 ? kNames[facing] : "?";
}

std::vector<std::uint8_t> facings(const Eigen::Matrix3Xd& normals) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(normals.cols()));
  for (Eigen::Index i = 0; i < normals.cols(); ++i)
    out[static_cast<std::size_t>(i)] = facing_index(normals.col(i));
  return out;
}

std::vector<std::vector<std::uint32_t>> link_groups(const Eigen::Matrix3Xd& xyz, double link_m,
                                                    const std::vector<std::uint8_t>& labels) {
  const auto n = static_cast<std::size_t>(xyz.cols());
  std::vector<std::uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  // Cells of the link distance: a point's partners lie in the 27 cells about its own. Each
  // point is linked to the earlier ones, then put in its cell.
  const CellGrid grid(link_m);
  const double link2 = link_m * link_m;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = xyz.col(static_cast<Eigen::Index>(i));
    grid.for_each_near(cells, p, [&](std::uint32_t j) {
      if ((!labels.empty() && labels[j] != labels[i]) || !((xyz.col(j) - p).squaredNorm() < link2))
        return;
      const std::uint32_t a = find(parent, static_cast<std::uint32_t>(i));
      const std::uint32_t b = find(parent, j);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    });
    cells[grid.key(p)].push_back(static_cast<std::uint32_t>(i));
  }
  // Roots are each group's smallest index (unions keep the smaller root).
  std::vector<std::vector<std::uint32_t>> groups;
  std::vector<std::int64_t> group_of_root(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t root = find(parent, static_cast<std::uint32_t>(i));
    if (group_of_root[root] < 0) {
      group_of_root[root] = static_cast<std::int64_t>(groups.size());
      groups.emplace_back();
    }
    groups[static_cast<std::size_t>(group_of_root[root])].push_back(static_cast<std::uint32_t>(i));
  }
  // Groups were made in order of their smallest index: a stable sort by size keeps that order
  // among equal sizes.
  std::stable_sort(groups.begin(), groups.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return groups;
}

}  // namespace insitu
