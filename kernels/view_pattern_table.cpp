#include "kernels/view_pattern_table.h"

#include <algorithm>
#include <cmath>

#include "kernels/multiversion.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace insitu::detail {

void build_pattern_table(double cos_half_fov, PatternTable* table) {
  table->cos_half_fov = cos_half_fov;
  const double cf = cos_half_fov;
  const double dth = kPi / kThetaCells;
  // q_io over each theta cell: extremes at the ends and at the one critical point, where
  // cos th_e = cos th_o / cos(fov/2).
  std::vector<double> q_lo(static_cast<std::size_t>(kThetaCells) * kB),
      q_hi(static_cast<std::size_t>(kThetaCells) * kB);
  for (int ct = 0; ct < kThetaCells; ++ct) {
    const double ta = std::max(0.0, ct * dth - kThetaPadRad);
    const double tb = std::min(kPi, (ct + 1) * dth + kThetaPadRad);
    for (int io = 0; io < kB; ++io) {
      const double th_o = ViewSpace::theta_rad(io);
      const double so = std::sin(th_o), co = std::cos(th_o);
      auto q = [&](double t) { return (cf - co * std::cos(t)) / (so * std::sin(t)); };
      double lo = std::min(q(ta), q(tb)), hi = std::max(q(ta), q(tb));
      const double c = co / cf;
      if (std::abs(c) <= 1.0) {
        const double tc = std::acos(c);
        if (tc > ta && tc < tb) {
          lo = std::min(lo, q(tc));
          hi = std::max(hi, q(tc));
        }
      }
      q_lo[static_cast<std::size_t>(ct * kB + io)] = lo;
      q_hi[static_cast<std::size_t>(ct * kB + io)] = hi;
    }
  }
  // cos(phi_j - phi_e) over each phi cell for bin j* + k, k in [-16, 16).
  std::vector<double> c_lo(static_cast<std::size_t>(kPhiCells) * kB),
      c_hi(static_cast<std::size_t>(kPhiCells) * kB);
  for (int cfc = 0; cfc < kPhiCells; ++cfc) {
    const double fa = static_cast<double>(cfc) / kPhiCells - kPhiPadBins;
    const double fb = static_cast<double>(cfc + 1) / kPhiCells + kPhiPadBins;
    for (int k = -kB / 2; k < kB / 2; ++k) {
      const double a = (k + 0.5 - fb) * kDeltaPhi, b = (k + 0.5 - fa) * kDeltaPhi;
      double lo = std::min(std::cos(a), std::cos(b)), hi = std::max(std::cos(a), std::cos(b));
      if (a <= 0.0 && b >= 0.0) hi = 1.0;
      if ((a <= -kPi && b >= -kPi) || (a <= kPi && b >= kPi)) lo = -1.0;
      c_lo[static_cast<std::size_t>(cfc * kB + k + kB / 2)] = lo;
      c_hi[static_cast<std::size_t>(cfc * kB + k + kB / 2)] = hi;
    }
  }
  const std::size_t cells = static_cast<std::size_t>(kThetaCells) * kPhiCells;
  std::vector<std::uint32_t> run_begin(1, 0), runs;  // packed with the stride at the end
  table->amb_begin.assign(1, 0);
  table->amb.clear();
  table->exact.assign(cells, 0);
  table->row_lo.assign(cells, 0);
  table->row_hi.assign(cells, kB - 1);
  for (int ct = 0; ct < kThetaCells; ++ct)
    for (int cfc = 0; cfc < kPhiCells; ++cfc) {
      const std::size_t cell = static_cast<std::size_t>(ct * kPhiCells + cfc);
      const std::size_t runs_before = runs.size(), amb_before = table->amb.size();
      bool exact = ct == 0 || ct == kThetaCells - 1;
      for (int io = 0; io < kB && !exact; ++io) {
        const double lo = q_lo[static_cast<std::size_t>(ct * kB + io)];
        const double hi = q_hi[static_cast<std::size_t>(ct * kB + io)];
        if (lo > 1.0 + kCosMargin) continue;  // no bin can reach the cone
        const std::uint32_t row_offset = static_cast<std::uint32_t>(io * kDiffWidth + kDiffOffset);
        if (hi < -1.0 - kCosMargin) {  // every bin is inside it
          runs.push_back((row_offset - kB / 2) | (static_cast<std::uint32_t>(kB) << 16));
          continue;
        }
        int start = 0, len = 0;
        bool broken = false;
        for (int k = -kB / 2; k < kB / 2; ++k) {
          const std::size_t ck = static_cast<std::size_t>(cfc * kB + k + kB / 2);
          const bool in = c_lo[ck] - hi > kCosMargin;
          const bool out = c_hi[ck] - lo < -kCosMargin;
          if (in) {
            if (len == 0) start = k;
            broken = broken || start + len != k;  // the run must be contiguous
            ++len;
          } else if (!out) {
            table->amb.push_back(static_cast<std::uint32_t>(io * kDiffWidth + kDiffOffset + k) |
                                 (static_cast<std::uint32_t>(io) << 12) |
                                 (static_cast<std::uint32_t>(k + kB / 2) << 17));
          }
        }
        if (broken) exact = true;
        if (len > 0)
          runs.push_back(static_cast<std::uint32_t>(static_cast<int>(row_offset) + start) |
                         (static_cast<std::uint32_t>(len) << 16));
      }
      if (exact) {
        runs.resize(runs_before);
        table->amb.resize(amb_before);
        table->exact[cell] = 1;
      } else {
        int lo = kB, hi = -1;
        for (std::size_t r = runs_before; r < runs.size(); ++r) {
          const int io = static_cast<int>((runs[r] & 0xffffu) / kDiffWidth);
          lo = std::min(lo, io);
          hi = std::max(hi, io);
        }
        for (std::size_t r = amb_before; r < table->amb.size(); ++r) {
          const int io = static_cast<int>((table->amb[r] >> 12) & 31u);
          lo = std::min(lo, io);
          hi = std::max(hi, io);
        }
        table->row_lo[cell] = static_cast<std::uint8_t>(std::min(lo, kB - 1));
        table->row_hi[cell] = static_cast<std::uint8_t>(std::max(hi, 0));
      }
      run_begin.push_back(static_cast<std::uint32_t>(runs.size()));
      table->amb_begin.push_back(static_cast<std::uint32_t>(table->amb.size()));
    }
  std::uint32_t stride = 1;
  for (std::size_t c = 0; c < cells; ++c)
    stride = std::max(stride, run_begin[c + 1] - run_begin[c]);
  table->run_stride = static_cast<int>(stride);
  table->amb_fixed.assign(cells * kAmbFixed, 0u);
  table->amb_rest_begin.resize(cells);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::uint32_t begin = table->amb_begin[c], end = table->amb_begin[c + 1];
    const std::uint32_t fixed = std::min<std::uint32_t>(end - begin, kAmbFixed);
    for (std::uint32_t r = 0; r < fixed; ++r)
      table->amb_fixed[c * kAmbFixed + r] = table->amb[begin + r] | (std::uint32_t{1} << 31);
    table->amb_rest_begin[c] = begin + fixed;
  }
  table->runs.assign(cells * stride, static_cast<std::uint32_t>(kDiffOffset));  // len 0
  for (std::size_t c = 0; c < cells; ++c)
    std::copy(runs.begin() + run_begin[c], runs.begin() + run_begin[c + 1],
              table->runs.begin() + static_cast<std::ptrdiff_t>(c * stride));
}

namespace {

// atan2 in float, |error| < 2e-6 rad. The quadrant corrections select constants, not computed
// values, so that the compiler can if-convert and vectorise a loop of them (with the default
// -ftrapping-math it will not select between computed floats). Defined beside its one caller,
// pattern_cells(), so that it inlines into that loop.
inline float fast_atan2(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  const float r = mn / std::max(mx, 1e-30f);
  const float s = r * r;
  float a =
      r * (0.99997726f +
           s * (-0.33262347f +
                s * (0.19354346f + s * (-0.11643287f + s * (0.05265332f + s * (-0.01172120f))))));
  a = (ay > ax ? 1.57079637f : 0.0f) + (ay > ax ? -1.0f : 1.0f) * a;
  a = (x < 0.0f ? 3.14159274f : 0.0f) + (x < 0.0f ? -1.0f : 1.0f) * a;
  return (y < 0.0f ? -1.0f : 1.0f) * a;
}

}  // namespace

INSITU_HOT void xy_norms(std::size_t n, const float* __restrict x, const float* __restrict y,
                         float* __restrict rho) {
  std::size_t i = 0;
#if defined(__SSE2__)
  for (; i + 4 <= n; i += 4) {
    const __m128 a = _mm_loadu_ps(x + i), b = _mm_loadu_ps(y + i);
    _mm_storeu_ps(rho + i, _mm_sqrt_ps(_mm_add_ps(_mm_mul_ps(a, a), _mm_mul_ps(b, b))));
  }
#endif
  for (; i < n; ++i) rho[i] = std::sqrt(x[i] * x[i] + y[i] * y[i]);
}

INSITU_HOT void pattern_cells(std::size_t n, const float* __restrict ex, const float* __restrict ey,
                              const float* __restrict ez, const float* __restrict erho,
                              std::int32_t* __restrict cell, std::int32_t* __restrict jstar) {
  constexpr float kToTheta = static_cast<float>(kThetaCells / kPi);
  constexpr float kToBins = static_cast<float>(kB / (2.0 * kPi));
  for (std::size_t q = 0; q < n; ++q) {
    const float theta = fast_atan2(erho[q], ez[q]);
    float phi = fast_atan2(ey[q], ex[q]);
    phi += phi < 0.0f ? 6.28318531f : 0.0f;
    const float u = phi * kToBins;
    const int j = static_cast<int>(u);
    const float f = u - static_cast<float>(j);
    const int ct = std::clamp(static_cast<int>(theta * kToTheta), 0, kThetaCells - 1);
    const int cf = std::clamp(static_cast<int>(f * kPhiCells), 0, kPhiCells - 1);
    cell[q] = ct * kPhiCells + cf;
    jstar[q] = j & (kB - 1);
  }
}

}  // namespace insitu::detail
