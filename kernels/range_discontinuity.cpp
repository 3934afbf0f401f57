#include "kernels/range_discontinuity.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kernels/range_pixels.h"

namespace insitu {

using detail::classify;
using detail::PixelClass;
using detail::range_at;
using detail::samples_per_end;

DiscontinuityRule DiscontinuityRule::for_scanner(const ScannerConfig& scanner, double noise_sigmas,
                                                 double max_incidence_rad, bool image_border) {
  const double theta = max_incidence_rad < 0.0 ? scanner.breakdown_angle_rad : max_incidence_rad;
  const double delta = scanner.fov_rad / std::min(scanner.width, scanner.height);
  DiscontinuityRule rule;
  rule.jump_offset_m = static_cast<float>(noise_sigmas * std::sqrt(2.0) * scanner.noise_sigma_m);
  rule.jump_per_m = static_cast<float>(std::cos(theta - delta) / std::cos(theta) - 1.0);
  rule.image_border = image_border;
  return rule;
}

namespace {

// A virtual pixel outside the image reads as this: nothing known.
constexpr float kOutside = std::numeric_limits<float>::quiet_NaN();

// Decides pair (A, B): 0 no line, 1 a line with A near, 2 with B near.
inline int classify_pair(float ra, float rb, const DiscontinuityRule& rule, OcclusionCause* cause) {
  const PixelClass ca = classify(ra);
  const PixelClass cb = classify(rb);
  if (ca == PixelClass::kHit && cb == PixelClass::kHit) {
    *cause = OcclusionCause::kRangeJump;
    if (ra <= rb) return rb - ra > rule.threshold_m(ra) ? 1 : 0;
    return ra - rb > rule.threshold_m(rb) ? 2 : 0;
  }
  if (ca == PixelClass::kHit) {
    *cause = cb == PixelClass::kBeyond ? OcclusionCause::kBeyondRange : OcclusionCause::kNoReturn;
    return 1;
  }
  if (cb == PixelClass::kHit) {
    *cause = ca == PixelClass::kBeyond ? OcclusionCause::kBeyondRange : OcclusionCause::kNoReturn;
    return 2;
  }
  return 0;
}

// Visits the pairs owned by the pixels of `row` in the documented order, calling
// emit(near_row, near_col, other_row, other_col, cause) for each discontinuous one.
template <class Emit>
void visit_row(const RangeImage& image, const DiscontinuityRule& rule, int row, Emit&& emit) {
  const int w = image.width;
  const int h = image.height;
  const float* here = image.range_m.data() + static_cast<std::size_t>(row) * w;
  const float* below = row + 1 < h ? here + w : nullptr;
  OcclusionCause cause;
  auto pair = [&](int col, float ra, int orow, int ocol, float rb) {
    const int near = classify_pair(ra, rb, rule, &cause);
    if (near == 1) emit(row, col, orow, ocol, cause);
    else if (near == 2) emit(orow, ocol, row, col, cause);
  };
  // The common case, two returns on one surface, decided without classify_pair() (NaN fails
  // every comparison, so it takes the general path).
  constexpr float kInf = RangeImage::kBeyondRange;
  auto continuous = [&](float ra, float rb) {
    return ra > 0.0f && rb > 0.0f && ra < kInf && rb < kInf &&
           std::abs(ra - rb) <= rule.threshold_m(std::min(ra, rb));
  };
  for (int col = 0; col < w; ++col) {
    const float r = here[col];
    if (rule.image_border && col == 0) pair(col, r, row, -1, kOutside);
    if (rule.image_border && row == 0) pair(col, r, -1, col, kOutside);
    if (col + 1 < w) {
      const float right = here[col + 1];
      if (!continuous(r, right)) pair(col, r, row, col + 1, right);
    } else if (rule.image_border) {
      pair(col, r, row, w, kOutside);
    }
    if (below != nullptr) {
      const float down = below[col];
      if (!continuous(r, down)) pair(col, r, row + 1, col, down);
    } else if (rule.image_border) {
      pair(col, r, h, col, kOutside);
    }
  }
}

// Fills the geometry of a line from its pixels, the rays (unit, world frame) and the scan origin.
inline void make_line(const RangeImage& image, int nr, int nc, int orow, int ocol,
                      OcclusionCause cause, const Eigen::Vector3f& d_near_W,
                      const Eigen::Vector3f& d_other_W, const Eigen::Vector3f& origin_W,
                      OcclusionLine* line) {
  const float r_near = range_at(image, nr, nc);
  line->near_W = origin_W + r_near * d_near_W;
  switch (cause) {
    case OcclusionCause::kRangeJump: {
      const Eigen::Vector3f far_W = origin_W + range_at(image, orow, ocol) * d_other_W;
      const Eigen::Vector3f v = far_W - line->near_W;
      line->length_m = v.norm();
      line->direction_W = v / line->length_m;
      break;
    }
    case OcclusionCause::kBeyondRange:
      line->direction_W = d_other_W;
      line->length_m = std::numeric_limits<float>::infinity();
      break;
    case OcclusionCause::kNoReturn:
      line->direction_W = -d_near_W;
      line->length_m = r_near;
      break;
  }
  Eigen::Vector3f side = d_other_W - d_near_W;
  side -= side.dot(line->direction_W) * line->direction_W;
  const float n = side.norm();
  line->side_W = n > 0.0f ? Eigen::Vector3f(side / n) : Eigen::Vector3f::Zero();
  line->near_row = nr;
  line->near_col = nc;
  line->other_row = orow;
  line->other_col = ocol;
  line->cause = cause;
}

// One task per thread: parallel_chunks runs `threads` tasks per wave and waits for each wave,
// so more tasks only add launches. The split never changes the result (outputs are per row).
std::size_t row_tasks(int height, Parallelism parallelism) {
  return static_cast<std::size_t>(std::max(1, std::min(height, parallelism.threads)));
}

}  // namespace

std::size_t count_occlusion_lines(const RangeImage& image, const PixelRayTable& rays,
                                  const DiscontinuityRule& rule, Parallelism parallelism,
                                  std::uint32_t* row_offsets) {
  const int h = rays.height();
  parallel_chunks(static_cast<std::size_t>(h), row_tasks(h, parallelism), parallelism,
                  [&](std::size_t, std::size_t begin, std::size_t end) {
                    for (std::size_t row = begin; row < end; ++row) {
                      std::uint32_t count = 0;
                      visit_row(image, rule, static_cast<int>(row),
                                [&](int, int, int, int, OcclusionCause) { ++count; });
                      row_offsets[row + 1] = count;
                    }
                  });
  row_offsets[0] = 0;
  for (int row = 0; row < h; ++row) row_offsets[row + 1] += row_offsets[row];
  return row_offsets[h];
}

void extract_occlusion_lines(const RangeImage& image, const PixelRayTable& rays,
                             const Pose& X_WS, const DiscontinuityRule& rule,
                             const std::uint32_t* row_offsets, Parallelism parallelism,
                             OcclusionLine* lines) {
  const int h = rays.height();
  const Eigen::Matrix3f R_WS = X_WS.linear().cast<float>();
  const Eigen::Vector3f origin_W = X_WS.translation().cast<float>();
  parallel_chunks(static_cast<std::size_t>(h), row_tasks(h, parallelism), parallelism,
                  [&](std::size_t, std::size_t begin, std::size_t end) {
                    for (std::size_t row = begin; row < end; ++row) {
                      OcclusionLine* out = lines + row_offsets[row];
                      visit_row(image, rule, static_cast<int>(row),
                                [&](int nr, int nc, int orow, int ocol, OcclusionCause cause) {
                                  make_line(image, nr, nc, orow, ocol, cause,
                                            R_WS * rays.ray_S(nr, nc), R_WS * rays.ray_S(orow, ocol),
                                            origin_W, out++);
                                });
                    }
                  });
}

std::size_t extract_occlusion_lines_reference(const RangeImage& image, double fov_rad,
                                              const Pose& X_WS, const DiscontinuityRule& rule,
                                              std::size_t capacity, OcclusionLine* lines) {
  const int w = image.width;
  const int h = image.height;
  auto value = [&](int row, int col) -> float {
    if (row < 0 || col < 0 || row >= h || col >= w) return kOutside;
    return range_at(image, row, col);
  };
  auto ray_W = [&](int row, int col) -> Eigen::Vector3f {
    return (X_WS.linear() * pixel_ray_S(w, h, fov_rad, row, col)).cast<float>();
  };
  const Eigen::Vector3f origin_W = X_WS.translation().cast<float>();
  std::size_t total = 0;
  auto consider = [&](int ar, int ac, int br, int bc) {
    OcclusionCause cause;
    const int near = classify_pair(value(ar, ac), value(br, bc), rule, &cause);
    if (near == 0) return;
    if (total < capacity) {
      if (near == 1)
        make_line(image, ar, ac, br, bc, cause, ray_W(ar, ac), ray_W(br, bc), origin_W, lines + total);
      else
        make_line(image, br, bc, ar, ac, cause, ray_W(br, bc), ray_W(ar, ac), origin_W, lines + total);
    }
    ++total;
  };
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      if (rule.image_border && col == 0) consider(row, col, row, -1);
      if (rule.image_border && row == 0) consider(row, col, -1, col);
      if (col + 1 < w || rule.image_border) consider(row, col, row, col + 1);
      if (row + 1 < h || rule.image_border) consider(row, col, row + 1, col);
    }
  return total;
}

std::size_t count_line_samples(std::size_t n, const OcclusionLine* lines,
                               const LineSampling& sampling, std::uint32_t* offsets) {
  offsets[0] = 0;
  for (std::size_t l = 0; l < n; ++l) {
    const std::uint32_t k = samples_per_end(lines[l], sampling);
    const std::uint32_t ends = lines[l].cause == OcclusionCause::kRangeJump ? 2 : 1;
    offsets[l + 1] = offsets[l] + ends * k;
  }
  return offsets[n];
}

void sample_lines(std::size_t n, const OcclusionLine* lines, const LineSampling& sampling,
                  const std::uint32_t* offsets, Parallelism parallelism, float* xyz_W,
                  std::uint8_t* at_far_end, std::uint32_t* line_index) {
  parallel_for(n, parallelism, [&](std::size_t l) {
    const OcclusionLine& line = lines[l];
    const std::uint32_t k_max = samples_per_end(line, sampling);
    std::uint32_t out = offsets[l];
    auto emit = [&](const Eigen::Vector3f& p, std::uint8_t far) {
      xyz_W[3 * out] = p.x();
      xyz_W[3 * out + 1] = p.y();
      xyz_W[3 * out + 2] = p.z();
      at_far_end[out] = far;
      line_index[out] = static_cast<std::uint32_t>(l);
      ++out;
    };
    for (std::uint32_t k = 1; k <= k_max; ++k)
      emit(line.near_W + (static_cast<float>(k) * sampling.spacing_m) * line.direction_W, 0);
    if (line.cause == OcclusionCause::kRangeJump) {
      const Eigen::Vector3f far_W = line.far_W();
      const Eigen::Vector3f back_W = -line.direction_W;
      for (std::uint32_t k = 1; k <= k_max; ++k)
        emit(far_W + (static_cast<float>(k) * sampling.spacing_m) * back_W, 1);
    }
  });
}

}  // namespace insitu
