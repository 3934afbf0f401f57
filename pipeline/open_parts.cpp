#include "pipeline/open_parts.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

namespace insitu {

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
  const CellGrid grid(config.near_m);
  std::unordered_map<std::uint64_t, std::vector<std::pair<std::uint32_t, int>>> cells;
  const std::vector<std::uint8_t> target_facing = facings(targets.normal_W().cast<double>());
  const std::vector<std::uint8_t> facing = facings(normal_W);
  for (std::size_t k = 0; k < open->parts.size(); ++k)
    for (const std::uint32_t t : open->parts[k].members) {
      const Eigen::Vector3d p = targets.position_W().col(t).cast<double>();
      cells[grid.key(p)].push_back({t, static_cast<int>(k)});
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
      grid.for_each_near(cells, p, [&](const std::pair<std::uint32_t, int>& entry) {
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
