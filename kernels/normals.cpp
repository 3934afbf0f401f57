#include "kernels/normals.h"

#include <algorithm>
#include <array>

#include <Eigen/Eigenvalues>

#include "kernels/parallel.h"

namespace insitu {

namespace {

// Sums of the neighbours' offsets d = p - query and of their outer products.
struct Moments {
  double n = 0;
  double sx = 0, sy = 0, sz = 0;
  double sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;

  void add(float x, float y, float z, const float* q) {
    const double dx = static_cast<double>(x) - q[0];
    const double dy = static_cast<double>(y) - q[1];
    const double dz = static_cast<double>(z) - q[2];
    n += 1;
    sx += dx; sy += dy; sz += dz;
    sxx += dx * dx; sxy += dx * dy; sxz += dx * dz;
    syy += dy * dy; syz += dy * dz; szz += dz * dz;
  }
};

void write_normal(const Moments& m, const float* q, int min_neighbours,
                  const Eigen::Vector3f& viewpoint, float* normal, std::uint8_t* ok) {
  if (m.n < std::max(min_neighbours, 3)) {
    normal[0] = normal[1] = normal[2] = 0.0f;
    *ok = 0;
    return;
  }
  const double inv = 1.0 / m.n;
  const Eigen::Vector3d mean(m.sx * inv, m.sy * inv, m.sz * inv);
  Eigen::Matrix3d c;
  c(0, 0) = m.sxx * inv - mean.x() * mean.x();
  c(0, 1) = m.sxy * inv - mean.x() * mean.y();
  c(0, 2) = m.sxz * inv - mean.x() * mean.z();
  c(1, 1) = m.syy * inv - mean.y() * mean.y();
  c(1, 2) = m.syz * inv - mean.y() * mean.z();
  c(2, 2) = m.szz * inv - mean.z() * mean.z();
  c(1, 0) = c(0, 1);
  c(2, 0) = c(0, 2);
  c(2, 1) = c(1, 2);
  const double trace = c.trace();
  if (!(trace > 0.0)) {  // all neighbours at one spot: no plane to speak of
    normal[0] = normal[1] = normal[2] = 0.0f;
    *ok = 0;
    return;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(c / trace);  // unit trace: the closed form is best conditioned there
  Eigen::Vector3d nrm = solver.eigenvectors().col(0).normalized();
  const Eigen::Vector3d to_view(static_cast<double>(viewpoint.x()) - q[0],
                                static_cast<double>(viewpoint.y()) - q[1],
                                static_cast<double>(viewpoint.z()) - q[2]);
  if (nrm.dot(to_view) < 0.0) nrm = -nrm;
  normal[0] = static_cast<float>(nrm.x());
  normal[1] = static_cast<float>(nrm.y());
  normal[2] = static_cast<float>(nrm.z());
  *ok = 1;
}

constexpr std::size_t kChunks = 256;

}  // namespace

void pca_normals(const KdTree& tree, std::size_t n, const float* query_xyz, float radius_m,
                 int min_neighbours, const Eigen::Vector3f& viewpoint, float* normals_xyz,
                 std::uint8_t* ok) {
  parallel_tasks(kChunks, [&](std::size_t c) {
    const std::size_t begin = n * c / kChunks;
    const std::size_t end = n * (c + 1) / kChunks;
    for (std::size_t i = begin; i < end; ++i) {
      const float* q = query_xyz + 3 * i;
      Moments m;
      tree.for_each_in_radius(q, radius_m, [&](std::uint32_t, float, float x, float y, float z) {
        m.add(x, y, z, q);
      });
      write_normal(m, q, min_neighbours, viewpoint, normals_xyz + 3 * i, ok + i);
    }
  });
}

void pca_normals_reference(std::size_t m, const float* cloud_xyz, std::size_t n,
                           const float* query_xyz, float radius_m, int min_neighbours,
                           const Eigen::Vector3f& viewpoint, float* normals_xyz,
                           std::uint8_t* ok) {
  const float r2 = radius_m * radius_m;
  for (std::size_t i = 0; i < n; ++i) {
    const float* q = query_xyz + 3 * i;
    Moments mom;
    for (std::size_t j = 0; j < m; ++j) {
      const float* p = cloud_xyz + 3 * j;
      const float dx = p[0] - q[0];
      const float dy = p[1] - q[1];
      const float dz = p[2] - q[2];
      if (dx * dx + dy * dy + dz * dz <= r2) mom.add(p[0], p[1], p[2], q);
    }
    write_normal(mom, q, min_neighbours, viewpoint, normals_xyz + 3 * i, ok + i);
  }
}

}  // namespace insitu
