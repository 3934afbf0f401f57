#pragma once
/// @file
/// The vote kernel's segments, from a candidate target to a position, and their occlusion walks
/// through the occluder bricks (kernels/view_occluders.h): the portable scalar walk and, on
/// CPUs with AVX-512, the vector walk that takes the same decisions sixteen segments at a time.
/// Internal to ViewVoter (kernels/view_votes.h), not public API.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "kernels/view_occluders.h"

namespace insitu::detail {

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

// What the walk needs of a position: its coordinates in voxel units, its voxel, and a box of
// voxels [box_lo, box_hi) around it that holds no occluder (see position_box()).
struct PositionWalk {
  double e[3];
  int ve[3];
  int box_lo[3], box_hi[3];
};

// The segments from the `count` candidate targets to one position (p_W, pw) into g. The main
// loop is branch-free and vectorises; the rare segments it cannot handle (p0 outside the map,
// a zero direction component) are redone by the scalar fix-up after it.
void set_up_segments(const OccluderBricks& sc, bool unknown_occludes, std::size_t count,
                     const std::uint32_t* cand, const float* position_W,
                     const double p_W[3], const Eigen::Vector3d& origin_W,
                     double inv_res, double occlusion_start_m, const PositionWalk& pw,
                     Segments& g);

// clear[c] = whether segment c of the `count` in g is clear (kClear, or kWalk and
// segment_clear()). One call per position: inlining the walk into the position loop was slower
// (register pressure; bench/nbv_bench).
void walk_segments(const OccluderBricks& sc, const Segments& g, std::size_t count,
                   std::uint8_t* clear);

#if defined(__x86_64__) && defined(__GNUC__)
#define INSITU_VECTOR_WALK 1
#define INSITU_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq,avx512bw")))

// walk_segments() for AVX-512 CPUs, with the same result (see kernels/view_walks.cpp). The
// arrays of g must hold count + 8 entries, and clear count + 1 (clear[count] is scratch).
// Call only where the CPU has AVX-512 F, VL, DQ and BW.
INSITU_AVX512 void walk_segments_avx512(const OccluderBricks& sc, const Segments& g,
                                        std::size_t count, std::uint8_t* clear);
#endif

}  // namespace insitu::detail
