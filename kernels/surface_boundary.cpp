#include "kernels/surface_boundary.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Geometry>

namespace insitu {

namespace {

// The widest gap of `angles` (sorted in place) around the circle and its bisector's angle.
// Fewer than min_neighbours angles: gap 0.
template <class Real>
void widest_gap(std::vector<Real>& angles, int min_neighbours, Real* gap, Real* bisector) {
  *gap = 0;
  *bisector = 0;
  if (angles.empty() || static_cast<int>(angles.size()) < min_neighbours) return;
  std::sort(angles.begin(), angles.end());
  const Real two_pi = static_cast<Real>(2.0 * std::numbers::pi);
  Real best = two_pi - angles.back() + angles.front();
  Real start = angles.back();
  for (std::size_t i = 0; i + 1 < angles.size(); ++i) {
    const Real d = angles[i + 1] - angles[i];
    if (d > best) {
      best = d;
      start = angles[i];
    }
  }
  *gap = best;
  *bisector = start + best / 2;
}

}  // namespace

void surface_boundary(const KdTree& tree, std::size_t n, const float* query_xyz,
                      const float* query_normals, const BoundaryRule& rule,
                      Parallelism parallelism, float* gap_rad, float* outward_xyz) {
  const std::size_t tasks = std::max<std::size_t>(1, std::min<std::size_t>(n, 64));
  parallel_chunks(n, tasks, parallelism, [&](std::size_t, std::size_t begin, std::size_t end) {
    std::vector<float> angles;
    for (std::size_t i = begin; i < end; ++i) {
      const Eigen::Map<const Eigen::Vector3f> q(query_xyz + 3 * i);
      const Eigen::Vector3f normal = Eigen::Map<const Eigen::Vector3f>(query_normals + 3 * i);
      const Eigen::Vector3f u = normal.unitOrthogonal();
      const Eigen::Vector3f v = normal.cross(u);
      angles.clear();
      tree.for_each_in_radius(q.data(), rule.radius_m,
                              [&](std::uint32_t, float d2, float x, float y, float z) {
                                if (d2 == 0.0f) return;
                                const Eigen::Vector3f d(x - q.x(), y - q.y(), z - q.z());
                                angles.push_back(std::atan2(v.dot(d), u.dot(d)));
                              });
      float gap = 0.0f, bisector = 0.0f;
      widest_gap(angles, rule.min_neighbours, &gap, &bisector);
      gap_rad[i] = gap;
      Eigen::Map<Eigen::Vector3f> out(outward_xyz + 3 * i);
      if (gap > 0.0f)
        out = (std::cos(bisector) * u + std::sin(bisector) * v).normalized();
      else
        out.setZero();
    }
  });
}

void surface_boundary_reference(std::size_t m, const float* cloud_xyz, std::size_t n,
                                const float* query_xyz, const float* query_normals,
                                const BoundaryRule& rule, float* gap_rad, float* outward_xyz) {
  const double r2 = static_cast<double>(rule.radius_m) * rule.radius_m;
  std::vector<double> angles;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = Eigen::Map<const Eigen::Vector3f>(query_xyz + 3 * i).cast<double>();
    const Eigen::Vector3d normal =
        Eigen::Map<const Eigen::Vector3f>(query_normals + 3 * i).cast<double>();
    const Eigen::Vector3d u = normal.unitOrthogonal();
    const Eigen::Vector3d v = normal.cross(u);
    angles.clear();
    for (std::size_t j = 0; j < m; ++j) {
      const Eigen::Vector3d d =
          Eigen::Map<const Eigen::Vector3f>(cloud_xyz + 3 * j).cast<double>() - q;
      const double d2 = d.squaredNorm();
      if (d2 == 0.0 || d2 > r2) continue;
      angles.push_back(std::atan2(v.dot(d), u.dot(d)));
    }
    double gap = 0.0, bisector = 0.0;
    widest_gap(angles, rule.min_neighbours, &gap, &bisector);
    gap_rad[i] = static_cast<float>(gap);
    Eigen::Map<Eigen::Vector3f> out(outward_xyz + 3 * i);
    if (gap > 0.0)
      out = (std::cos(bisector) * u + std::sin(bisector) * v).normalized().cast<float>();
    else
      out.setZero();
  }
}

}  // namespace insitu
