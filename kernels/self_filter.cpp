#include "kernels/self_filter.h"

#include <algorithm>
#include <array>
#include <limits>

namespace insitu {
namespace {

// A task's share of the cleared-hit count; tasks write their own slot, summed in task order.
constexpr std::size_t kMaxTasks = 64;
constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

double distance_to_capsule_axis(const Capsule& capsule, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d ab = capsule.b_W - capsule.a_W;
  const double ab2 = ab.squaredNorm();
  const double t = ab2 > 0.0 ? std::clamp((p_W - capsule.a_W).dot(ab) / ab2, 0.0, 1.0) : 0.0;
  return (capsule.a_W + t * ab - p_W).norm();
}

std::size_t exclude_body_hits(std::size_t n, const Eigen::Vector3d* end_W,
                              std::span<const Capsule> body_W, double margin_m,
                              Parallelism parallelism, std::uint8_t* end_is_hit) {
  if (n == 0 || body_W.empty()) return 0;
  const std::size_t tasks = std::clamp<std::size_t>(
      static_cast<std::size_t>(std::max(1, parallelism.threads)), 1, std::min(n, kMaxTasks));
  // Most returns are far from the robot: one test against the box around the whole body first.
  Eigen::Vector3d body_lo = Eigen::Vector3d::Constant(kInf), body_hi = -body_lo;
  for (const Capsule& capsule : body_W) {
    const double reach_m = capsule.radius_m + margin_m;
    body_lo = body_lo.cwiseMin(capsule.a_W.cwiseMin(capsule.b_W) - Eigen::Vector3d::Constant(reach_m));
    body_hi = body_hi.cwiseMax(capsule.a_W.cwiseMax(capsule.b_W) + Eigen::Vector3d::Constant(reach_m));
  }
  std::array<std::size_t, kMaxTasks> cleared{};
  parallel_chunks(n, tasks, parallelism, [&](std::size_t task, std::size_t begin, std::size_t end) {
    std::size_t count = 0;
    for (std::size_t i = begin; i < end; ++i) {
      if (!end_is_hit[i]) continue;
      if (!((end_W[i].array() >= body_lo.array()).all() && (end_W[i].array() <= body_hi.array()).all()))
        continue;
      for (const Capsule& capsule : body_W) {
        const double reach_m = capsule.radius_m + margin_m;
        // Cheap rejection by the capsule's bounding box before the segment distance.
        const Eigen::Vector3d lo = capsule.a_W.cwiseMin(capsule.b_W).array() - reach_m;
        const Eigen::Vector3d hi = capsule.a_W.cwiseMax(capsule.b_W).array() + reach_m;
        if ((end_W[i].array() < lo.array()).any() || (end_W[i].array() > hi.array()).any())
          continue;
        if (distance_to_capsule_axis(capsule, end_W[i]) <= reach_m) {
          end_is_hit[i] = 0;
          ++count;
          break;
        }
      }
    }
    cleared[task] = count;
  });
  std::size_t total = 0;
  for (std::size_t t = 0; t < tasks; ++t) total += cleared[t];
  return total;
}

}  // namespace insitu
