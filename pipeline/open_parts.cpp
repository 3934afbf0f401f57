#include "pipeline/open_parts.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace insitu {
namespace {

std::array<std::int64_t, 3> cell_of(const Eigen::Vector3d& p, double inverse_cell) {
  return {static_cast<std::int64_t>(std::floor(p.x() * inverse_cell)),
          static_cast<std::int64_t>(std::floor(p.y() * inverse_cell)),
          static_cast<std::int64_t>(std::floor(p.z() * inverse_cell))};
}

std::uint64_t key_of(const std::array<std::int64_t, 3>& c) {
  std::uint64_t key = 0;
  for (const std::int64_t v : c)
    key = key * 0x100000001B3ull + static_cast<std::uint64_t>(v + (1ll << 40));
  return key;
}

std::uint64_t cell_key(const Eigen::Vector3d& p, double inverse_cell) {
  return key_of(cell_of(p, inverse_cell));
}

// Calls visit(entry) for every entry of `cells` (keyed by key_of) in the 27 cells about p's.
template <class Entry, class Visit>
void for_each_near(const std::unordered_map<std::uint64_t, std::vector<Entry>>& cells,
                   const Eigen::Vector3d& p, double inverse_cell, Visit&& visit) {
  const std::array<std::int64_t, 3> c = cell_of(p, inverse_cell);
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const auto it = cells.find(key_of({c[0] + dx, c[1] + dy, c[2] + dz}));
        if (it == cells.end()) continue;
        for (const Entry& e : it->second) visit(e);
      }
}

std::uint32_t find(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

std::vector<std::uint8_t> facings(const Eigen::Matrix3Xd& normals) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(normals.cols()));
  for (Eigen::Index i = 0; i < normals.cols(); ++i)
    out[static_cast<std::size_t>(i)] = facing_index(normals.col(i));
  return out;
}

}  // namespace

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

const char* to_string(OpenReason reason) {
  switch (reason) {
    case OpenReason::kNoViewpoint: return "no_viewpoint";
    case OpenReason::kOutOfReach: return "out_of_reach";
    case OpenReason::kInCollision: return "in_collision";
    case OpenReason::kUnknownSpace: return "unknown_space";
    case OpenReason::kUnconnected: return "unconnected";
    case OpenReason::kReachable: return "reachable";
    case OpenReason::kGivenUp: return "given_up";
    case OpenReason::kNoTarget: return "no_target";
  }
  return "?";
}

OpenReason open_reason(const PartViews& views, std::size_t targets, std::size_t given_up) {
  if (targets > 0 && 2 * given_up >= targets) return OpenReason::kGivenUp;
  if (views.reachable) return OpenReason::kReachable;
  if (views.viewpoints == 0) return OpenReason::kNoViewpoint;
  if (views.configurations == 0) return OpenReason::kOutOfReach;
  if (views.free > 0) return OpenReason::kUnconnected;
  if (views.unknown > 0) return OpenReason::kUnknownSpace;
  return OpenReason::kInCollision;
}

std::vector<std::vector<std::uint32_t>> link_groups(const Eigen::Matrix3Xd& xyz, double link_m,
                                                    const std::vector<std::uint8_t>& labels) {
  const auto n = static_cast<std::size_t>(xyz.cols());
  std::vector<std::uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  // Cells of the link distance: a point's partners lie in the 27 cells about its own. Each
  // point is linked to the earlier ones, then put in its cell.
  const double inverse = 1.0 / link_m;
  const double link2 = link_m * link_m;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = xyz.col(static_cast<Eigen::Index>(i));
    for_each_near(cells, p, inverse, [&](std::uint32_t j) {
      if ((!labels.empty() && labels[j] != labels[i]) || !((xyz.col(j) - p).squaredNorm() < link2))
        return;
      const std::uint32_t a = find(parent, static_cast<std::uint32_t>(i));
      const std::uint32_t b = find(parent, j);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    });
    cells[cell_key(p, inverse)].push_back(static_cast<std::uint32_t>(i));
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

OpenParts group_targets(const TargetSet& targets, int max_attempts, const OpenPartConfig& config) {
  OpenParts out;
  const Eigen::Matrix3Xd xyz = targets.position_W().cast<double>();
  const std::vector<std::uint8_t> facing = facings(targets.normal_W().cast<double>());
  for (std::vector<std::uint32_t>& members : link_groups(xyz, config.link_m, facing)) {
    if (members.size() < config.min_targets) {
      out.scattered_targets += members.size();
      continue;
    }
    if (out.parts.size() >= config.max_parts) {
      ++out.undiagnosed_parts;
      continue;
    }
    OpenPart part;
    part.min_W = part.max_W = xyz.col(members.front());
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    for (const std::uint32_t t : members) {
      const Eigen::Vector3d p = xyz.col(t);
      part.center_W += p;
      part.min_W = part.min_W.cwiseMin(p);
      part.max_W = part.max_W.cwiseMax(p);
      normal += targets.normal_W().col(t).cast<double>();
      part.given_up += targets.attempts()[t] >= max_attempts ? 1 : 0;
    }
    part.center_W /= static_cast<double>(members.size());
    if (normal.norm() > 1e-9) part.normal_W = normal.normalized();
    part.facing = facing_name(facing[members.front()]);
    part.members = std::move(members);
    out.parts.push_back(std::move(part));
  }
  return out;
}

void tie_uncovered(const Eigen::Matrix3Xd& p_W, const Eigen::Matrix3Xd& normal_W,
                   std::size_t observable, const TargetSet& targets,
                   const OpenPartConfig& config, OpenParts* open) {
  open->uncovered.clear();
  // The parts' targets by cell of near_m, for the nearest part within near_m of a sample.
  const double inverse = 1.0 / config.near_m;
  std::unordered_map<std::uint64_t, std::vector<std::pair<std::uint32_t, int>>> cells;
  const std::vector<std::uint8_t> target_facing = facings(targets.normal_W().cast<double>());
  const std::vector<std::uint8_t> facing = facings(normal_W);
  for (std::size_t k = 0; k < open->parts.size(); ++k)
    for (const std::uint32_t t : open->parts[k].members) {
      const Eigen::Vector3d p = targets.position_W().col(t).cast<double>();
      cells[cell_key(p, inverse)].push_back({t, static_cast<int>(k)});
    }
  const double near2 = config.near_m * config.near_m;
  const auto min_samples = static_cast<std::size_t>(
      std::ceil(config.min_uncovered_share * static_cast<double>(observable)));
  for (const std::vector<std::uint32_t>& group : link_groups(p_W, config.link_m, facing)) {
    if (group.size() < std::max<std::size_t>(min_samples, 1)) break;  // largest first
    if (open->uncovered.size() >= config.max_parts) break;
    UncoveredPart u;
    u.samples = group.size();
    u.share = observable == 0
                  ? 0.0
                  : static_cast<double>(group.size()) / static_cast<double>(observable);
    double best = near2;
    for (const std::uint32_t s : group) {
      const Eigen::Vector3d p = p_W.col(s);
      u.center_W += p;
      for_each_near(cells, p, inverse, [&](const std::pair<std::uint32_t, int>& entry) {
        const auto [t, part] = entry;
        if (target_facing[t] != facing[s]) return;
        const double d2 = (targets.position_W().col(t).cast<double>() - p).squaredNorm();
        // Nearest wins; at equal distance the earlier (larger) part.
        if (d2 < best || (d2 == best && u.part >= 0 && part < u.part)) {
          best = d2;
          u.part = part;
        }
      });
    }
    u.center_W /= static_cast<double>(group.size());
    u.facing = facing_name(facing[group.front()]);
    u.reason = u.part < 0 ? OpenReason::kNoTarget
                          : open->parts[static_cast<std::size_t>(u.part)].reason;
    open->uncovered.push_back(std::move(u));
  }
}

}  // namespace insitu
