#include "kernels/icp.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "kernels/parallel.h"

namespace insitu {

namespace {

constexpr std::size_t kChunks = 64;

// Adds one source point's term; returns the matched target index or kNone. `nearest` finds the
// target point (tree or brute force), so the kernel and its reference share everything else.
// `nearest(query, max_distance2, &j, &d2)` finds the target point (tree or brute force), so the
// kernel and its reference share everything else. `hint` is a previous match or kNone.
template <class Nearest>
std::uint32_t add_point(const Nearest& nearest, const float* target_xyz,
                        const float* target_normals, const float* p_src, const float* n_src,
                        std::uint32_t hint, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                        const Eigen::Vector3d& center, const CorrespondenceGate& gate,
                        PointToPlaneSystem* sys) {
  const Eigen::Vector3d p = R * Eigen::Vector3d(p_src[0], p_src[1], p_src[2]) + t;
  const float query[3] = {static_cast<float>(p.x()), static_cast<float>(p.y()),
                          static_cast<float>(p.z())};
  float bound2 = gate.max_distance_m * gate.max_distance_m;
  if (hint != KdTree::kNone) {
    // The squared distance as KdTree computes it (target minus query, x² + y² + z² in float),
    // so the hinted point itself passes the inclusive bound.
    const float* h = target_xyz + 3 * static_cast<std::size_t>(hint);
    const float dx = h[0] - query[0];
    const float dy = h[1] - query[1];
    const float dz = h[2] - query[2];
    bound2 = std::min(bound2, dx * dx + dy * dy + dz * dz);
  }
  std::uint32_t j = KdTree::kNone;
  float d2 = 0.0f;
  if (!nearest(query, bound2, &j, &d2)) return KdTree::kNone;
  const float* qt = target_xyz + 3 * static_cast<std::size_t>(j);
  const float* nt = target_normals + 3 * static_cast<std::size_t>(j);
  const Eigen::Vector3d nq(nt[0], nt[1], nt[2]);
  if (n_src != nullptr) {
    const Eigen::Vector3d ns = R * Eigen::Vector3d(n_src[0], n_src[1], n_src[2]);
    if (ns.dot(nq) < gate.min_normal_cos) return KdTree::kNone;
  }
  const Eigen::Vector3d d = p - Eigen::Vector3d(qt[0], qt[1], qt[2]);
  const double r = nq.dot(d);
  if (gate.max_tangential_m > 0.0 &&
      (d - r * nq).squaredNorm() > gate.max_tangential_m * gate.max_tangential_m)
    return KdTree::kNone;
  double w = 1.0;
  if (gate.huber_scale_m > 0.0 && std::abs(r) > gate.huber_scale_m) w = gate.huber_scale_m / std::abs(r);
  Eigen::Matrix<double, 6, 1> J;
  J.head<3>() = (p - center).cross(nq);
  J.tail<3>() = nq;
  // Upper triangle only; the caller mirrors it once at the end.
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) sys->JtWJ(a, b) += w * J[a] * J[b];
  sys->JtWr += (w * r) * J;
  sys->sum_w += w;
  sys->sum_w_r2_m2 += w * r * r;
  sys->sum_r2_m2 += r * r;
  ++sys->inliers;
  return j;
}

void mirror_upper(PointToPlaneSystem* sys) {
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < a; ++b) sys->JtWJ(a, b) = sys->JtWJ(b, a);
}

}  // namespace

void point_to_plane_system(const KdTree& target, const float* target_xyz,
                           const float* target_normals, std::size_t n, const float* source_xyz,
                           const float* source_normals, const Pose& X,
                           const Eigen::Vector3d& center_W, const CorrespondenceGate& gate,
                           PointToPlaneSystem* out, std::uint32_t* matches,
                           const std::uint32_t* hints) {
  const Eigen::Matrix3d R = X.linear();
  const Eigen::Vector3d t = X.translation();
  const auto nearest = [&target](const float* q, float max_d2, std::uint32_t* j, float* d2) {
    return target.nearest_squared(q, max_d2, j, d2);
  };
  std::array<PointToPlaneSystem, kChunks> partial;
  parallel_tasks(kChunks, [&](std::size_t c) {
    PointToPlaneSystem sys;
    const std::size_t begin = n * c / kChunks;
    const std::size_t end = n * (c + 1) / kChunks;
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint32_t j =
          add_point(nearest, target_xyz, target_normals, source_xyz + 3 * i,
                    source_normals != nullptr ? source_normals + 3 * i : nullptr,
                    hints != nullptr ? hints[i] : KdTree::kNone, R, t, center_W, gate, &sys);
      if (matches != nullptr) matches[i] = j;
    }
    partial[c] = sys;
  });
  PointToPlaneSystem total;
  for (const PointToPlaneSystem& p : partial) total += p;  // fixed order: deterministic
  mirror_upper(&total);
  *out = total;
}

void point_to_plane_system_reference(std::size_t m, const float* target_xyz,
                                     const float* target_normals, std::size_t n,
                                     const float* source_xyz, const float* source_normals,
                                     const Pose& X, const Eigen::Vector3d& center_W,
                                     const CorrespondenceGate& gate, PointToPlaneSystem* out,
                                     std::uint32_t* matches) {
  const Eigen::Matrix3d R = X.linear();
  const Eigen::Vector3d t = X.translation();
  // Brute force takes a distance: the gate's, as no hints are used here.
  const auto nearest = [m, target_xyz, &gate](const float* q, float, std::uint32_t* j, float* d2) {
    return nearest_brute_force(m, target_xyz, q, gate.max_distance_m, j, d2);
  };
  PointToPlaneSystem sys;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t j =
        add_point(nearest, target_xyz, target_normals, source_xyz + 3 * i,
                  source_normals != nullptr ? source_normals + 3 * i : nullptr, KdTree::kNone,
                  R, t, center_W, gate, &sys);
    if (matches != nullptr) matches[i] = j;
  }
  mirror_upper(&sys);
  *out = sys;
}

Pose pose_from_update(const Eigen::Matrix<double, 6, 1>& delta, const Eigen::Vector3d& center_W) {
  const Eigen::Vector3d w = delta.head<3>();
  const double angle = w.norm();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (angle > 0.0) R = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  Pose X = Pose::Identity();
  X.linear() = R;
  X.translation() = center_W - R * center_W + delta.tail<3>();
  return X;
}

}  // namespace insitu
