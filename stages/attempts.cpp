#include "stages/attempts.h"

#include <algorithm>
#include <cmath>

#include "schemas/dataset.h"
#include "schemas/point_set.h"
#include "schemas/scan.h"
#include "stages/planning_buffers.h"

namespace insitu {

std::size_t count_attempts(const ScannerConfig& scanner, const Pose& X_WS, int scan_index,
                           TargetSet* targets) {
  const Eigen::Vector3d origin_W = X_WS.translation();
  const Eigen::Vector3d axis_W = X_WS.linear().col(2);
  const double cos_half_fov = std::cos(0.5 * scanner.fov_rad);
  const double cos_breakdown = std::cos(scanner.breakdown_angle_rad);
  std::size_t counted = 0;
  for (std::size_t i = 0; i < targets->size(); ++i) {
    if (targets->scan_index()[i] == scan_index) continue;
    const auto c = static_cast<Eigen::Index>(i);
    const Eigen::Vector3d to_target = targets->position_W().col(c).cast<double>() - origin_W;
    const double range = to_target.norm();
    if (!(range >= scanner.min_range_m && range <= scanner.max_range_m)) continue;
    const Eigen::Vector3d ray = to_target / range;
    if (ray.dot(axis_W) < cos_half_fov) continue;
    if (-ray.dot(targets->normal_W().col(c).cast<double>()) < cos_breakdown) continue;
    std::uint8_t& attempts = targets->mutable_attempts()[i];
    if (attempts < 255) ++attempts;
    ++counted;
  }
  return counted;
}

TargetSet box_face_targets(const Aabb& box, double spacing_m) {
  TargetSet out;
  const Eigen::Vector3d lo = box.min, hi = box.max, size = hi - lo;
  const auto count = [&](double side) {
    // Less a hair, so that a side of exactly k spacings (up to rounding) gets k points.
    return std::clamp(static_cast<int>(std::ceil(side / spacing_m - 1e-9)), 2, 16);
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const int nu = count(size[u]), nv = count(size[v]);
    for (int side = 0; side < 2; ++side) {
      Eigen::Vector3f normal = Eigen::Vector3f::Zero();
      normal[axis] = side == 0 ? -1.0f : 1.0f;
      for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
          Eigen::Vector3d p;
          p[axis] = side == 0 ? lo[axis] : hi[axis];
          p[u] = lo[u] + size[u] * (i + 0.5) / nu;
          p[v] = lo[v] + size[v] * (j + 0.5) / nv;
          const std::size_t k = out.size();
          out.resize(k + 1);
          const auto c = static_cast<Eigen::Index>(k);
          out.mutable_position_W().col(c) = p.cast<float>();
          out.mutable_normal_W().col(c) = normal;
          out.mutable_kind()[k] = TargetKind::kNear;
          out.mutable_scan_index()[k] = -1;
          out.mutable_weight()[k] = 1.0f;
          out.mutable_pca_normal()[k] = 0;
          out.mutable_attempts()[k] = 0;
        }
    }
  }
  return out;
}

TargetSet active_targets(const TargetSet& all, int max_attempts) {
  TargetSet out = all;
  std::vector<std::uint8_t> keep(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) keep[i] = all.attempts()[i] < max_attempts ? 1 : 0;
  out.keep_if(keep);
  return out;
}

void AttemptsStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(buffer::kTaken);
  const ScanOrigin& origin = buffers.get(buffer::kScanOrigin);
  TargetSet& targets = buffers.get(buffer::kTargets);
  if (origin.kind == "modeling") {
    count_attempts(scanner_, scan.X_WS, scan.index, &targets);
    if (origin.view_flat_index && *origin.view_flat_index < config_.view_space_size) {
      auto& visited = buffers.get(buffer::kVisitedViews).flat_indices;
      const auto flat = static_cast<std::size_t>(*origin.view_flat_index);
      visited.insert(std::upper_bound(visited.begin(), visited.end(), flat), flat);
    }
  }
  // Nothing of the object seen: the box's faces stand in for its targets (the file comment).
  buffers.get(buffer::kActiveTargets) =
      buffers.get(buffer::kModel).size() == 0
          ? box_face_targets(config_.object_bbox, config_.box_target_spacing_m)
          : active_targets(targets, config_.max_attempts);
}

}  // namespace insitu
