#include "kernels/view_votes.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

// The hot loops are compiled twice on x86-64, for the baseline and for x86-64-v3 (AVX2, BMI2),
// and the loader picks one (GCC/Clang function multi-versioning). Without -ffast-math and in
// ISO C++ mode (no FP contraction) both compute the same IEEE operations: identical results.
// Not under ThreadSanitizer: the loader runs the clones' ifunc resolvers before TSan's runtime is
// up, and the instrumented resolver crashes the program at start (scripts/sanitize.sh thread).
#if defined(__x86_64__) && defined(__has_attribute) && !defined(__SANITIZE_THREAD__)
#if __has_attribute(target_clones)
#define INSITU_HOT __attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
#endif
#ifndef INSITU_HOT
#define INSITU_HOT
#endif

namespace insitu {

namespace {

constexpr int kB = kViewBins;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeltaPhi = 2.0 * kPi / kB;

// A position's votes are accumulated as difference rows of 96 entries per orientation row io,
// over an unwrapped azimuth x: bin j is every x with x - 16 = j (mod 32). A run of bins
// j0 .. j0 + len - 1 (j0 in [-16, 47), len <= 32, so x in [0, 95)) adds +1 at x = j0 + 16 and
// -1 at x = j0 + 16 + len; bin j's count is the sum of the prefix sums at its x's. So a pair's
// shift by its azimuth bin is a pointer offset, with no wrap-around case.
constexpr int kDiffWidth = 3 * kB;
constexpr int kDiffOffset = kB / 2;
constexpr int kDiffPerPosition = kB * kDiffWidth;

// Bricks of 4 x 4 x 4 voxels: one uint64 occluder mask each, bit (x & 3) + 4 (y & 3) + 16 (z & 3).
constexpr int kBrickShift = 2;
constexpr int kBrickMask = (1 << kBrickShift) - 1;

inline int brick_bit(int x, int y, int z) {
  return (x & kBrickMask) | ((y & kBrickMask) << 2) | ((z & kBrickMask) << 4);
}

inline bool occludes(std::uint8_t state, bool unknown_occludes) {
  return state == VoxelGrid::kOccupied || (unknown_occludes && state == VoxelGrid::kUnknown);
}

// floor() without a libm call (the build targets baseline x86-64, which has no roundsd).
inline int fast_floor(double x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<double>(i) ? 1 : 0);
}

// ---------------------------------------------------------------------------------------------
// The orientation pattern table.
//
// For a visible pair with e = tp - p (|e| = L), orientation (io, jo) votes iff
// a(io, jo) . e >= cos(fov/2) L. With e's polar angle theta_e and azimuth phi_e, this reads
//   cos(phi_j - phi_e) >= q_io(theta_e) = (cos(fov/2) - cos th_o cos th_e) / (sin th_o sin th_e),
// so the pattern depends on theta_e and on phi_e only through the bin j* = floor(phi_e / dphi)
// (a shift) and the fraction f = phi_e / dphi - j*. The table holds, per cell of
// (theta_e, f) (kThetaCells x kPhiCells), per orientation row, the run of bins certainly inside
// the cone for EVERY direction of the cell (padded by far more than the error of fast_atan2()),
// and the bins that may be either ("ambiguous"), which the kernel tests exactly with the dot
// product. "Certainly" means with a margin kCosMargin in cos(phi_j - phi_e) - q, which is
// a . e - cos(fov/2) L = L sin th_o sin th_e (cos(phi_j - phi_e) - q) > 3e-13 L away from the
// poles, far above the rounding of the exact test (~1e-15 L).
// The first and last theta cells (directions within 0.35 degrees of +-z), where that margin
// vanishes, are evaluated exactly row by row.
constexpr int kThetaCells = 512;
constexpr int kPhiCells = 8;
constexpr double kThetaPadRad = 1e-4;  // fast_atan2() errs by < 2e-6 rad (float inputs included)
constexpr double kPhiPadBins = 1e-3;   // 2e-4 rad
constexpr double kCosMargin = 1e-9;
constexpr int kAmbFixed = 4;  // most cells of a 45 degree FOV have at most 4 ambiguous bins

struct PatternTable {
  double cos_half_fov = std::numeric_limits<double>::quiet_NaN();
  // Per cell (theta cell * kPhiCells + phi cell): exactly run_stride runs at
  // runs[cell * run_stride], each offset | len << 16 with offset = io * kDiffWidth + start +
  // kDiffOffset, for the bins j* + start .. j* + start + len - 1 of row io (unused slots have
  // len 0, which adds and removes 1 at the same entry); and the ambiguous bins
  // [amb_begin[c], amb_begin[c + 1]) of `amb`, each (io * kDiffWidth + kDiffOffset + k) |
  // io << 12 | (k + 16) << 17 for bin j* + k of row io.
  int run_stride = 0;
  std::vector<std::uint32_t> runs, amb_begin, amb;
  // The same ambiguous bins split for a branch-free loop: per cell exactly kAmbFixed entries at
  // amb_fixed[cell * kAmbFixed], the first ones of the cell's list with bit 31 set, the unused
  // slots 0 (bit 31 clear: they add nothing); the cell's further ones, if any, are
  // [amb_rest_begin[c], amb_begin[c + 1]) of `amb`.
  std::vector<std::uint32_t> amb_fixed, amb_rest_begin;
  std::vector<std::uint8_t> exact;           // per cell: evaluate every row exactly (pole cells)
  std::vector<std::uint8_t> row_lo, row_hi;  // per cell: the orientation rows it can touch
};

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

// atan2 in float, |error| < 2e-6 rad. The quadrant corrections select constants, not computed
// values, so that the compiler can if-convert and vectorise a loop of them (with the default
// -ftrapping-math it will not select between computed floats).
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

// The segments from one position's candidate targets, ready to walk, as columns (SoA, so that
// set_up_segments() vectorises; 8 entries of padding past the n segments, which the vector
// walk loads). Segment c runs from o[c], direction d[c] (voxel units; o + d
// is the position); i[c] the reciprocals of d (1e300 for a zero component, walked as
// positive); v the start voxel; t_box where it enters the position's free box; state kWalk, or
// the answer when it needs no walk. Only what the walks read: the columns are written for
// every candidate and read back once (~130 bytes a segment, which spill from L1), so values
// the walks can derive (|i|, the first boundary crossings) are computed there instead.
struct Segments {
  enum : std::uint8_t { kWalk = 0, kClear = 1, kBlocked = 2 };
  std::vector<double> tx, ty, tz, length_m;  // the target, |position - tp|
  std::vector<double> ox, oy, oz, dx, dy, dz, ix, iy, iz, t_box;
  std::vector<std::int32_t> vx, vy, vz, octant, state;

  void resize(std::size_t n) {
    for (auto* v : {&tx, &ty, &tz, &length_m, &ox, &oy, &oz, &dx, &dy, &dz, &ix, &iy, &iz, &t_box})
      v->resize(n + 8);
    for (auto* v : {&vx, &vy, &vz, &octant, &state}) v->resize(n + 8);
  }
};

}  // namespace

namespace detail {

struct ViewVoterScratch {
  // The map's occluders, rebuilt by every vote().
  int dims[3] = {0, 0, 0};
  int brick_dims[3] = {0, 0, 0};
  std::vector<std::uint64_t> brick_mask;
  // Per octant of segment directions (bit a set: negative along axis a), per brick b: the
  // largest k <= 255 such that the cube of k x k x k bricks from b forward (b + [0, k) * s_a on
  // each axis, s_a the octant's signs) holds no occluder; 0 if b itself holds one. Octant o's
  // table is forward_free[o * bricks ...], followed by 4 bytes of padding (the vector walk
  // reads 4 bytes at a time).
  std::size_t bricks = 0;
  std::vector<std::uint8_t> forward_free;
  // The same per brick as one word, octant o's value in byte o (for the vector walk).
  std::vector<std::uint64_t> forward_words;
  std::vector<std::int32_t> brick_sums;  // build_brick_sums()

  // Per position: usable (1) or not, its voxel, and its coordinates in voxel units.
  std::vector<std::uint8_t> position_ok;
  std::vector<std::array<int, 3>> position_voxel;
  std::vector<std::array<double, 3>> position_vox;

  PatternTable patterns;
  std::vector<double> axes_soa;  // 3 x 1024: x of every axis, then y, then z

  // Per task.
  struct Task {
    std::vector<std::uint32_t> candidates;  // 32 x (n + 1): per jp, target indices
    std::uint32_t counts[kB] = {};          // candidates per jp
    std::vector<std::int32_t> diff;         // one position's difference rows
    std::vector<double> e;                  // 4 per visible pair: e, threshold
    std::vector<float> ex, ey, ez, erho;    // per visible pair
    std::vector<std::int32_t> cell, jstar;  // per visible pair
    Segments segments;                      // per candidate of a position
    std::vector<std::uint8_t> clear;        // per candidate of a position
  };
  std::vector<Task> tasks;
  std::vector<ViewVoteStats> row_stats;

  std::size_t brick_index(int bx, int by, int bz) const {
    return static_cast<std::size_t>(bx) +
           static_cast<std::size_t>(brick_dims[0]) *
               (static_cast<std::size_t>(by) + static_cast<std::size_t>(brick_dims[1]) * bz);
  }
};

}  // namespace detail

namespace {

using Scratch = detail::ViewVoterScratch;

// Brick masks (parallel over brick layers), then per octant of directions the forward free
// cube of every brick (see Scratch::forward_free).
void build_occluders(const VoxelGrid& map, bool unknown_occludes, Parallelism parallelism,
                     Scratch* sc) {
  for (int a = 0; a < 3; ++a) {
    sc->dims[a] = map.dims()[a];
    sc->brick_dims[a] = (sc->dims[a] + kBrickMask) >> kBrickShift;
  }
  const int nx = sc->dims[0], ny = sc->dims[1], nz = sc->dims[2];
  const int bx = sc->brick_dims[0], by = sc->brick_dims[1], bz = sc->brick_dims[2];
  const std::size_t bricks = static_cast<std::size_t>(bx) * by * bz;
  sc->brick_mask.resize(bricks);
  sc->bricks = bricks;
  sc->forward_free.resize(8 * bricks + 4);
  const std::uint8_t* states = map.states().data();

  parallel_chunks(
      static_cast<std::size_t>(bz), std::max(1, parallelism.threads), parallelism,
      [&](std::size_t, std::size_t begin, std::size_t end) {
        for (std::size_t layer = begin; layer < end; ++layer) {
          const int kz = static_cast<int>(layer);
          std::uint64_t* masks = sc->brick_mask.data() + sc->brick_index(0, 0, kz);
          std::fill(masks, masks + static_cast<std::size_t>(bx) * by, 0);
          for (int z = kz << kBrickShift; z < std::min(nz, (kz + 1) << kBrickShift); ++z)
            for (int y = 0; y < ny; ++y) {
              const std::uint8_t* row = states + map.index(0, y, z);
              std::uint64_t* brick_row = masks + static_cast<std::size_t>(y >> kBrickShift) * bx;
              for (int x = 0; x < nx; ++x)
                if (occludes(row[x], unknown_occludes))
                  brick_row[x >> kBrickShift] |= std::uint64_t{1} << brick_bit(x, y, z);
            }
        }
      });

  // k(b) = 0 for a brick with an occluder, else 1 + min of k over the 7 bricks b + delta * s
  // (delta in {0,1}^3 \ 0): the cube of side k + 1 at b is b and the 7 cubes of side k at those
  // neighbours. Bricks outside the grid count as free (no segment leaves the grid).
  parallel_chunks(
      8, std::min(8, std::max(1, parallelism.threads)), parallelism,
      [&](std::size_t, std::size_t begin, std::size_t end) {
        for (std::size_t octant = begin; octant < end; ++octant) {
          const int s[3] = {octant & 1 ? -1 : 1, octant & 2 ? -1 : 1, octant & 4 ? -1 : 1};
          std::uint8_t* k = sc->forward_free.data() + octant * bricks;
          const std::uint64_t* masks = sc->brick_mask.data();
          for (int iz = 0; iz < bz; ++iz) {
            const int z = s[2] > 0 ? bz - 1 - iz : iz;
            for (int iy = 0; iy < by; ++iy) {
              const int y = s[1] > 0 ? by - 1 - iy : iy;
              for (int ix = 0; ix < bx; ++ix) {
                const int x = s[0] > 0 ? bx - 1 - ix : ix;
                const std::size_t b = sc->brick_index(x, y, z);
                if (masks[b] != 0) {
                  k[b] = 0;
                  continue;
                }
                int best = 254;
                for (int delta = 1; delta < 8; ++delta) {
                  const int qx = x + (delta & 1 ? s[0] : 0), qy = y + (delta & 2 ? s[1] : 0),
                            qz = z + (delta & 4 ? s[2] : 0);
                  if (qx < 0 || qy < 0 || qz < 0 || qx >= bx || qy >= by || qz >= bz) continue;
                  best = std::min(best, static_cast<int>(k[sc->brick_index(qx, qy, qz)]));
                }
                k[b] = static_cast<std::uint8_t>(best + 1);
              }
            }
          }
        }
      });
  sc->forward_words.resize(bricks);
  for (std::size_t b = 0; b < bricks; ++b) {
    std::uint64_t word = 0;
    for (std::size_t octant = 0; octant < 8; ++octant)
      word |= std::uint64_t{sc->forward_free[octant * bricks + b]} << (8 * octant);
    sc->forward_words[b] = word;
  }
}

// What the walk needs of a position: its coordinates in voxel units, its voxel, and a box of
// voxels [box_lo, box_hi) around it that holds no occluder (see position_box()).
struct PositionWalk {
  double e[3];
  int ve[3];
  int box_lo[3], box_hi[3];
};

// out[i] = sqrt(in[i]) for n values >= 0. std::sqrt may set errno, which keeps the compiler
// from vectorising it; the SSE2 instruction computes the same correctly rounded root.
INSITU_HOT void square_roots(std::size_t n, const double* in, double* out) {
  std::size_t i = 0;
#if defined(__SSE2__)
  for (; i + 2 <= n; i += 2) _mm_storeu_pd(out + i, _mm_sqrt_pd(_mm_loadu_pd(in + i)));
#endif
  for (; i < n; ++i) out[i] = std::sqrt(in[i]);
}

// The branch-free part of set_up_segments(): a function of its own so that the pointers are
// __restrict parameters (GCC ignores __restrict on local pointers when vectorising).
struct SetupConstants {
  double occlusion_start_m, inv_res;
  double px, py, pz;                    // the position, world
  double ex, ey, ez;                    // the position, voxel units
  double gx, gy, gz;                    // the map's origin
  double lox, loy, loz, hix, hiy, hiz;  // the position's free box, voxel units
  int nx, ny, nz;
};

INSITU_HOT void set_up_segments_main(
    std::size_t count, const SetupConstants& k_, const double* __restrict tx,
    const double* __restrict ty, const double* __restrict tz, const double* __restrict L,
    double* __restrict ox, double* __restrict oy, double* __restrict oz, double* __restrict dx,
    double* __restrict dy, double* __restrict dz, double* __restrict ix, double* __restrict iy,
    double* __restrict iz, double* __restrict tb, std::int32_t* __restrict vx,
    std::int32_t* __restrict vy, std::int32_t* __restrict vz, std::int32_t* __restrict oct,
    std::int32_t* __restrict state) {
  constexpr double kHuge = 1e300;
  const double occlusion_start_m = k_.occlusion_start_m, inv_res = k_.inv_res;
  const double px = k_.px, py = k_.py, pz = k_.pz, ex = k_.ex, ey = k_.ey, ez = k_.ez;
  const double gx = k_.gx, gy = k_.gy, gz = k_.gz;
  const double lox = k_.lox, loy = k_.loy, loz = k_.loz, hix = k_.hix, hiy = k_.hiy, hiz = k_.hiz;
  const int nx = k_.nx, ny = k_.ny, nz = k_.nz;
  for (std::size_t c = 0; c < count; ++c) {
    const double k = occlusion_start_m / L[c];  // L >= min_range_m > occlusion_start_m >= 0
    const double o_x = (tx[c] + k * (px - tx[c]) - gx) * inv_res;
    const double o_y = (ty[c] + k * (py - ty[c]) - gy) * inv_res;
    const double o_z = (tz[c] + k * (pz - tz[c]) - gz) * inv_res;
    const double d_x = ex - o_x, d_y = ey - o_y, d_z = ez - o_z;
    ox[c] = o_x;
    oy[c] = o_y;
    oz[c] = o_z;
    dx[c] = d_x;
    dy[c] = d_y;
    dz[c] = d_z;
    const int v_x = fast_floor(o_x), v_y = fast_floor(o_y), v_z = fast_floor(o_z);
    vx[c] = v_x;
    vy[c] = v_y;
    vz[c] = v_z;
    // One division for the three reciprocals (each within a few ulp: only DDA ties can differ).
    const double dxy = d_x * d_y;
    const double dxyz = dxy * d_z;
    const double r = 1.0 / dxyz;
    const double i_x = d_y * d_z * r, i_y = d_x * d_z * r, i_z = dxy * r;
    ix[c] = i_x;
    iy[c] = i_y;
    iz[c] = i_z;
    oct[c] = (d_x >= 0.0 ? 0 : 1) | (d_y >= 0.0 ? 0 : 2) | (d_z >= 0.0 ? 0 : 4);
    // The box holds the position, so from where the segment enters it the rest lies in it.
    const double tbx = ((d_x >= 0.0 ? lox : hix) - o_x) * i_x;
    const double tby = ((d_y >= 0.0 ? loy : hiy) - o_y) * i_y;
    const double tbz = ((d_z >= 0.0 ? loz : hiz) - o_z) * i_z;
    const double t_box = std::max(tbx, std::max(tby, tbz));
    tb[c] = t_box;
    // Every comparison evaluated unconditionally (a conditional FP compare blocks vectorising).
    const int inside = (v_x >= 0) & (v_y >= 0) & (v_z >= 0) & (v_x < nx) & (v_y < ny) & (v_z < nz);
    const int finite = (std::abs(dxyz) > 0.0) & (std::abs(dxyz) < kHuge);
    const int clear = t_box <= 0.0;
    // kWalk, kClear, or 3: fix up below (arithmetic, not ?:, which would make the compare
    // conditional again).
    state[c] = 3 + (inside & finite) * (clear - 3);
  }
}

// The segments from the `count` candidate targets to one position (p_W, pw) into g. The main
// loop is branch-free and vectorises; the rare segments it cannot handle (p0 outside the map,
// a zero direction component) are redone by the scalar fix-up after it.
INSITU_HOT void set_up_segments(const Scratch& sc, bool unknown_occludes, std::size_t count,
                                const std::uint32_t* cand, const float* position_W,
                                const double p_W[3], const Eigen::Vector3d& origin_W,
                                double inv_res, double occlusion_start_m, const PositionWalk& pw,
                                Segments& g) {
  constexpr double kHuge = 1e300;
  double* __restrict tx = g.tx.data();
  double* __restrict ty = g.ty.data();
  double* __restrict tz = g.tz.data();
  double* __restrict L = g.length_m.data();  // |position - tp|^2 first
  for (std::size_t c = 0; c < count; ++c) {
    const std::uint32_t i = cand[c];
    tx[c] = position_W[3 * i];
    ty[c] = position_W[3 * i + 1];
    tz[c] = position_W[3 * i + 2];
  }
  const double px = p_W[0], py = p_W[1], pz = p_W[2];
  for (std::size_t c = 0; c < count; ++c) {
    const double wx = px - tx[c], wy = py - ty[c], wz = pz - tz[c];
    L[c] = wx * wx + wy * wy + wz * wz;
  }
  square_roots(count, L, L);

  double* ox = g.ox.data();
  double* oy = g.oy.data();
  double* oz = g.oz.data();
  double* dx = g.dx.data();
  double* dy = g.dy.data();
  double* dz = g.dz.data();
  double* ix = g.ix.data();
  double* iy = g.iy.data();
  double* iz = g.iz.data();
  double* tb = g.t_box.data();
  std::int32_t* vx = g.vx.data();
  std::int32_t* vy = g.vy.data();
  std::int32_t* vz = g.vz.data();
  std::int32_t* oct = g.octant.data();
  std::int32_t* state = g.state.data();
  const int nx = sc.dims[0], ny = sc.dims[1], nz = sc.dims[2];
  const SetupConstants k{occlusion_start_m,
                         inv_res,
                         px,
                         py,
                         pz,
                         pw.e[0],
                         pw.e[1],
                         pw.e[2],
                         origin_W[0],
                         origin_W[1],
                         origin_W[2],
                         static_cast<double>(pw.box_lo[0]),
                         static_cast<double>(pw.box_lo[1]),
                         static_cast<double>(pw.box_lo[2]),
                         static_cast<double>(pw.box_hi[0]),
                         static_cast<double>(pw.box_hi[1]),
                         static_cast<double>(pw.box_hi[2]),
                         nx,
                         ny,
                         nz};
  set_up_segments_main(count, k, tx, ty, tz, L, ox, oy, oz, dx, dy, dz, ix, iy, iz, tb, vx, vy, vz,
                       oct, state);
  for (std::size_t c = 0; c < count; ++c) {
    if (state[c] != 3) continue;
    double o[3] = {ox[c], oy[c], oz[c]}, d[3] = {dx[c], dy[c], dz[c]};
    int v[3] = {vx[c], vy[c], vz[c]};
    if (!(v[0] >= 0 && v[1] >= 0 && v[2] >= 0 && v[0] < nx && v[1] < ny && v[2] < nz)) {
      // p0 outside the map: blocked by the unknown outside, or clipped to where it enters.
      if (unknown_occludes) {
        state[c] = Segments::kBlocked;
        continue;
      }
      double t_in = 0.0;
      for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) continue;
        const double t1 = (0.0 - o[a]) / d[a], t2 = (sc.dims[a] - o[a]) / d[a];
        t_in = std::max(t_in, std::min(t1, t2));
      }
      for (int a = 0; a < 3; ++a) {
        o[a] += t_in * d[a];
        d[a] = pw.e[a] - o[a];
        v[a] = std::clamp(fast_floor(o[a]), 0, sc.dims[a] - 1);
      }
    }
    double inv[3];
    for (int a = 0; a < 3; ++a) inv[a] = d[a] != 0.0 ? 1.0 / d[a] : kHuge;
    double t_box = -kHuge;
    for (int a = 0; a < 3; ++a)
      t_box = std::max(t_box, ((d[a] >= 0.0 ? pw.box_lo[a] : pw.box_hi[a]) - o[a]) * inv[a]);
    ox[c] = o[0], oy[c] = o[1], oz[c] = o[2];
    dx[c] = d[0], dy[c] = d[1], dz[c] = d[2];
    vx[c] = v[0], vy[c] = v[1], vz[c] = v[2];
    ix[c] = inv[0], iy[c] = inv[1], iz[c] = inv[2];
    oct[c] = (d[0] >= 0.0 ? 0 : 1) | (d[1] >= 0.0 ? 0 : 2) | (d[2] >= 0.0 ? 0 : 4);
    tb[c] = t_box;
    state[c] = t_box <= 0.0 ? Segments::kClear : Segments::kWalk;
  }
}

// Whether segment c of g (state kWalk) meets no occluder. Walks its voxels one boundary crossing
// at a time (Amanatides-Woo) inside bricks that hold an occluder; from a brick without one it
// jumps to where the segment leaves the brick's forward free cube (certainly free voxels); it
// stops where the segment enters the position's free box, which holds the rest of it.
// The brick index and the voxel's bit in the brick mask are stepped along with the voxel, and
// the crossing parameters stay valid from brick to brick until a jump.
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline bool
segment_clear(const Scratch& sc, const Segments& g, std::size_t c) {
  const double ox = g.ox[c], oy = g.oy[c], oz = g.oz[c];
  const double dx = g.dx[c], dy = g.dy[c], dz = g.dz[c];
  const double ix = g.ix[c], iy = g.iy[c], iz = g.iz[c];
  const double ax = std::abs(ix), ay = std::abs(iy), az = std::abs(iz);
  const double t_box = g.t_box[c];
  const int nx = sc.dims[0], ny = sc.dims[1], nz = sc.dims[2];
  const int octant = g.octant[c];
  const bool px = (octant & 1) == 0, py = (octant & 2) == 0, pz = (octant & 4) == 0;
  const int sx = px ? 1 : -1, sy = py ? 1 : -1, sz = pz ? 1 : -1;
  const std::ptrdiff_t bsy = sc.brick_dims[0];
  const std::ptrdiff_t bsz = bsy * sc.brick_dims[1];
  const std::uint8_t* forward = sc.forward_free.data() + static_cast<std::size_t>(octant) * sc.bricks;
  const std::uint64_t* masks = sc.brick_mask.data();
  int vx = g.vx[c], vy = g.vy[c], vz = g.vz[c];
  double tx = 0.0, ty = 0.0, tz = 0.0;
  bool crossings = false;  // tx, ty, tz hold the next crossings of the current voxel
  for (;;) {
    const int bx = vx >> kBrickShift, by = vy >> kBrickShift, bz = vz >> kBrickShift;
    std::ptrdiff_t bi = bx + bsy * by + bsz * bz;
    const int k = forward[bi];
    if (k == 0) {
      if (!crossings) {
        tx = (vx + (px ? 1 : 0) - ox) * ix;
        ty = (vy + (py ? 1 : 0) - oy) * iy;
        tz = (vz + (pz ? 1 : 0) - oz) * iz;
        crossings = true;
      }
      // Voxel by voxel, brick after brick while the bricks hold occluders.
      int lx = vx & kBrickMask, ly = vy & kBrickMask, lz = vz & kBrickMask;
      std::uint64_t mask = masks[bi];
      for (;;) {
        if ((mask >> (lx | (ly << 2) | (lz << 4))) & 1u) return false;
        if (tx <= ty && tx <= tz) {
          if (tx >= t_box) return true;
          vx += sx;
          tx += ax;
          lx += sx;
          if (static_cast<unsigned>(lx) > kBrickMask) {
            // Out of the grid only at a rounding tie on its face (t_box <= 1 stops first).
            if (static_cast<unsigned>(vx) >= static_cast<unsigned>(nx)) return true;
            lx &= kBrickMask;
            bi += sx;
            if (forward[bi] != 0) break;
            mask = masks[bi];
          }
        } else if (ty <= tz) {
          if (ty >= t_box) return true;
          vy += sy;
          ty += ay;
          ly += sy;
          if (static_cast<unsigned>(ly) > kBrickMask) {
            // Out of the grid only at a rounding tie on its face (t_box <= 1 stops first).
            if (static_cast<unsigned>(vy) >= static_cast<unsigned>(ny)) return true;
            ly &= kBrickMask;
            bi += sy * bsy;
            if (forward[bi] != 0) break;
            mask = masks[bi];
          }
        } else {
          if (tz >= t_box) return true;
          vz += sz;
          tz += az;
          lz += sz;
          if (static_cast<unsigned>(lz) > kBrickMask) {
            // Out of the grid only at a rounding tie on its face (t_box <= 1 stops first).
            if (static_cast<unsigned>(vz) >= static_cast<unsigned>(nz)) return true;
            lz &= kBrickMask;
            bi += sz * bsz;
            if (forward[bi] != 0) break;
            mask = masks[bi];
          }
        }
      }
      continue;  // into a brick without occluders
    }
    // The cube of k bricks from b forward; its exit planes (voxel units) on each axis.
    const int cube = k << kBrickShift;
    const int ex = px ? (bx << kBrickShift) + cube : ((bx + 1) << kBrickShift) - cube;
    const int ey = py ? (by << kBrickShift) + cube : ((by + 1) << kBrickShift) - cube;
    const int ez = pz ? (bz << kBrickShift) + cube : ((bz + 1) << kBrickShift) - cube;
    const double jx = (ex - ox) * ix, jy = (ey - oy) * iy, jz = (ez - oz) * iz;
    const double t = std::min(jx, std::min(jy, jz));
    if (t >= t_box) return true;
    // The voxel where the segment leaves the cube; the other coordinates clamped into the
    // cube's extent and kept monotone along the segment, whatever the rounding.
    auto enter = [](int v, bool exits, bool positive, int exit_plane, int cube_size,
                    double coordinate) {
      if (exits) return positive ? exit_plane : exit_plane - 1;
      const int lo = positive ? exit_plane - cube_size : exit_plane;
      const int f = std::clamp(fast_floor(coordinate), lo, lo + cube_size - 1);
      return positive ? std::max(v, f) : std::min(v, f);
    };
    const bool xt = jx == t, yt = !xt && jy == t, zt = !xt && !yt;
    vx = enter(vx, xt, px, ex, cube, ox + t * dx);
    vy = enter(vy, yt, py, ey, cube, oy + t * dy);
    vz = enter(vz, zt, pz, ez, cube, oz + t * dz);
    crossings = false;
    if (vx < 0 || vy < 0 || vz < 0 || vx >= nx || vy >= ny || vz >= nz) return true;  // a tie
  }
}

#if defined(__x86_64__) && defined(__GNUC__)
#define INSITU_VECTOR_WALK 1
// GCC 12's AVX-512 intrinsics start from _mm512_undefined_*(), which -Wmaybe-uninitialized
// reports as uninitialised.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define INSITU_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq,avx512bw")))
#define INSITU_AVX512_INLINE \
  __attribute__((target("avx512f,avx512vl,avx512dq,avx512bw"), always_inline)) inline

// The state of eight segments being walked by walk_segments_avx512(), one per lane.
struct WalkLanes {
  using Mask = __mmask8;
  __m512d ox, oy, oz, dx, dy, dz, ix, iy, iz, tb;  // as in Segments
  __m512d tx, ty, tz;                              // the next crossings, where `crossings`
  __m256i vx, vy, vz, oct, idx;                    // the voxel, octant, segment index
  Mask active = 0, crossings = 0;
};

INSITU_AVX512_INLINE __m512d take_lanes(__m512d old, __mmask8 lanes, const double* a) {
  return _mm512_mask_expand_pd(old, lanes, _mm512_loadu_pd(a));
}

INSITU_AVX512_INLINE __m256i take_lanes(__m256i old, __mmask8 lanes, const std::int32_t* a) {
  return _mm256_mask_expand_epi32(old, lanes,
                                  _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a)));
}

// The next segments of g into the free lanes, in lane order (those that need no walk, kClear
// and kBlocked, already answered, leave their lanes free).
INSITU_AVX512_INLINE void refill_lanes(WalkLanes& w, __mmask8 free_lanes, const Segments& g,
                                       std::size_t count, std::size_t& pos) {
  if (pos >= count) return;
  const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const std::size_t p = pos;
  w.idx = _mm256_mask_expand_epi32(w.idx, free_lanes,
                                   _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(p)), iota));
  const __mmask8 got =
      free_lanes & _mm256_cmplt_epi32_mask(w.idx, _mm256_set1_epi32(static_cast<int>(count)));
  const __m256i state = take_lanes(_mm256_setzero_si256(), free_lanes, g.state.data() + p);
  w.ox = take_lanes(w.ox, free_lanes, g.ox.data() + p);
  w.oy = take_lanes(w.oy, free_lanes, g.oy.data() + p);
  w.oz = take_lanes(w.oz, free_lanes, g.oz.data() + p);
  w.dx = take_lanes(w.dx, free_lanes, g.dx.data() + p);
  w.dy = take_lanes(w.dy, free_lanes, g.dy.data() + p);
  w.dz = take_lanes(w.dz, free_lanes, g.dz.data() + p);
  w.ix = take_lanes(w.ix, free_lanes, g.ix.data() + p);
  w.iy = take_lanes(w.iy, free_lanes, g.iy.data() + p);
  w.iz = take_lanes(w.iz, free_lanes, g.iz.data() + p);
  w.tb = take_lanes(w.tb, free_lanes, g.t_box.data() + p);
  w.vx = take_lanes(w.vx, free_lanes, g.vx.data() + p);
  w.vy = take_lanes(w.vy, free_lanes, g.vy.data() + p);
  w.vz = take_lanes(w.vz, free_lanes, g.vz.data() + p);
  w.oct = take_lanes(w.oct, free_lanes, g.octant.data() + p);
  pos += static_cast<std::size_t>(__builtin_popcount(free_lanes));
  w.active = static_cast<__mmask8>(
      w.active | (got & _mm256_cmpeq_epi32_mask(state, _mm256_set1_epi32(Segments::kWalk))));
  // The crossings of a new segment are computed at its first voxel step, as segment_clear()
  // computes them.
  w.crossings = static_cast<__mmask8>(w.crossings & ~free_lanes);
}

// The first voxel boundary crossing on one axis: (v + (positive ? 1 : 0) - o) * inv.
INSITU_AVX512_INLINE __m512d first_crossing(__mmask8 positive, __m256i v, __m512d o, __m512d inv) {
  const __m256i next = _mm256_mask_add_epi32(v, positive, v, _mm256_set1_epi32(1));
  return _mm512_mul_pd(_mm512_sub_pd(_mm512_cvtepi32_pd(next), o), inv);
}

// The cube's exit plane on one axis: positive b * 4 + cube, negative (b + 1) * 4 - cube.
INSITU_AVX512_INLINE __m256i exit_plane(__mmask8 positive, __m256i b, __m256i cube) {
  const __m256i lo = _mm256_slli_epi32(b, kBrickShift);
  return _mm256_mask_blend_epi32(
      positive,
      _mm256_sub_epi32(_mm256_add_epi32(lo, _mm256_set1_epi32(1 << kBrickShift)), cube),
      _mm256_add_epi32(lo, cube));
}

// segment_clear()'s enter(): the voxel coordinate on one axis where the segment leaves the cube.
INSITU_AVX512_INLINE __m256i enter_cube(__m256i v, __mmask8 exits, __mmask8 positive, __m256i e,
                                        __m256i cube, __m512d t, __m512d o, __m512d d) {
  const __m256i one = _mm256_set1_epi32(1);
  const __m256i at_exit = _mm256_mask_blend_epi32(positive, _mm256_sub_epi32(e, one), e);
  const __m256i lo = _mm256_mask_blend_epi32(positive, e, _mm256_sub_epi32(e, cube));
  const __m256i hi = _mm256_sub_epi32(_mm256_add_epi32(lo, cube), one);
  const __m512d coordinate = _mm512_add_pd(o, _mm512_mul_pd(t, d));
  __m256i f = _mm512_cvttpd_epi32(coordinate);  // fast_floor()
  f = _mm256_mask_sub_epi32(f, _mm512_cmp_pd_mask(coordinate, _mm512_cvtepi32_pd(f), _CMP_LT_OQ),
                            f, one);
  f = _mm256_min_epi32(_mm256_max_epi32(f, lo), hi);
  const __m256i inside =
      _mm256_mask_blend_epi32(positive, _mm256_min_epi32(v, f), _mm256_max_epi32(v, f));
  return _mm256_mask_blend_epi32(exits, inside, at_exit);
}

// Constants of walk_step().
struct WalkConstants {
  __m256i nx, ny, nz, bsy, bsz;
  const long long* forward;
  const long long* masks;
};

// One iteration of walk_segments_avx512() on the lanes of w: each active lane takes one action.
INSITU_AVX512_INLINE void walk_step(WalkLanes& w, const WalkConstants& c, const Segments& g,
                                    std::size_t count, std::size_t& pos, std::uint8_t* clear) {
  using Mask = __mmask8;
  const __m256i one = _mm256_set1_epi32(1), brick_low = _mm256_set1_epi32(kBrickMask);
  const __m256i minus_one = _mm256_set1_epi32(-1), zero = _mm256_setzero_si256();
  const __m256i nx = c.nx, ny = c.ny, nz = c.nz, bsy = c.bsy, bsz = c.bsz;
  const long long* forward = c.forward;
  const long long* masks = c.masks;
  {
    const Mask active = w.active;
    const Mask px = _mm256_testn_epi32_mask(w.oct, one);
    const Mask py = _mm256_testn_epi32_mask(w.oct, _mm256_set1_epi32(2));
    const Mask pz = _mm256_testn_epi32_mask(w.oct, _mm256_set1_epi32(4));
    const __m256i bx = _mm256_srai_epi32(w.vx, kBrickShift),
                  by = _mm256_srai_epi32(w.vy, kBrickShift),
                  bz = _mm256_srai_epi32(w.vz, kBrickShift);
    const __m256i bi = _mm256_add_epi32(
        bx, _mm256_add_epi32(_mm256_mullo_epi32(bsy, by), _mm256_mullo_epi32(bsz, bz)));
    // The brick's forward cube for the lane's octant and its occluder mask, gathered together.
    const __m512i words = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), active, bi, forward, 8);
    const __m512i brick = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), active, bi, masks, 8);
    const __m256i k = _mm256_and_si256(
        _mm512_cvtepi64_epi32(
            _mm512_srlv_epi64(words, _mm512_cvtepi32_epi64(_mm256_slli_epi32(w.oct, 3)))),
        _mm256_set1_epi32(0xff));
    const Mask step = active & _mm256_cmpeq_epi32_mask(k, zero);
    const Mask jump = active & static_cast<Mask>(~step);
    Mask done = 0, result = 0;

    if (step != 0) {  // voxel steps, in bricks with an occluder
      const __m256i bit = _mm256_or_si256(
          _mm256_and_si256(w.vx, brick_low),
          _mm256_or_si256(_mm256_slli_epi32(_mm256_and_si256(w.vy, brick_low), 2),
                          _mm256_slli_epi32(_mm256_and_si256(w.vz, brick_low), 4)));
      const Mask occupied = _mm512_test_epi64_mask(
          _mm512_srlv_epi64(brick, _mm512_cvtepi32_epi64(bit)), _mm512_set1_epi64(1));
      done |= step & occupied;
      const Mask s = step & static_cast<Mask>(~occupied);
      const Mask stale = s & static_cast<Mask>(~w.crossings);
      if (stale != 0) {
        w.tx = _mm512_mask_mov_pd(w.tx, stale, first_crossing(px, w.vx, w.ox, w.ix));
        w.ty = _mm512_mask_mov_pd(w.ty, stale, first_crossing(py, w.vy, w.oy, w.iy));
        w.tz = _mm512_mask_mov_pd(w.tz, stale, first_crossing(pz, w.vz, w.oz, w.iz));
        w.crossings |= stale;
      }
      const Mask xs = s & _mm512_cmp_pd_mask(w.tx, w.ty, _CMP_LE_OQ) &
                      _mm512_cmp_pd_mask(w.tx, w.tz, _CMP_LE_OQ);
      const Mask ys = s & static_cast<Mask>(~xs) & _mm512_cmp_pd_mask(w.ty, w.tz, _CMP_LE_OQ);
      const Mask zs = s & static_cast<Mask>(~xs & ~ys);
      const __m512d t = _mm512_mask_mov_pd(_mm512_mask_mov_pd(w.tz, ys, w.ty), xs, w.tx);
      const Mask in_box = s & _mm512_cmp_pd_mask(t, w.tb, _CMP_GE_OQ);
      done |= in_box;
      result |= in_box;
      const Mask mx = xs & static_cast<Mask>(~in_box), my = ys & static_cast<Mask>(~in_box),
                 mz = zs & static_cast<Mask>(~in_box);
      w.vx = _mm256_mask_add_epi32(w.vx, mx, w.vx, _mm256_mask_blend_epi32(px, minus_one, one));
      w.vy = _mm256_mask_add_epi32(w.vy, my, w.vy, _mm256_mask_blend_epi32(py, minus_one, one));
      w.vz = _mm256_mask_add_epi32(w.vz, mz, w.vz, _mm256_mask_blend_epi32(pz, minus_one, one));
      w.tx = _mm512_mask_add_pd(w.tx, mx, w.tx, _mm512_abs_pd(w.ix));
      w.ty = _mm512_mask_add_pd(w.ty, my, w.ty, _mm512_abs_pd(w.iy));
      w.tz = _mm512_mask_add_pd(w.tz, mz, w.tz, _mm512_abs_pd(w.iz));
    }

    if (jump != 0) {  // cube jumps, from bricks without an occluder
      const __m256i cube = _mm256_slli_epi32(k, kBrickShift);
      const __m256i ex = exit_plane(px, bx, cube), ey = exit_plane(py, by, cube),
                    ez = exit_plane(pz, bz, cube);
      const __m512d jx = _mm512_mul_pd(_mm512_sub_pd(_mm512_cvtepi32_pd(ex), w.ox), w.ix);
      const __m512d jy = _mm512_mul_pd(_mm512_sub_pd(_mm512_cvtepi32_pd(ey), w.oy), w.iy);
      const __m512d jz = _mm512_mul_pd(_mm512_sub_pd(_mm512_cvtepi32_pd(ez), w.oz), w.iz);
      // std::min(jx, std::min(jy, jz)), whose std::min(a, b) is (b < a) ? b : a, and
      // _mm512_min_pd(a, b) is (a < b) ? a : b.
      const __m512d t = _mm512_min_pd(_mm512_min_pd(jz, jy), jx);
      const Mask in_box = jump & _mm512_cmp_pd_mask(t, w.tb, _CMP_GE_OQ);
      done |= in_box;
      result |= in_box;
      const Mask j = jump & static_cast<Mask>(~in_box);
      const Mask xt = _mm512_cmp_pd_mask(jx, t, _CMP_EQ_OQ);
      const Mask yt = static_cast<Mask>(~xt) & _mm512_cmp_pd_mask(jy, t, _CMP_EQ_OQ);
      const Mask zt = static_cast<Mask>(~xt & ~yt);
      w.vx = _mm256_mask_mov_epi32(w.vx, j, enter_cube(w.vx, xt, px, ex, cube, t, w.ox, w.dx));
      w.vy = _mm256_mask_mov_epi32(w.vy, j, enter_cube(w.vy, yt, py, ey, cube, t, w.oy, w.dy));
      w.vz = _mm256_mask_mov_epi32(w.vz, j, enter_cube(w.vz, zt, pz, ez, cube, t, w.oz, w.dz));
      w.crossings &= static_cast<Mask>(~j);
    }

    // Out of the grid: only at a rounding tie on its face, where segment_clear() answers clear
    // too (it checks on leaving a brick; inside the last, partial brick no occluder bit is set).
    const Mask moved = active & static_cast<Mask>(~done);
    const Mask outside = moved & (_mm256_cmpge_epu32_mask(w.vx, nx) |
                                  _mm256_cmpge_epu32_mask(w.vy, ny) |
                                  _mm256_cmpge_epu32_mask(w.vz, nz));
    done |= outside;
    result |= outside;
    if (done != 0) {
      // Branch-free: every lane stores, those not done to the spare entry clear[count].
      alignas(32) std::int32_t lane_idx[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(lane_idx),
                         _mm256_mask_blend_epi32(done, _mm256_set1_epi32(static_cast<int>(count)),
                                                 w.idx));
      for (int l = 0; l < 8; ++l)
        clear[lane_idx[l]] = static_cast<std::uint8_t>((result >> l) & 1u);
      w.active = active & static_cast<Mask>(~done);
    }
    // Lanes are refilled four or more at a time (one pass of loads for several segments).
    const Mask free_lanes = static_cast<Mask>(~w.active);
    if (__builtin_popcount(free_lanes) >= 4) refill_lanes(w, free_lanes, g, count, pos);
  }
}

// walk_segments() for AVX-512 CPUs: the walk of segment_clear(), sixteen segments at a time in
// the lanes of two sets of vector registers (two independent chains, so that one's gathers
// overlap the other's arithmetic). Every iteration, each lane takes one action of the scalar
// walk (a voxel step in a brick with an occluder, or a cube jump from one without), with the
// scalar walk's expressions in the same order (no FMA; std::min's operand order), so each
// decision is segment_clear()'s; a lane whose segment is decided takes the next one.
// The arrays of g must hold count + 8 entries (the loads read 8 from the last position), and
// clear count + 1 (clear[count] is scratch).
INSITU_AVX512 void walk_segments_avx512(const Scratch& sc, const Segments& g, std::size_t count,
                                        std::uint8_t* clear) {
  const WalkConstants c{_mm256_set1_epi32(sc.dims[0]),
                        _mm256_set1_epi32(sc.dims[1]),
                        _mm256_set1_epi32(sc.dims[2]),
                        _mm256_set1_epi32(sc.brick_dims[0]),
                        _mm256_set1_epi32(sc.brick_dims[0] * sc.brick_dims[1]),
                        reinterpret_cast<const long long*>(sc.forward_words.data()),
                        reinterpret_cast<const long long*>(sc.brick_mask.data())};
  // The segments that need no walk are answered here; the lanes skip them.
  for (std::size_t k = 0; k < count; ++k)
    clear[k] = g.state[k] == Segments::kClear ? 1 : 0;
  WalkLanes w[2];
  std::size_t pos = 0;  // the next segment to take
  for (WalkLanes& l : w) {
    l.ox = l.oy = l.oz = l.dx = l.dy = l.dz = l.ix = l.iy = l.iz = l.tb = _mm512_setzero_pd();
    l.tx = l.ty = l.tz = _mm512_setzero_pd();
    l.vx = l.vy = l.vz = l.oct = l.idx = _mm256_setzero_si256();
    refill_lanes(l, 0xff, g, count, pos);
  }
  while ((w[0].active | w[1].active) != 0 || pos < count) {
    walk_step(w[0], c, g, count, pos, clear);
    walk_step(w[1], c, g, count, pos, clear);
  }
}
#pragma GCC diagnostic pop
#endif

// clear[c] = whether segment c of the `count` in g is clear (kClear, or kWalk and
// segment_clear()). One call per position: the walk inlined into the position loop measured
// ~10% slower (register pressure).
INSITU_HOT void walk_segments(const Scratch& sc, const Segments& g, std::size_t count,
                              std::uint8_t* clear) {
  for (std::size_t c = 0; c < count; ++c) {
    const int state = g.state[c];
    clear[c] = state == Segments::kClear || (state == Segments::kWalk && segment_clear(sc, g, c));
  }
}

// Summed-area table of the bricks holding an occluder, (bx+1) x (by+1) x (bz+1).
void build_brick_sums(Scratch* sc) {
  const int bx = sc->brick_dims[0], by = sc->brick_dims[1], bz = sc->brick_dims[2];
  const std::size_t wx = static_cast<std::size_t>(bx) + 1, wy = static_cast<std::size_t>(by) + 1;
  sc->brick_sums.assign(wx * wy * (static_cast<std::size_t>(bz) + 1), 0);
  std::int32_t* S = sc->brick_sums.data();
  auto at = [&](int x, int y, int z) -> std::int32_t& {
    return S[static_cast<std::size_t>(x) + wx * (static_cast<std::size_t>(y) + wy * z)];
  };
  for (int z = 1; z <= bz; ++z)
    for (int y = 1; y <= by; ++y)
      for (int x = 1; x <= bx; ++x) {
        const std::int32_t here = sc->brick_mask[sc->brick_index(x - 1, y - 1, z - 1)] != 0 ? 1 : 0;
        at(x, y, z) = here + at(x - 1, y, z) + at(x, y - 1, z) + at(x, y, z - 1) -
                      at(x - 1, y - 1, z) - at(x - 1, y, z - 1) - at(x, y - 1, z - 1) +
                      at(x - 1, y - 1, z - 1);
      }
}

// A box around position voxel v holding no occluder: v's brick grown one brick layer at a time,
// first on the faces towards the object (toward[a] = +-1 per axis), then on every face in turn,
// while the box stays free of bricks with an occluder, within the grid; just the voxel v if its
// brick holds one. Voxel units, [lo, hi).
void position_box(const Scratch& sc, const int v[3], const int toward[3], int lo[3], int hi[3]) {
  const int bdim[3] = {sc.brick_dims[0], sc.brick_dims[1], sc.brick_dims[2]};
  const std::size_t wx = static_cast<std::size_t>(bdim[0]) + 1,
                    wy = static_cast<std::size_t>(bdim[1]) + 1;
  const std::int32_t* S = sc.brick_sums.data();
  auto sum = [&](const int a[3], const int b[3]) {  // bricks [a, b)
    auto at = [&](int x, int y, int z) {
      return S[static_cast<std::size_t>(x) + wx * (static_cast<std::size_t>(y) + wy * z)];
    };
    return at(b[0], b[1], b[2]) - at(a[0], b[1], b[2]) - at(b[0], a[1], b[2]) -
           at(b[0], b[1], a[2]) + at(a[0], a[1], b[2]) + at(a[0], b[1], a[2]) +
           at(b[0], a[1], a[2]) - at(a[0], a[1], a[2]);
  };
  int a[3], b[3];
  for (int k = 0; k < 3; ++k) {
    a[k] = v[k] >> kBrickShift;
    b[k] = a[k] + 1;
  }
  if (sum(a, b) != 0) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = v[k];
      hi[k] = v[k] + 1;
    }
    return;
  }
  // First towards the object (where the segments come from), then every way.
  for (int phase = 0; phase < 2; ++phase) {
    bool grown = true;
    while (grown) {
      grown = false;
      for (int face = 0; face < 6; ++face) {
        const int k = face >> 1;
        if (phase == 0 && ((face & 1) ? toward[k] < 0 : toward[k] > 0)) continue;
        int a2[3] = {a[0], a[1], a[2]}, b2[3] = {b[0], b[1], b[2]};
        if (face & 1) {
          if (b[k] >= bdim[k]) continue;
          a2[k] = b[k];
          b2[k] = b[k] + 1;
        } else {
          if (a[k] <= 0) continue;
          a2[k] = a[k] - 1;
          b2[k] = a[k];
        }
        if (sum(a2, b2) != 0) continue;
        if (face & 1)
          ++b[k];
        else
          --a[k];
        grown = true;
      }
    }
  }
  for (int k = 0; k < 3; ++k) {
    lo[k] = a[k] << kBrickShift;
    hi[k] = b[k] << kBrickShift;
  }
}

// The exact votes of one pair, row by row (the pole cells of the pattern table): along a row
// a . e falls with the azimuth distance to e, so the passing bins are one run around the bin
// jstar holding e's azimuth; the rows that pass at all are found by testing each one's jstar.
void add_votes_exact(const double* ax, const double* ay, const double* az, const double e[3],
                     double threshold, std::int32_t* diff) {
  int jstar = 0;
  if (e[0] != 0.0 || e[1] != 0.0) {
    double phi = std::atan2(e[1], e[0]);
    if (phi < 0.0) phi += 2.0 * kPi;
    jstar = std::min(kB - 1, static_cast<int>(phi / kDeltaPhi));
  }
  for (int io = 0; io < kB; ++io) {
    const int base = io * kB;
    auto passes = [&](int jo) {
      const int k = base + (jo & (kB - 1));
      return ax[k] * e[0] + ay[k] * e[1] + az[k] * e[2] >= threshold;
    };
    if (!passes(jstar)) continue;
    int right = 1;
    while (right < kB && passes(jstar + right)) ++right;
    int left = 0;
    while (right + left < kB && passes(jstar - left - 1)) ++left;
    std::int32_t* row = diff + io * kDiffWidth + kDiffOffset;
    const int j0 = right + left == kB ? 0 : (jstar - left + kB) & (kB - 1);
    row[j0] += 1;
    row[j0 + right + left] -= 1;
  }
}

// A row of positions (fixed sphere and ip) lies on a horizontal circle: centre, radius rho.
struct RowCircle {
  double cx, cy, cz, rho;
};

// Phase 1 of a row: for each of the n targets, the positions of the row (px, py, pz, usable
// where ok) inside its cap (cos_b = cos(breakdown angle) >= 0) and range: for each position jp
// the indices of those targets go to candidates[jp * stride ...], counts[jp] of them
// (stride >= n + 1).
INSITU_HOT void collect_candidates(std::size_t n, const float* position_W, const float* normal_W,
                                   const double* px, const double* py, const double* pz,
                                   const std::uint8_t* ok, const RowCircle& row, double cb,
                                   double min_m, double max_m, std::size_t stride,
                                   std::uint32_t* candidates, std::uint32_t* counts) {
  const double cb2 = cb * cb, min2 = min_m * min_m, max2 = max_m * max_m;
  for (std::size_t i = 0; i < n; ++i) {
    const double tx = position_W[3 * i], ty = position_W[3 * i + 1], tz = position_W[3 * i + 2];
    const double nx = normal_W[3 * i], ny = normal_W[3 * i + 1], nz = normal_W[3 * i + 2];
    // Skip the row when no point of its circle can pass: on the circle, n . (p - tp) is at most
    // n . (C - tp) + rho |n_xy| and |p - tp| lies in [D_min, D_max] (exact bounds; the slack
    // covers their rounding).
    const double wx = row.cx - tx, wy = row.cy - ty, wz = row.cz - tz;
    const double w_xy = std::sqrt(wx * wx + wy * wy);
    const double nd_max = nx * wx + ny * wy + nz * wz + row.rho * std::sqrt(nx * nx + ny * ny);
    const double d_min = std::sqrt((w_xy - row.rho) * (w_xy - row.rho) + wz * wz);
    const double d_max = std::sqrt((w_xy + row.rho) * (w_xy + row.rho) + wz * wz);
    constexpr double kSlack = 1e-9;
    if (nd_max < cb * d_min - kSlack * (1.0 + d_min) || d_max < min_m * (1.0 - kSlack) ||
        d_min > max_m * (1.0 + kSlack))
      continue;
    std::uint8_t pass[kB];
    for (int jp = 0; jp < kB; ++jp) {
      const double dx = px[jp] - tx, dy = py[jp] - ty, dz = pz[jp] - tz;
      const double l2 = dx * dx + dy * dy + dz * dz;
      const double nd = nx * dx + ny * dy + nz * dz;
      // n . d >= cos_b |d| for cos_b >= 0, without the square root.
      pass[jp] = ok[jp] & (nd >= 0.0) & (nd * nd >= cb2 * l2) & (l2 >= min2) & (l2 <= max2);
    }
    // Branch-free: the slot past the last candidate is overwritten until one passes.
    for (int jp = 0; jp < kB; ++jp) {
      candidates[static_cast<std::size_t>(jp) * stride + counts[jp]] =
          static_cast<std::uint32_t>(i);
      counts[jp] += pass[jp];
    }
  }
}

// rho[i] = |(x[i], y[i])| in float for n pairs. The pattern cells need theta only to within
// kThetaPadRad, far above float's rounding; the SSE root is correctly rounded (std::sqrt may set
// errno, which keeps the compiler from vectorising it).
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

// The pattern cell and azimuth bin of each of n pairs (e = (x, y, z), rho = |(x, y)|),
// vectorisable.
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

// The votes of n visible pairs (e: 4 doubles each, e = tp - p and cos(fov/2) |e|) into diff;
// widens [*row_lo, *row_hi] to the orientation rows touched. kStride > 0: the table's run
// stride as a constant (the loop over runs unrolls); 0: read it from the table.
template <int kStride>
void apply_patterns_impl(std::size_t n, const PatternTable& pt, const std::int32_t* cell,
                         const std::int32_t* jstar, const double* e4, const double* ax,
                         const double* ay, const double* az, std::int32_t* diff, int* row_lo,
                         int* row_hi) {
  const int stride = kStride > 0 ? kStride : pt.run_stride;
  const std::uint32_t* all_runs = pt.runs.data();
  const std::uint32_t* amb_begin = pt.amb_begin.data();
  const std::uint32_t* amb_rest_begin = pt.amb_rest_begin.data();
  const std::uint32_t* amb_fixed = pt.amb_fixed.data();
  const std::uint32_t* amb = pt.amb.data();
  const std::uint8_t* exact = pt.exact.data();
  const std::uint8_t* cell_lo = pt.row_lo.data();
  const std::uint8_t* cell_hi = pt.row_hi.data();
  int lo = *row_lo, hi = *row_hi;
  for (std::size_t q = 0; q < n; ++q) {
    const std::size_t c = static_cast<std::size_t>(cell[q]);
    const double* e = e4 + 4 * q;
    lo = std::min(lo, static_cast<int>(cell_lo[c]));
    hi = std::max(hi, static_cast<int>(cell_hi[c]));
    if (exact[c]) {
      add_votes_exact(ax, ay, az, e, e[3], diff);
      continue;
    }
    const int js = jstar[q];
    std::int32_t* base = diff + js;
    const std::uint32_t* runs = all_runs + c * static_cast<std::size_t>(stride);
    for (int r = 0; r < stride; ++r) {
      const std::uint32_t run = runs[r];
      std::int32_t* d = base + (run & 0xffffu);
      d[0] += 1;
      d[run >> 16] -= 1;
    }
    const std::uint32_t* fixed = amb_fixed + c * kAmbFixed;
    for (int r = 0; r < kAmbFixed; ++r) {
      const std::uint32_t a = fixed[r];
      const int o = static_cast<int>((a >> 7) & (31u << 5)) |
                    ((js + static_cast<int>((a >> 17) & 63u) - kB / 2) & (kB - 1));
      // Branch-free: about half of these pass, unpredictably; an unused slot (bit 31 clear)
      // adds nothing.
      const std::int32_t pass =
          (ax[o] * e[0] + ay[o] * e[1] + az[o] * e[2] >= e[3] ? 1 : 0) & static_cast<int>(a >> 31);
      std::int32_t* d = base + (a & 0xfffu);
      d[0] += pass;
      d[1] -= pass;
    }
    for (std::uint32_t r = amb_rest_begin[c]; r < amb_begin[c + 1]; ++r) {
      const std::uint32_t a = amb[r];
      const int o = static_cast<int>((a >> 7) & (31u << 5)) |
                    ((js + static_cast<int>(a >> 17) - kB / 2) & (kB - 1));
      // Branch-free: about half of these pass, unpredictably.
      const std::int32_t pass = ax[o] * e[0] + ay[o] * e[1] + az[o] * e[2] >= e[3] ? 1 : 0;
      std::int32_t* d = base + (a & 0xfffu);
      d[0] += pass;
      d[1] -= pass;
    }
  }
  *row_lo = lo;
  *row_hi = hi;
}

INSITU_HOT void apply_patterns(std::size_t n, const PatternTable& pt, const std::int32_t* cell,
                               const std::int32_t* jstar, const double* e4, const double* ax,
                               const double* ay, const double* az, std::int32_t* diff, int* row_lo,
                               int* row_hi) {
  // 8 runs per cell: the table of a 45 degree field of view (any from ~35 to ~50 degrees).
  if (pt.run_stride == 8)
    apply_patterns_impl<8>(n, pt, cell, jstar, e4, ax, ay, az, diff, row_lo, row_hi);
  else
    apply_patterns_impl<0>(n, pt, cell, jstar, e4, ax, ay, az, diff, row_lo, row_hi);
}

// A position's 1024 counts from its difference rows, which it clears; rows outside
// [row_lo, row_hi] are untouched (zero). Returns the sum of the counts.
INSITU_HOT std::uint64_t fold_differences(std::int32_t* diff, int row_lo, int row_hi,
                                          std::uint32_t* counts) {
  std::uint64_t sum = 0;
  std::int32_t prefix[kDiffWidth];
  if (row_lo > 0)
    std::memset(counts, 0, sizeof(std::uint32_t) * kB * static_cast<std::size_t>(row_lo));
  if (row_hi < kB - 1)
    std::memset(counts + (row_hi + 1) * kB, 0,
                sizeof(std::uint32_t) * kB * static_cast<std::size_t>(kB - 1 - row_hi));
  for (int io = row_lo; io <= row_hi; ++io) {
    std::int32_t* d = diff + io * kDiffWidth;
    std::int32_t acc = 0;
    for (int x = 0; x < kDiffWidth; ++x) {
      acc += d[x];
      prefix[x] = acc;
      d[x] = 0;
    }
    std::uint32_t* out = counts + io * kB;
    // Bin j is x = j + 16 + 32 m.
    for (int j = 0; j < kB / 2; ++j) {
      const std::int32_t v = prefix[j + 16] + prefix[j + 48] + prefix[j + 80];
      out[j] = static_cast<std::uint32_t>(v);
      sum += static_cast<std::uint64_t>(v);
    }
    for (int j = kB / 2; j < kB; ++j) {
      const std::int32_t v = prefix[j - 16] + prefix[j + 16] + prefix[j + 48];
      out[j] = static_cast<std::uint32_t>(v);
      sum += static_cast<std::uint64_t>(v);
    }
  }
  return sum;
}

}  // namespace

ViewVoteConfig ViewVoteConfig::for_scanner(const ScannerConfig& scanner) {
  ViewVoteConfig c;
  c.breakdown_angle_rad = scanner.breakdown_angle_rad;
  c.fov_rad = scanner.fov_rad;
  c.min_range_m = scanner.min_range_m;
  c.max_range_m = scanner.max_range_m;
  return c;
}

bool ViewVoteConfig::is_valid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(breakdown_angle_rad > 0.0 && breakdown_angle_rad <= kPi / 2))
    return fail("breakdown_angle_rad must be in (0, pi/2]");
  if (!(fov_rad > 0.0 && fov_rad < kPi)) return fail("fov_rad must be in (0, pi)");
  if (!(min_range_m >= 0.0) || !std::isfinite(min_range_m)) return fail("min_range_m must be >= 0");
  if (!(max_range_m > min_range_m) || !std::isfinite(max_range_m))
    return fail("max_range_m must be finite and > min_range_m");
  if (!(occlusion_start_m >= 0.0 && occlusion_start_m < min_range_m))
    return fail("occlusion_start_m must be in [0, min_range_m)");
  return true;
}

ViewVoter::ViewVoter(Parallelism parallelism)
    : parallelism_(parallelism), scratch_(std::make_unique<detail::ViewVoterScratch>()) {
  Scratch& sc = *scratch_;
  const Eigen::Matrix3Xd& axes = ViewSpace::axes_W();
  sc.axes_soa.resize(3 * kViewOrientations);
  for (int k = 0; k < kViewOrientations; ++k)
    for (int a = 0; a < 3; ++a)
      sc.axes_soa[static_cast<std::size_t>(a * kViewOrientations + k)] = axes(a, k);
}

ViewVoter::~ViewVoter() = default;

bool ViewVoter::vector_walk() const {
#if defined(INSITU_VECTOR_WALK)
  static const bool cpu_has_it =
      __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw");
  return vector_walk_ && cpu_has_it;
#else
  return false;
#endif
}

ViewVoteStats ViewVoter::vote(std::size_t n, const float* position_W, const float* normal_W,
                              const VoxelGrid& map, const ViewSpace& space,
                              const ViewVoteConfig& config, ViewTensor* tensor) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("ViewVoteConfig: " + error);
  Scratch& sc = *scratch_;
  const int m = space.sphere_count();
  if (tensor->sphere_count() != m) *tensor = ViewTensor(m);

  const double cos_breakdown = std::cos(config.breakdown_angle_rad);
  const double cos_half_fov = std::cos(0.5 * config.fov_rad);
  if (!(sc.patterns.cos_half_fov == cos_half_fov)) build_pattern_table(cos_half_fov, &sc.patterns);
  build_occluders(map, config.unknown_occludes, parallelism_, &sc);
  build_brick_sums(&sc);

  const std::size_t positions = space.position_count();
  sc.position_ok.resize(positions);
  sc.position_voxel.resize(positions);
  sc.position_vox.resize(positions);
  const Eigen::Vector3d origin_W = map.origin_W();
  const double res = map.resolution_m();
  const double inv_res = 1.0 / res;
  for (std::size_t p = 0; p < positions; ++p) {
    const Eigen::Vector3d p_W = space.positions_W().col(static_cast<Eigen::Index>(p));
    const Eigen::Vector3i v = map.voxel_of(p_W);
    sc.position_ok[p] = map.contains(v) && map.state(v) != VoxelGrid::kOccupied;
    for (int a = 0; a < 3; ++a) {
      sc.position_voxel[p][static_cast<std::size_t>(a)] = v[a];
      sc.position_vox[p][static_cast<std::size_t>(a)] = (p_W[a] - origin_W[a]) / res;
    }
  }

  const std::size_t rows = static_cast<std::size_t>(m) * kB;
  const std::size_t tasks = static_cast<std::size_t>(std::max(1, parallelism_.threads));
  if (sc.tasks.size() < tasks) sc.tasks.resize(tasks);
  for (auto& t : sc.tasks) {
    t.candidates.resize(static_cast<std::size_t>(kB) * (n + 1));
    t.e.resize(4 * n);
    t.ex.resize(n);
    t.ey.resize(n);
    t.ez.resize(n);
    t.erho.resize(n);
    t.diff.assign(kDiffPerPosition, 0);
    t.cell.resize(n);
    t.segments.resize(n);
    t.clear.resize(n + 1);  // + 1: walk_segments_avx512()'s spare entry
    t.jstar.resize(n);
  }
  sc.row_stats.assign(rows, ViewVoteStats{});

  const double* ax = sc.axes_soa.data();
  const double* ay = ax + kViewOrientations;
  const double* az = ay + kViewOrientations;
  const PatternTable& pt = sc.patterns;

  const bool vector_walk = this->vector_walk();
  std::atomic<std::size_t> next_row{0};
  std::uint32_t* out = tensor->mutable_votes().data();
  parallel_chunks(tasks, tasks, parallelism_, [&](std::size_t task, std::size_t, std::size_t) {
    Scratch::Task& tk = sc.tasks[task];
    for (;;) {
      const std::size_t row = next_row.fetch_add(1, std::memory_order_relaxed);
      if (row >= rows) break;
      ViewVoteStats& stats = sc.row_stats[row];
      const std::size_t first = row * kB;  // position index of (s, ip, 0)

      // Phase 1: per position of the row, the targets whose cap and range hold it.
      double px[kB], py[kB], pz[kB];
      bool any = false;
      std::uint8_t ok[kB];
      for (int jp = 0; jp < kB; ++jp) {
        const auto P = space.positions_W().col(static_cast<Eigen::Index>(first + jp));
        px[jp] = P[0];
        py[jp] = P[1];
        pz[jp] = P[2];
        ok[jp] = sc.position_ok[first + static_cast<std::size_t>(jp)];
        any = any || ok[jp];
        tk.counts[jp] = 0;
      }
      if (any) {
        const int s_index = static_cast<int>(row / kB), ip = static_cast<int>(row % kB);
        const double r = space.radii_m()[static_cast<std::size_t>(s_index)];
        const double th = ViewSpace::theta_rad(ip);
        const RowCircle circle{space.centre_W()[0], space.centre_W()[1],
                               space.centre_W()[2] + r * std::cos(th), r * std::sin(th)};
        collect_candidates(n, position_W, normal_W, px, py, pz, ok, circle, cos_breakdown,
                           config.min_range_m, config.max_range_m, n + 1, tk.candidates.data(),
                           tk.counts);
      }

      // Phase 2: per position, the visibility of each candidate (segment walks), then the votes
      // of the visible ones (pattern cells, difference rows, folded into the tensor).
      for (int jp = 0; jp < kB; ++jp) {
        const std::size_t p = first + static_cast<std::size_t>(jp);
        std::uint32_t* counts = out + p * kViewOrientations;
        const std::span<const std::uint32_t> cand(
            tk.candidates.data() + static_cast<std::size_t>(jp) * (n + 1), tk.counts[jp]);
        stats.cap_pairs += cand.size();
        // The segments' walk data, unless the position sees nothing (with unknown_occludes, a
        // position in an unknown voxel: the segment's last voxel occludes).
        std::size_t visible = 0;
        PositionWalk pw{};
        for (int a = 0; a < 3; ++a) {
          pw.e[a] = sc.position_vox[p][static_cast<std::size_t>(a)];
          pw.ve[a] = sc.position_voxel[p][static_cast<std::size_t>(a)];
        }
        const bool reachable =
            !cand.empty() &&
            !((sc.brick_mask[sc.brick_index(pw.ve[0] >> kBrickShift, pw.ve[1] >> kBrickShift,
                                            pw.ve[2] >> kBrickShift)] >>
               brick_bit(pw.ve[0], pw.ve[1], pw.ve[2])) &
              1u);
        if (reachable) {
          const int toward[3] = {space.centre_W()[0] > px[jp] ? 1 : -1,
                                 space.centre_W()[1] > py[jp] ? 1 : -1,
                                 space.centre_W()[2] > pz[jp] ? 1 : -1};
          position_box(sc, pw.ve, toward, pw.box_lo, pw.box_hi);
          const double p_W[3] = {px[jp], py[jp], pz[jp]};
          set_up_segments(sc, config.unknown_occludes, cand.size(), cand.data(), position_W, p_W,
                          origin_W, inv_res, config.occlusion_start_m, pw, tk.segments);
#if defined(INSITU_VECTOR_WALK)
          if (vector_walk)
            walk_segments_avx512(sc, tk.segments, cand.size(), tk.clear.data());
          else
#endif
            walk_segments(sc, tk.segments, cand.size(), tk.clear.data());
          // The visible pairs: e = tp - p (double, for the exact tests), its float copy and
          // |e_xy| for pattern_cells().
          // Branch-free: every candidate writes the next slot, which only the clear ones keep.
          const double* stx = tk.segments.tx.data();
          const double* sty = tk.segments.ty.data();
          const double* stz = tk.segments.tz.data();
          const double* slen = tk.segments.length_m.data();
          const double qx = px[jp], qy = py[jp], qz = pz[jp];
          for (std::size_t c = 0; c < cand.size(); ++c) {
            double* e = tk.e.data() + 4 * visible;
            const double e0 = stx[c] - qx, e1 = sty[c] - qy, e2 = stz[c] - qz;
            e[0] = e0;
            e[1] = e1;
            e[2] = e2;
            e[3] = cos_half_fov * slen[c];
            tk.ex[visible] = static_cast<float>(e0);
            tk.ey[visible] = static_cast<float>(e1);
            tk.ez[visible] = static_cast<float>(e2);
            visible += tk.clear[c];
          }
        }
        stats.visible_pairs += visible;
        if (visible == 0) {
          std::memset(counts, 0, sizeof(std::uint32_t) * kViewOrientations);
          continue;
        }
        xy_norms(visible, tk.ex.data(), tk.ey.data(), tk.erho.data());
        pattern_cells(visible, tk.ex.data(), tk.ey.data(), tk.ez.data(), tk.erho.data(),
                      tk.cell.data(), tk.jstar.data());
        std::int32_t* diff = tk.diff.data();
        int row_lo = kB - 1, row_hi = 0;
        apply_patterns(visible, pt, tk.cell.data(), tk.jstar.data(), tk.e.data(), ax, ay, az, diff,
                       &row_lo, &row_hi);
        stats.votes += fold_differences(diff, row_lo, row_hi, counts);
      }
    }
  });

  ViewVoteStats total;
  total.targets = n;
  for (const ViewVoteStats& s : sc.row_stats) {
    total.cap_pairs += s.cap_pairs;
    total.visible_pairs += s.visible_pairs;
    total.votes += s.votes;
  }
  return total;
}

namespace {

// How many chunks select_viewpoints() and best_viewpoint() split the tensor's flat range into:
// four per thread, each of at least 65,536 counters; one on a single thread.
std::size_t select_chunks(std::size_t size, Parallelism parallelism) {
  const std::size_t threads = static_cast<std::size_t>(std::max(1, parallelism.threads));
  if (threads == 1) return 1;
  return std::min<std::size_t>(4 * threads, std::max<std::size_t>(size >> 16, 1));
}

}  // namespace

std::vector<Viewpoint> select_viewpoints(const ViewTensor& tensor, const ViewSpace& space,
                                         std::size_t target_count, const ViewSelectConfig& config,
                                         Parallelism parallelism) {
  const double threshold = config.min_fraction * static_cast<double>(target_count);
  const std::span<const std::uint32_t> votes = tensor.votes();
  if (config.max_count == 0 || votes.empty() || !(threshold < 4294967295.0)) return {};
  // A count v qualifies iff v > threshold, i.e. v >= least (threshold >= 0; v < 2^32 converts
  // to double exactly).
  const auto least = static_cast<std::uint32_t>(std::floor(threshold) + 1.0);

  // Pass 1, per chunk: the qualifying flat indices in order, and the largest count among them.
  const std::size_t chunks = select_chunks(votes.size(), parallelism);
  std::vector<std::vector<std::size_t>> found(chunks);
  std::vector<std::uint32_t> top(chunks, 0);
  parallel_chunks(votes.size(), chunks, parallelism,
                  [&](std::size_t chunk, std::size_t begin, std::size_t end) {
                    std::vector<std::size_t>& out = found[chunk];
                    std::uint32_t most = 0;
                    for (std::size_t k = begin; k < end; ++k) {
                      const std::uint32_t v = votes[k];
                      if (v >= least) {
                        out.push_back(k);
                        most = std::max(most, v);
                      }
                    }
                    top[chunk] = most;
                  });
  std::size_t total = 0;
  std::uint32_t most = 0;
  for (std::size_t c = 0; c < chunks; ++c) {
    total += found[c].size();
    most = std::max(most, top[c]);
  }
  if (total == 0) return {};

  // Counting sort by votes, descending; within a count the flat indices stay in order (chunks
  // in order, each in order). Only the first max_count places are filled.
  const std::size_t range = static_cast<std::size_t>(most - least) + 1;
  std::vector<std::size_t> place(range + 1, 0);  // place[most - v]: where count v starts
  for (const auto& list : found)
    for (std::size_t k : list) ++place[most - votes[k] + 1];
  for (std::size_t r = 1; r <= range; ++r) place[r] += place[r - 1];
  const std::size_t keep = std::min(config.max_count, total);
  std::vector<std::size_t> order(keep);
  for (const auto& list : found)
    for (std::size_t k : list) {
      const std::size_t at = place[most - votes[k]]++;
      if (at < keep) order[at] = k;
    }
  std::vector<Viewpoint> out;
  out.reserve(keep);
  for (std::size_t k : order) out.push_back(space.viewpoint(ViewTensor::unravel(k), votes[k]));
  return out;
}

Viewpoint best_viewpoint(const ViewTensor& tensor, const ViewSpace& space,
                         Parallelism parallelism) {
  const std::span<const std::uint32_t> votes = tensor.votes();
  const std::size_t chunks = select_chunks(votes.size(), parallelism);
  std::vector<std::size_t> first_best(chunks, 0);
  parallel_chunks(votes.size(), chunks, parallelism,
                  [&](std::size_t chunk, std::size_t begin, std::size_t end) {
                    first_best[chunk] = static_cast<std::size_t>(
                        std::max_element(votes.begin() + static_cast<std::ptrdiff_t>(begin),
                                         votes.begin() + static_cast<std::ptrdiff_t>(end)) -
                        votes.begin());
                  });
  std::size_t best = first_best[0];
  for (std::size_t c = 1; c < chunks; ++c)
    if (votes[first_best[c]] > votes[best]) best = first_best[c];
  return space.viewpoint(ViewTensor::unravel(best), votes[best]);
}

}  // namespace insitu
