#include "kernels/scan_visibility.h"

#include <algorithm>
#include <cmath>

#include "kernels/range_pixels.h"

namespace insitu {

using detail::classify;
using detail::PixelClass;
using detail::range_at;

void observed_by_scan(std::size_t n, const float* xyz_W, const RangeImage& image,
                      const PixelRayTable& rays, const Pose& X_WS, const DiscontinuityRule& rule,
                      float tolerance_m, float max_range_m, Parallelism parallelism,
                      std::uint8_t* observed) {
  const Pose X_SW = X_WS.inverse();
  const Eigen::Matrix3f R_SW = X_SW.linear().cast<float>();
  const Eigen::Vector3f t_SW = X_SW.translation().cast<float>();
  const int w = rays.width();
  const int h = rays.height();
  parallel_for(n, parallelism, [&](std::size_t i) {
    observed[i] = 0;
    const Eigen::Vector3f p_W(xyz_W[3 * i], xyz_W[3 * i + 1], xyz_W[3 * i + 2]);
    const Eigen::Vector3f p_S = R_SW * p_W + t_SW;
    float row_f, col_f;
    if (!rays.project(p_S, &row_f, &col_f)) return;
    const int rn = static_cast<int>(std::lround(row_f));
    const int cn = static_cast<int>(std::lround(col_f));
    if (rn < 1 || cn < 1 || rn > h - 2 || cn > w - 2) return;
    float r[3][3];
    int hits = 0, beyond = 0;
    for (int dr = 0; dr < 3; ++dr)
      for (int dc = 0; dc < 3; ++dc) {
        const float v = range_at(image, rn - 1 + dr, cn - 1 + dc);
        r[dr][dc] = v;
        const PixelClass c = classify(v);
        if (c == PixelClass::kHit) ++hits;
        else if (c == PixelClass::kBeyond) ++beyond;
        else return;  // beside a no-return: nothing is known there
      }
    const float t = p_S.norm();
    if (beyond == 9) {
      observed[i] = t <= max_range_m ? 1 : 0;
      return;
    }
    if (hits != 9) return;  // a return beside a beyond-range ray: a discontinuity
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 2; ++b) {
        // Horizontal pair (a, b)-(a, b+1) and vertical pair (b, a)-(b+1, a).
        const float h0 = r[a][b], h1 = r[a][b + 1];
        if (std::abs(h0 - h1) > rule.threshold_m(std::min(h0, h1))) return;
        const float v0 = r[b][a], v1 = r[b + 1][a];
        if (std::abs(v0 - v1) > rule.threshold_m(std::min(v0, v1))) return;
      }
    // Bilinear interpolation in the 2 x 2 block holding (row_f, col_f), inside the 3 x 3 one.
    const int r0 = std::clamp(static_cast<int>(std::floor(row_f)), rn - 1, rn);
    const int c0 = std::clamp(static_cast<int>(std::floor(col_f)), cn - 1, cn);
    const float fr = std::clamp(row_f - static_cast<float>(r0), 0.0f, 1.0f);
    const float fc = std::clamp(col_f - static_cast<float>(c0), 0.0f, 1.0f);
    const int br = r0 - (rn - 1);
    const int bc = c0 - (cn - 1);
    const float top = (1.0f - fc) * r[br][bc] + fc * r[br][bc + 1];
    const float bottom = (1.0f - fc) * r[br + 1][bc] + fc * r[br + 1][bc + 1];
    const float range = (1.0f - fr) * top + fr * bottom;
    observed[i] = t <= range + tolerance_m ? 1 : 0;
  });
}

}  // namespace insitu
