#include "kernels/occlusion_normals.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "kernels/range_pixels.h"

namespace insitu {

using detail::samples_per_end;

namespace {

// Sums of 1, x, y, z, xx, xy, xz, yy, yz, zz over neighbours, in double: of offsets d = p - q
// (add()), or of absolute coordinates (add_run(), then to_offsets()).
struct Moments {
  double s[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0};

  double count() const { return s[0]; }

  void add(float dx_f, float dy_f, float dz_f) {
    const double dx = dx_f, dy = dy_f, dz = dz_f;
    s[0] += 1;
    s[1] += dx; s[2] += dy; s[3] += dz;
    s[4] += dx * dx; s[5] += dx * dy; s[6] += dx * dz;
    s[7] += dy * dy; s[8] += dy * dz; s[9] += dz * dz;
  }

  // The points a + k w, k = lo .. hi, of one end, in closed form from the sums of 1, k, k^2
  // (exact in double); one multiply-add per moment and coefficient, vectorisable.
  void add_run(const OcclusionEnd& e, int lo, int hi) {
    const double l = lo - 1, u = hi;
    const double c0 = u - l;
    const double c1 = (u * (u + 1.0) - l * (l + 1.0)) * 0.5;
    const double c2 = (u * (u + 1.0) * (2.0 * u + 1.0) - l * (l + 1.0) * (2.0 * l + 1.0)) * (1.0 / 6.0);
    using Moments10 = Eigen::Matrix<double, 10, 1>;
    Eigen::Map<Moments10>(s) += c0 * Eigen::Map<const Moments10>(e.moment[0]) +
                                c1 * Eigen::Map<const Moments10>(e.moment[1]) +
                                c2 * Eigen::Map<const Moments10>(e.moment[2]);
  }

  // Sums of absolute coordinates p -> sums of offsets d = p - q (exact algebra, in double).
  void to_offsets(const Eigen::Vector3f& q_f) {
    const double n = s[0], qx = q_f.x(), qy = q_f.y(), qz = q_f.z();
    const double sx = s[1], sy = s[2], sz = s[3];
    s[4] += -2.0 * qx * sx + n * qx * qx;
    s[5] += -qx * sy - qy * sx + n * qx * qy;
    s[6] += -qx * sz - qz * sx + n * qx * qz;
    s[7] += -2.0 * qy * sy + n * qy * qy;
    s[8] += -qy * sz - qz * sy + n * qy * qz;
    s[9] += -2.0 * qz * sz + n * qz * qz;
    s[1] -= n * qx;
    s[2] -= n * qy;
    s[3] -= n * qz;
  }

  // Smallest-eigenvalue eigenvector of the covariance (of offsets); zero (false) if degenerate
  // or too few.
  bool normal(int min_neighbours, float* out) const {
    out[0] = out[1] = out[2] = 0.0f;
    const double n = s[0];
    if (n < std::max(min_neighbours, 3)) return false;
    const double inv = 1.0 / n;
    const Eigen::Vector3d mean(s[1] * inv, s[2] * inv, s[3] * inv);
    Eigen::Matrix3d c;
    c(0, 0) = s[4] * inv - mean.x() * mean.x();
    c(0, 1) = s[5] * inv - mean.x() * mean.y();
    c(0, 2) = s[6] * inv - mean.x() * mean.z();
    c(1, 1) = s[7] * inv - mean.y() * mean.y();
    c(1, 2) = s[8] * inv - mean.y() * mean.z();
    c(2, 2) = s[9] * inv - mean.z() * mean.z();
    c(1, 0) = c(0, 1);
    c(2, 0) = c(0, 2);
    c(2, 1) = c(1, 2);
    const double trace = c.trace();
    if (!(trace > 0.0)) return false;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
    solver.computeDirect(c / trace);
    const Eigen::Vector3d v = solver.eigenvectors().col(0).normalized();
    out[0] = static_cast<float>(v.x());
    out[1] = static_cast<float>(v.y());
    out[2] = static_cast<float>(v.z());
    return true;
  }
};

}  // namespace

namespace {

OcclusionEnd make_end(const Eigen::Vector3f& anchor, const Eigen::Vector3f& direction,
                      std::uint32_t samples, std::int32_t col, const LineSampling& sampling,
                      const Eigen::Vector3f& origin_W) {
  OcclusionEnd e;
  e.anchor_W = anchor;
  e.direction_W = direction;
  e.samples = samples;
  e.col = col;
  // |p(s) - origin| over s in [h, K h] is convex in s: its maximum is at an end, its minimum at
  // an end or at the foot of the perpendicular from the origin. Widened by a float ulp or so.
  const float h = sampling.spacing_m, s_max = static_cast<float>(samples) * h;
  const Eigen::Vector3f rel = anchor - origin_W;
  const float d1 = (rel + h * direction).norm(), d2 = (rel + s_max * direction).norm();
  const float foot = std::clamp(-rel.dot(direction), h, s_max);
  const float d0 = (rel + foot * direction).norm();
  e.depth_lo_m = std::min({d0, d1, d2}) * (1.0f - 1e-5f);
  e.depth_hi_m = std::max(d1, d2) * (1.0f + 1e-5f);
  double a[3], w[3];
  for (int i = 0; i < 3; ++i) {
    a[i] = anchor[i];
    w[i] = static_cast<double>(sampling.spacing_m) * direction[i];
  }
  e.moment[0][0] = 1.0;
  e.moment[1][0] = e.moment[2][0] = 0.0;
  for (int i = 0; i < 3; ++i) {
    e.moment[0][1 + i] = a[i];
    e.moment[1][1 + i] = w[i];
    e.moment[2][1 + i] = 0.0;
  }
  int t = 4;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j, ++t) {
      e.moment[0][t] = a[i] * a[j];
      e.moment[1][t] = a[i] * w[j] + w[i] * a[j];
      e.moment[2][t] = w[i] * w[j];
    }
  return e;
}

}  // namespace

std::size_t index_occlusion_ends(std::size_t n, const OcclusionLine* lines,
                                 const LineSampling& sampling, const Eigen::Vector3f& origin_W,
                                 int width, int height, const Aabb* region_W, float margin_m,
                                 std::uint32_t* pixel_offsets, OcclusionEnd* ends) {
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  auto pixel = [&](const OcclusionLine& line) {
    return static_cast<std::size_t>(line.near_row) * width + line.near_col;
  };
  Eigen::Array3f lo = Eigen::Array3f::Constant(-std::numeric_limits<float>::infinity()), hi = -lo;
  if (region_W != nullptr) {
    lo = region_W->min.cast<float>().array() - margin_m;
    hi = region_W->max.cast<float>().array() + margin_m;
  }
  // Whether an end's samples (the segment from the first to the last) may come within margin_m
  // of the region: their bounding box meets the grown region (conservative).
  auto kept = [&](const Eigen::Vector3f& anchor, const Eigen::Vector3f& direction, std::uint32_t k) {
    const Eigen::Array3f a = (anchor + sampling.spacing_m * direction).array();
    const Eigen::Array3f b = (anchor + (static_cast<float>(k) * sampling.spacing_m) * direction).array();
    return !((a.max(b) < lo).any() || (a.min(b) > hi).any());
  };
  for (std::size_t p = 0; p <= pixels; ++p) pixel_offsets[p] = 0;
  for (std::size_t l = 0; l < n; ++l) {
    const OcclusionLine& line = lines[l];
    const std::uint32_t k = samples_per_end(line, sampling);
    if (k == 0) continue;
    pixel_offsets[pixel(line) + 1] += kept(line.near_W, line.direction_W, k) ? 1 : 0;
    if (line.cause == OcclusionCause::kRangeJump)
      pixel_offsets[pixel(line) + 1] += kept(line.far_W(), -line.direction_W, k) ? 1 : 0;
  }
  for (std::size_t p = 0; p < pixels; ++p) pixel_offsets[p + 1] += pixel_offsets[p];
  // Stable placement, with pixel_offsets[p] as pixel p's cursor: afterwards it holds the start
  // of pixel p + 1, so the offsets are shifted back by one pixel.
  for (std::size_t l = 0; l < n; ++l) {
    const OcclusionLine& line = lines[l];
    const std::uint32_t k = samples_per_end(line, sampling);
    if (k == 0) continue;
    std::uint32_t& cursor = pixel_offsets[pixel(line)];
    if (kept(line.near_W, line.direction_W, k))
      ends[cursor++] = make_end(line.near_W, line.direction_W, k, line.near_col, sampling, origin_W);
    if (line.cause == OcclusionCause::kRangeJump && kept(line.far_W(), -line.direction_W, k))
      ends[cursor++] = make_end(line.far_W(), -line.direction_W, k, line.near_col, sampling, origin_W);
  }
  for (std::size_t p = pixels; p > 0; --p) pixel_offsets[p] = pixel_offsets[p - 1];
  pixel_offsets[0] = 0;
  return pixel_offsets[pixels];
}

void occlusion_surface_normals(const OcclusionEnd* ends, const std::uint32_t* pixel_offsets,
                               const PixelRayTable& rays, const Pose& X_WS, float spacing_m,
                               std::size_t m, const float* query_xyz, float radius_m,
                               int min_neighbours, Parallelism parallelism, float* normals_xyz,
                               std::uint32_t* neighbours) {
  const Pose X_SW = X_WS.inverse();
  const Eigen::Matrix3f R_SW = X_SW.linear().cast<float>();
  const Eigen::Vector3f t_SW = X_SW.translation().cast<float>();
  const int w = rays.width();
  const int h = rays.height();
  const double fov = rays.fov_rad();
  const double row_angle = fov / h;
  const double col_angle = fov / w;
  const double cos_half_fov = std::cos(fov / 2.0);
  const float r2 = radius_m * radius_m;
  const float inverse_spacing = 1.0f / spacing_m;
  // One task per thread (one launch), each taking every tasks-th query: the queries' costs vary
  // with the lines around them, and neighbouring queries cost alike, so interleaving balances.
  const std::size_t tasks = std::max<std::size_t>(1, std::min<std::size_t>(m, static_cast<std::size_t>(std::max(1, parallelism.threads))));
  parallel_chunks(tasks, tasks, parallelism, [&](std::size_t task, std::size_t, std::size_t) {
  for (std::size_t i = task; i < m; i += tasks) {
    const float* qp = query_xyz + 3 * i;
    const Eigen::Vector3f q(qp[0], qp[1], qp[2]);
    const Eigen::Vector3f q_S = R_SW * q + t_SW;
    const float t = q_S.norm();
    // The window of near pixels (the whole image if the ball holds the scanner).
    int row_lo = 0, row_hi = h - 1, col_lo = 0, col_hi = w - 1;
    float row_f, col_f;
    const double x = static_cast<double>(radius_m) / t;
    // angle: asin(x) <= x / sqrt(1 - x^2); cos(beta) over the window >= cos(fov / 2) - angle.
    const double angle = x < 0.5 ? x / std::sqrt(1.0 - x * x) : 0.0;
    const double cos_beta = cos_half_fov - angle;
    if (x < 0.5 && cos_beta > 0.1 && rays.project(q_S, &row_f, &col_f)) {
      const int rows = static_cast<int>(angle / row_angle) + 3;
      const int cols = static_cast<int>(angle / (cos_beta * col_angle)) + 3;
      const int rc = static_cast<int>(std::floor(row_f + 0.5f));
      const int cc = static_cast<int>(std::floor(col_f + 0.5f));
      row_lo = std::max(row_lo, rc - rows);
      row_hi = std::min(row_hi, rc + rows);
      col_lo = std::max(col_lo, cc - cols);
      col_hi = std::min(col_hi, cc + cols);
    }
    Moments mom;
    for (int row = row_lo; row <= row_hi; ++row) {
      const std::size_t first = static_cast<std::size_t>(row) * w;
      const OcclusionEnd* end = ends + pixel_offsets[first + col_hi + 1];
      for (const OcclusionEnd* it = ends + pixel_offsets[first + col_lo]; it != end; ++it) {
        // Depth first (a point within r of q is within r of its distance to the origin): the
        // cheapest test, and it rejects most lines of other surfaces.
        if (t + radius_m < it->depth_lo_m || t - radius_m > it->depth_hi_m) continue;
        // Samples anchor + (k h) v, k = 1 .. K: the ball meets the line in the interval
        // s in [s_c - half, s_c + half], so the samples inside are the run k in [lo, hi].
        const float ax = it->anchor_W.x() - q.x();
        const float ay = it->anchor_W.y() - q.y();
        const float az = it->anchor_W.z() - q.z();
        const float s_c = -(ax * it->direction_W.x() + ay * it->direction_W.y() + az * it->direction_W.z());
        const float perp2 = ax * ax + ay * ay + az * az - s_c * s_c;
        if (perp2 > r2) continue;
        // Does the ball reach the sampled part s in [h, K h]? (No square root needed.)
        const auto k_max = static_cast<float>(it->samples);
        const float s_near = std::clamp(s_c, spacing_m, k_max * spacing_m);
        if (perp2 + (s_c - s_near) * (s_c - s_near) > r2) continue;
        const float half = std::sqrt(r2 - perp2);
        const float lo_f = (s_c - half) * inverse_spacing;
        const float hi_f = (s_c + half) * inverse_spacing;
        // lo = max(1, ceil(lo_f)), hi = min(K, floor(hi_f)); both arguments are >= 1 where
        // truncation is needed, so truncation is floor there.
        int lo = 1;
        if (lo_f > 1.0f) {
          lo = static_cast<int>(lo_f);
          lo += static_cast<float>(lo) < lo_f ? 1 : 0;
        }
        const int hi = hi_f >= k_max ? static_cast<int>(it->samples) : static_cast<int>(hi_f);
        if (lo <= hi) mom.add_run(*it, lo, hi);
      }
    }
    mom.to_offsets(q);
    mom.normal(min_neighbours, normals_xyz + 3 * i);
    neighbours[i] = static_cast<std::uint32_t>(mom.count());
  }
  });
}

void occlusion_surface_normals_reference(std::size_t k, const float* samples_xyz, std::size_t m,
                                         const float* query_xyz, float radius_m,
                                         int min_neighbours, float* normals_xyz,
                                         std::uint32_t* neighbours) {
  const float r2 = radius_m * radius_m;
  for (std::size_t i = 0; i < m; ++i) {
    const float* q = query_xyz + 3 * i;
    Moments mom;
    for (std::size_t j = 0; j < k; ++j) {
      const float* p = samples_xyz + 3 * j;
      const float dx = p[0] - q[0];
      const float dy = p[1] - q[1];
      const float dz = p[2] - q[2];
      if (dx * dx + dy * dy + dz * dz <= r2) mom.add(dx, dy, dz);
    }
    mom.normal(min_neighbours, normals_xyz + 3 * i);
    neighbours[i] = static_cast<std::uint32_t>(mom.count());
  }
}

}  // namespace insitu
