#include "kernels/range_to_points.h"

#include <algorithm>

#include <Eigen/Eigenvalues>

namespace insitu {

std::size_t range_image_to_points(const RangeImage& image, const ScannerConfig& scanner,
                                  const Pose& X_WS, const Aabb& box_W, double margin_m,
                                  float* xyz_W, std::uint32_t* pixel) {
  const Eigen::Vector3d lo = box_W.min.array() - margin_m;
  const Eigen::Vector3d hi = box_W.max.array() + margin_m;
  std::size_t kept = 0;
  for (int row = 0; row < image.height; ++row) {
    for (int col = 0; col < image.width; ++col) {
      const std::size_t i = static_cast<std::size_t>(row) * image.width + col;
      const float r = image.range_m[i];
      if (!RangeImage::is_hit(r)) continue;
      const Eigen::Vector3d p_W = X_WS * (static_cast<double>(r) * pixel_ray_S(scanner, row, col));
      if ((p_W.array() < lo.array()).any() || (p_W.array() > hi.array()).any()) continue;
      xyz_W[3 * kept + 0] = static_cast<float>(p_W.x());
      xyz_W[3 * kept + 1] = static_cast<float>(p_W.y());
      xyz_W[3 * kept + 2] = static_cast<float>(p_W.z());
      pixel[kept] = static_cast<std::uint32_t>(i);
      ++kept;
    }
  }
  return kept;
}

void range_image_to_scanner_points(const RangeImage& image, const PixelRayTable& rays,
                                   Eigen::Vector3f* p_S, std::uint8_t* hit, Parallelism parallelism) {
  const int w = image.width;
  parallel_for(static_cast<std::size_t>(image.height), parallelism, [&](std::size_t row) {
    for (int col = 0; col < w; ++col) {
      const std::size_t i = row * w + col;
      const float r = image.range_m[i];
      hit[i] = RangeImage::is_hit(r) ? 1 : 0;
      if (hit[i]) p_S[i] = r * rays.ray_S(static_cast<int>(row), col);
    }
  });
}

bool window_normal(const Eigen::Vector3f* p_S, const std::uint8_t* hit, int width, int height,
                   int row, int col, int window, float radius2, int min_neighbours,
                   Eigen::Vector3f* normal_S, float* plane_offset_m) {
  const Eigen::Vector3f& c = p_S[static_cast<std::size_t>(row) * width + col];
  double n = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
  for (int r = std::max(0, row - window); r <= std::min(height - 1, row + window); ++r)
    for (int q = std::max(0, col - window); q <= std::min(width - 1, col + window); ++q) {
      const std::size_t j = static_cast<std::size_t>(r) * width + q;
      if (!hit[j]) continue;
      const Eigen::Vector3f d = p_S[j] - c;
      if (d.squaredNorm() > radius2) continue;
      const double dx = d.x(), dy = d.y(), dz = d.z();
      n += 1;
      sx += dx; sy += dy; sz += dz;
      sxx += dx * dx; sxy += dx * dy; sxz += dx * dz;
      syy += dy * dy; syz += dy * dz; szz += dz * dz;
    }
  if (n < min_neighbours) return false;
  const Eigen::Vector3d mean(sx / n, sy / n, sz / n);
  Eigen::Matrix3d cov;
  cov(0, 0) = sxx / n - mean.x() * mean.x();
  cov(0, 1) = sxy / n - mean.x() * mean.y();
  cov(0, 2) = sxz / n - mean.x() * mean.z();
  cov(1, 1) = syy / n - mean.y() * mean.y();
  cov(1, 2) = syz / n - mean.y() * mean.z();
  cov(2, 2) = szz / n - mean.z() * mean.z();
  cov(1, 0) = cov(0, 1);
  cov(2, 0) = cov(0, 2);
  cov(2, 1) = cov(1, 2);
  const double trace = cov.trace();
  if (!(trace > 0.0)) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(cov / trace);
  Eigen::Vector3d nrm = solver.eigenvectors().col(0).normalized();
  // Scanner frame: the origin is at 0, so the point's direction to the scanner is -c.
  if (nrm.dot(-c.cast<double>()) < 0.0) nrm = -nrm;
  *normal_S = nrm.cast<float>();
  if (plane_offset_m != nullptr) *plane_offset_m = static_cast<float>(nrm.dot(mean));
  return true;
}


}  // namespace insitu
