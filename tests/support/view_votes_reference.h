#pragma once
// The brute-force reference of the modeling-NBV votes (kernels/view_votes.h), shared by its test
// and its benchmark: for every one of the m * 32^4 viewpoints and every target, the direct
// geometric test of the kernel's contract (dot products in double, a plain per-voxel
// Amanatides-Woo walk in world coordinates with no hierarchy).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "kernels/view_selection.h"
#include "kernels/view_votes.h"
#include "schemas/target_set.h"
#include "schemas/view_tensor.h"
#include "schemas/voxel_grid.h"

namespace insitu::testing {

// Whether the segment a -> b (world, metres) passes through no occluding voxel: the classic
// Amanatides-Woo traversal from the voxel of a to the voxel of b, one boundary crossing at a
// time, reading every voxel's state (outside the grid: unknown).
inline bool reference_segment_clear(const VoxelGrid& map, bool unknown_occludes,
                                    const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d dir = b - a;
  Eigen::Vector3i voxel = map.voxel_of(a);
  const Eigen::Vector3i last = map.voxel_of(b);
  const double res = map.resolution_m();
  int step[3];
  double t_max[3], t_delta[3];
  for (int k = 0; k < 3; ++k) {
    if (dir[k] > 0) {
      step[k] = 1;
      t_max[k] = (map.origin_W()[k] + (voxel[k] + 1) * res - a[k]) / dir[k];
      t_delta[k] = res / dir[k];
    } else if (dir[k] < 0) {
      step[k] = -1;
      t_max[k] = (map.origin_W()[k] + voxel[k] * res - a[k]) / dir[k];
      t_delta[k] = -res / dir[k];
    } else {
      step[k] = 0;
      t_max[k] = t_delta[k] = std::numeric_limits<double>::infinity();
    }
  }
  for (;;) {
    const std::uint8_t state = map.state(voxel);
    if (state == VoxelGrid::kOccupied) return false;
    if (unknown_occludes && state == VoxelGrid::kUnknown) return false;
    if (voxel == last) return true;
    int k = 0;
    if (t_max[1] < t_max[k]) k = 1;
    if (t_max[2] < t_max[k]) k = 2;
    if (t_max[k] > 1.0) return true;  // past b without meeting its voxel: a tie at a boundary
    voxel[k] += step[k];
    t_max[k] += t_delta[k];
  }
}

// The whole tensor by the direct test of every (viewpoint, target).
inline std::vector<std::uint32_t> reference_votes(const TargetSet& targets, const VoxelGrid& map,
                                                  const ViewSpace& space,
                                                  const ViewVoteConfig& config) {
  std::vector<std::uint32_t> votes(space.size(), 0);
  const double cos_b = std::cos(config.breakdown_angle_rad);
  const double cos_f = std::cos(config.fov_rad / 2);
  for (int s = 0; s < space.sphere_count(); ++s)
    for (int ip = 0; ip < kViewBins; ++ip)
      for (int jp = 0; jp < kViewBins; ++jp) {
        const Eigen::Vector3d p = space.position_W(s, ip, jp);
        const Eigen::Vector3i pv = map.voxel_of(p);
        if (!map.contains(pv) || map.state(pv) == VoxelGrid::kOccupied) continue;
        for (std::size_t i = 0; i < targets.size(); ++i) {
          const Eigen::Vector3d tp =
              targets.position_W().col(static_cast<Eigen::Index>(i)).cast<double>();
          const Eigen::Vector3d n =
              targets.normal_W().col(static_cast<Eigen::Index>(i)).cast<double>();
          const Eigen::Vector3d d = p - tp;
          const double L = d.norm();
          if (n.dot(d) < cos_b * L) continue;
          if (L < config.min_range_m || L > config.max_range_m) continue;
          const Eigen::Vector3d p0 = tp + config.occlusion_start_m * (d / L);
          if (!reference_segment_clear(map, config.unknown_occludes, p0, p)) continue;
          const Eigen::Vector3d ray = tp - p;
          for (int io = 0; io < kViewBins; ++io)
            for (int jo = 0; jo < kViewBins; ++jo)
              if (ViewSpace::axis_W(io, jo).dot(ray) >= cos_f * L)
                ++votes[ViewTensor::index(s, ip, jp, io, jo)];
        }
      }
  return votes;
}

// The plain ranking that select_viewpoints() must equal: every counter compared with the
// threshold in double, then a partial sort by (votes descending, flat index ascending).
inline std::vector<Viewpoint> reference_select_viewpoints(const ViewTensor& tensor,
                                                          const ViewSpace& space,
                                                          std::size_t target_count,
                                                          const ViewSelectConfig& config) {
  const double threshold = config.min_fraction * static_cast<double>(target_count);
  const auto votes = tensor.votes();
  std::vector<std::pair<std::uint32_t, std::size_t>> found;
  for (std::size_t k = 0; k < votes.size(); ++k)
    if (static_cast<double>(votes[k]) > threshold) found.emplace_back(votes[k], k);
  const std::size_t keep = std::min(config.max_count, found.size());
  std::partial_sort(found.begin(), found.begin() + static_cast<std::ptrdiff_t>(keep), found.end(),
                    [](const auto& a, const auto& b) {
                      return a.first != b.first ? a.first > b.first : a.second < b.second;
                    });
  std::vector<Viewpoint> out;
  for (std::size_t k = 0; k < keep; ++k)
    out.push_back(space.viewpoint(ViewTensor::unravel(found[k].second), found[k].first));
  return out;
}

}  // namespace insitu::testing
