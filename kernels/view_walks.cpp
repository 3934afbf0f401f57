#include "kernels/view_walks.h"

#include <algorithm>
#include <cmath>

#include "kernels/multiversion.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

// segment_clear() and the AVX-512 lane helpers are always_inline and must stay in this file,
// with the walk loops they inline into.

namespace insitu::detail {

namespace {

// floor() without a libm call (the build targets baseline x86-64, which has no roundsd).
inline int fast_floor(double x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<double>(i) ? 1 : 0);
}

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

}  // namespace

// The segments from the `count` candidate targets to one position (p_W, pw) into g. The main
// loop is branch-free and vectorises; the rare segments it cannot handle (p0 outside the map,
// a zero direction component) are redone by the scalar fix-up after it.
INSITU_HOT void set_up_segments(const OccluderBricks& sc, bool unknown_occludes, std::size_t count,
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

namespace {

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
segment_clear(const OccluderBricks& sc, const Segments& g, std::size_t c) {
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

}  // namespace

#if defined(INSITU_VECTOR_WALK)
// GCC 12's AVX-512 intrinsics start from _mm512_undefined_*(), which -Wmaybe-uninitialized
// reports as uninitialised.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define INSITU_AVX512_INLINE \
  __attribute__((target("avx512f,avx512vl,avx512dq,avx512bw"), always_inline)) inline

namespace {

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

}  // namespace

// walk_segments() for AVX-512 CPUs: the walk of segment_clear(), sixteen segments at a time in
// the lanes of two sets of vector registers (two independent chains, so that one's gathers
// overlap the other's arithmetic). Every iteration, each lane takes one action of the scalar
// walk (a voxel step in a brick with an occluder, or a cube jump from one without), with the
// scalar walk's expressions in the same order (no FMA; std::min's operand order), so each
// decision is segment_clear()'s; a lane whose segment is decided takes the next one.
// The arrays of g must hold count + 8 entries (the loads read 8 from the last position), and
// clear count + 1 (clear[count] is scratch).
INSITU_AVX512 void walk_segments_avx512(const OccluderBricks& sc, const Segments& g,
                                        std::size_t count, std::uint8_t* clear) {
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
INSITU_HOT void walk_segments(const OccluderBricks& sc, const Segments& g, std::size_t count,
                              std::uint8_t* clear) {
  for (std::size_t c = 0; c < count; ++c) {
    const int state = g.state[c];
    clear[c] = state == Segments::kClear || (state == Segments::kWalk && segment_clear(sc, g, c));
  }
}

}  // namespace insitu::detail
