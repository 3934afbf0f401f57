#include "kernels/arm_map_check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace insitu {
namespace {

constexpr std::uint8_t kBitUnknown = 1u << VoxelGrid::kUnknown;
constexpr std::uint8_t kBitOccupied = 1u << VoxelGrid::kOccupied;
constexpr double kHalfSqrt2 = 0.70710678118654752440;
constexpr double kHalfSqrt3 = 0.86602540378443864676;
constexpr double kInf = std::numeric_limits<double>::infinity();
// Added to the radius of the conservative row intervals (m): far above the rounding of their
// closed forms (~1e-8 m at a tangent line), far below a voxel. Only costs a few extra tests.
constexpr double kRowSlack_m = 1e-6;

std::uint8_t state_bit(std::uint8_t state) { return static_cast<std::uint8_t>(1u << state); }

bool is_counted(int c) { return c != kCapsuleShoulderColumn; }

// One inflated capsule, with what the distance tests need.
struct Segment {
  Eigen::Vector3d a, b, d;                      // d = b - a
  double inv_dd = 0.0;                          // 1 / |d|^2, 0 for a sphere
  double length = 0.0;                          // |d|
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  // d / |d|
  double inv_ux = 0.0;                          // 1 / u_x, 0 when u_x = 0
  double A = 0.0;  // u_y^2 + u_z^2 (line_x_interval's quadratic), and its inverse
  double inv_A = 0.0;
  double inv_dd_yz = 0.0;  // 1 / (d_y^2 + d_z^2), 0 when d is along x
  double radius = 0.0;     // inflated radius
  double radius_sq = 0.0;
  Eigen::Vector3d box_lo, box_hi;  // bounding box of the inflated capsule
  bool empty = true;               // negative inflated radius
  bool not_finite = false;         // a NaN or infinite coordinate or radius: treated as leaving
};

Segment make_segment(const Capsule& c, double margin_m) {
  Segment s;
  s.a = c.a_W;
  s.b = c.b_W;
  s.d = c.b_W - c.a_W;
  const double dd = s.d.squaredNorm();
  s.inv_dd = dd > 0.0 ? 1.0 / dd : 0.0;
  s.length = std::sqrt(dd);
  if (dd > 0.0) s.u = s.d / s.length;
  s.inv_ux = s.u.x() != 0.0 ? 1.0 / s.u.x() : 0.0;
  s.A = s.u.y() * s.u.y() + s.u.z() * s.u.z();
  s.inv_A = s.A > 0.0 ? 1.0 / s.A : 0.0;
  const double dd_yz = s.d.y() * s.d.y() + s.d.z() * s.d.z();
  s.inv_dd_yz = dd_yz > 0.0 ? 1.0 / dd_yz : 0.0;
  s.radius = c.radius_m + margin_m;
  s.not_finite = !(s.a.allFinite() && s.b.allFinite() && std::isfinite(s.radius));
  s.empty = !s.not_finite && s.radius < 0.0;
  s.radius_sq = s.empty ? 0.0 : s.radius * s.radius;
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(s.empty ? 0.0 : s.radius);
  s.box_lo = s.a.cwiseMin(s.b) - r;
  s.box_hi = s.a.cwiseMax(s.b) + r;
  return s;
}

double point_segment_sq(const Segment& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d v = p - s.a;
  const double t = std::clamp(v.dot(s.d) * s.inv_dd, 0.0, 1.0);
  return (v - t * s.d).squaredNorm();
}

// Squared distance from the line {(x, y, z) : x real} to the segment: the distance in the
// yz-plane from (y, z) to the segment's projection (exact).
double line_x_segment_sq(const Segment& s, double y, double z) {
  const double vy = y - s.a.y(), vz = z - s.a.z();
  const double t = std::clamp((vy * s.d.y() + vz * s.d.z()) * s.inv_dd_yz, 0.0, 1.0);
  const double ey = vy - t * s.d.y(), ez = vz - t * s.d.z();
  return ey * ey + ez * ez;
}

// A capsule that is not finite leaves the grid: its status is then unknown, never free.
bool leaves_grid(const VoxelGrid& map, const Segment& s) {
  if (s.not_finite) return true;
  if (s.empty) return false;
  const Aabb box = map.box_W();
  return (s.box_lo.array() <= box.min.array()).any() || (s.box_hi.array() >= box.max.array()).any();
}

// floor / ceil of a voxel coordinate, saturated so that the int conversion is defined (NaN
// goes to -1e9: an empty range).
double saturate(double v) { return v >= -1e9 ? (v <= 1e9 ? v : 1e9) : -1e9; }
int floor_index(double v) { return static_cast<int>(std::floor(saturate(v))); }
int ceil_index(double v) { return static_cast<int>(std::ceil(saturate(v))); }

// The grid voxels whose closed cubes can meet the x-range [x0, x1] on axis `axis`: those with
// [o + i res, o + (i + 1) res] overlapping it, clamped to the grid. Empty when lo > hi.
void index_range(const VoxelGrid& map, int axis, double x0, double x1, int* lo, int* hi) {
  const double o = map.origin_W()[axis], res = map.resolution_m();
  *lo = std::max(0, ceil_index((x0 - o) / res) - 1);
  *hi = std::min(map.dims()[axis] - 1, floor_index((x1 - o) / res));
}

// The grid voxels of the inflated capsule's bounding box. False when there are none.
bool voxel_range(const VoxelGrid& map, const Segment& s, Eigen::Vector3i* lo, Eigen::Vector3i* hi) {
  if (s.empty || s.not_finite) return false;
  for (int axis = 0; axis < 3; ++axis) {
    index_range(map, axis, s.box_lo[axis], s.box_hi[axis], &(*lo)[axis], &(*hi)[axis]);
    if ((*lo)[axis] > (*hi)[axis]) return false;
  }
  return true;
}

// Exact "voxel met" with cheap sufficient tests first. lo: the voxel's min corner;
// outer_sq = (radius + half diagonal)^2. With c the centre, p its nearest segment point and
// w = c - p (|w| = d): the segment lies in {x : (x - c) . w <= -d^2} (p is nearest on a convex
// set) and the cube in {x : (x - c) . w >= -h |w|_1} (h = res / 2), so the distance is at least
// d - h |w|_1 / d; and the cube corner c - h sign(w) is a point of it.
bool voxel_met(const Segment& s, const Eigen::Vector3d& lo, double res, double outer_sq) {
  const double h = 0.5 * res;
  const Eigen::Vector3d c = lo + Eigen::Vector3d::Constant(h);
  const Eigen::Vector3d v = c - s.a;
  const double t = std::clamp(v.dot(s.d) * s.inv_dd, 0.0, 1.0);
  const Eigen::Vector3d w = v - t * s.d;
  const double d2 = w.squaredNorm();
  if (d2 <= s.radius_sq) return true;
  if (d2 > outer_sq) return false;
  const double d = std::sqrt(d2);
  if (d - h * w.lpNorm<1>() / d > s.radius) return false;
  const Eigen::Vector3d corner(c.x() - std::copysign(h, w.x()), c.y() - std::copysign(h, w.y()),
                               c.z() - std::copysign(h, w.z()));
  if (point_segment_sq(s, corner) <= s.radius_sq) return true;
  return segment_box_distance_sq(s.a, s.b, lo, lo + Eigen::Vector3d::Constant(res)) <= s.radius_sq;
}

// A superset of {x : dist((x, y, z), segment) <= rho} (an interval: the line meets a convex
// body), as [*x0, *x1]. False when it is certainly empty. The capsule is the union of the
// two end balls and the segment's cylinder between its end planes; each meets the line in an
// interval, and their union is the (convex) result.
bool line_x_interval(const Segment& s, double y, double z, double rho, double* x0, double* x1) {
  const double rho_sq = rho * rho;
  double lo = kInf, hi = -kInf;
  auto ball = [&](const Eigen::Vector3d& c) {
    const double e_sq = (y - c.y()) * (y - c.y()) + (z - c.z()) * (z - c.z());
    if (e_sq > rho_sq) return;
    const double h = std::sqrt(rho_sq - e_sq);
    lo = std::min(lo, c.x() - h);
    hi = std::max(hi, c.x() + h);
  };
  ball(s.a);
  ball(s.b);
  if (s.inv_dd > 0.0) {
    // x = a_x + w: the axis coordinate is t_m = w u_x + c in [0, L]; the squared distance to
    // the axis is A w^2 + B w + C' with C = C' - rho^2.
    const double length = s.length;
    const Eigen::Vector3d& u = s.u;
    const double ey = y - s.a.y(), ez = z - s.a.z();
    const double c = ey * u.y() + ez * u.z();
    double w_lo = -kInf, w_hi = kInf;
    bool slab = true;
    if (u.x() != 0.0) {
      const double w1 = -c * s.inv_ux, w2 = (length - c) * s.inv_ux;
      w_lo = std::min(w1, w2);
      w_hi = std::max(w1, w2);
    } else {
      slab = c >= 0.0 && c <= length;
    }
    if (slab) {
      const double A = s.A;
      const double B = -2.0 * u.x() * c;
      const double C = ey * ey + ez * ez - c * c - rho_sq;
      bool hit = false;
      if (A < 1e-12) {
        // Nearly parallel to x: keep the whole slab if the convex quadratic dips to <= 0 in it
        // (a superset, which is all this function promises).
        const double w = A > 0.0 ? std::clamp(-B / (2.0 * A), w_lo, w_hi) : (B > 0.0 ? w_lo : w_hi);
        hit = std::isfinite(w) ? A * w * w + B * w + C <= 0.0 : C <= 0.0;
      } else {
        const double disc = B * B - 4.0 * A * C;
        if (disc >= 0.0) {
          // The stable pair of roots.
          const double q = -0.5 * (B + std::copysign(std::sqrt(disc), B));
          double r1 = q * s.inv_A, r2 = q != 0.0 ? C / q : r1;
          if (r1 > r2) std::swap(r1, r2);
          w_lo = std::max(w_lo, r1);
          w_hi = std::min(w_hi, r2);
          hit = w_lo <= w_hi;
        }
      }
      if (hit) {
        lo = std::min(lo, s.a.x() + w_lo);
        hi = std::max(hi, s.a.x() + w_hi);
      }
    }
  }
  // The bounding box is a superset too; it also bounds the infinite ends of the parallel case.
  lo = std::max(lo, s.a.x() < s.b.x() ? s.a.x() - rho : s.b.x() - rho);
  hi = std::min(hi, s.a.x() < s.b.x() ? s.b.x() + rho : s.a.x() + rho);
  *x0 = lo;
  *x1 = hi;
  return lo <= hi;
}

// The grid voxels of row (j, k) (along x) that may meet the capsule: a superset of the met
// ones, from the row's centre line with the radius grown by the row's half diagonal.
bool row_range(const VoxelGrid& map, const Segment& s, int j, int k, int* i0, int* i1) {
  const double res = map.resolution_m();
  const double y = map.origin_W().y() + (j + 0.5) * res;
  const double z = map.origin_W().z() + (k + 0.5) * res;
  const double rho = s.radius + kHalfSqrt2 * res + kRowSlack_m;
  if (line_x_segment_sq(s, y, z) > rho * rho) return false;  // cheap, exact: no row point near
  double x0, x1;
  if (!line_x_interval(s, y, z, rho, &x0, &x1)) return false;
  index_range(map, 0, x0, x1, i0, i1);
  return *i0 <= *i1;
}

// Calls fn(index) for every grid voxel in `state` met by any of the n segments, once each,
// in ascending index order: row by row, over the union of the segments' conservative row
// intervals (row_range()), each voxel in `state` tested against the segments whose interval
// holds it.
template <class Fn>
void for_each_met_voxel(const VoxelGrid& map, const Segment* segs, int n, std::uint8_t state,
                        Fn&& fn) {
  Eigen::Vector3i lo[kNumArmCapsules], hi[kNumArmCapsules];
  bool live[kNumArmCapsules];
  double outer_sq[kNumArmCapsules];
  Eigen::Vector3i all_lo = map.dims(), all_hi = Eigen::Vector3i::Constant(-1);
  const double res = map.resolution_m();
  for (int c = 0; c < n; ++c) {
    live[c] = voxel_range(map, segs[c], &lo[c], &hi[c]);
    if (!live[c]) continue;
    all_lo = all_lo.cwiseMin(lo[c]);
    all_hi = all_hi.cwiseMax(hi[c]);
    const double outer = segs[c].radius + kHalfSqrt3 * res;
    outer_sq[c] = outer * outer;
  }
  const std::uint8_t* states = map.states().data();
  for (int k = all_lo.z(); k <= all_hi.z(); ++k) {
    for (int j = all_lo.y(); j <= all_hi.y(); ++j) {
      // The rows' intervals, sorted by start (insertion sort of at most 7).
      int i0[kNumArmCapsules], i1[kNumArmCapsules], owner[kNumArmCapsules];
      int m = 0;
      for (int c = 0; c < n; ++c) {
        if (!live[c] || k < lo[c].z() || k > hi[c].z() || j < lo[c].y() || j > hi[c].y()) continue;
        int a, b;
        if (!row_range(map, segs[c], j, k, &a, &b)) continue;
        int p = m++;
        for (; p > 0 && i0[p - 1] > a; --p) {
          i0[p] = i0[p - 1];
          i1[p] = i1[p - 1];
          owner[p] = owner[p - 1];
        }
        i0[p] = a;
        i1[p] = b;
        owner[p] = c;
      }
      if (m == 0) continue;
      const std::size_t row = map.index(0, j, k);
      const Eigen::Vector3d row_lo = map.origin_W() + Eigen::Vector3d(0.0, j * res, k * res);
      int next = std::numeric_limits<int>::min();  // first voxel not yet visited
      for (int q = 0; q < m; ++q) {
        for (int i = std::max(i0[q], next); i <= i1[q]; ++i) {
          if (states[row + i] != state) continue;
          const Eigen::Vector3d voxel_lo(row_lo.x() + i * res, row_lo.y(), row_lo.z());
          // The intervals from q on that hold i (earlier ones end before i or were tried).
          for (int r = q; r < m && i0[r] <= i; ++r) {
            if (i > i1[r]) continue;
            if (voxel_met(segs[owner[r]], voxel_lo, res, outer_sq[owner[r]])) {
              fn(row + i);
              break;
            }
          }
        }
        next = std::max(next, i1[q] + 1);
      }
    }
  }
}

// The counted segments, packed.
int counted_segments(const Capsule* capsules, double margin_m, Segment* out) {
  int n = 0;
  for (int c = 0; c < kNumArmCapsules; ++c) {
    if (is_counted(c)) out[n++] = make_segment(capsules[c], margin_m);
  }
  return n;
}

// What block_search() knows of the map without looking at voxels: per brick of
// kBlockBrick^3 voxels (and per super-brick of kBlockSuper^3 bricks) the bits (1 << state) of
// the states in it. NoSummary knows nothing (every bit set).
constexpr int kBlockBrick = ArmMapChecker::kBrick;
constexpr int kBlockSuper = ArmMapChecker::kSuper;
constexpr std::uint8_t kAllBits = 0xFF;

struct NoSummary {
  static constexpr bool kHasSuper = false;
  std::uint8_t super(int, int, int) const { return kAllBits; }
  std::uint8_t brick(int, int, int) const { return kAllBits; }
};

}  // namespace

// The checker's flags as block_search() reads them.
struct ArmMapChecker::Summary {
  static constexpr bool kHasSuper = true;
  const std::uint8_t* brick_flags;
  const std::uint8_t* super_flags;
  std::size_t bx, bxy, sx, sxy;
  std::uint8_t super(int i, int j, int k) const { return super_flags[i + sx * j + sxy * k]; }
  std::uint8_t brick(int i, int j, int k) const { return brick_flags[i + bx * j + bxy * k]; }
};

namespace {

// The status search of capsules_status() and ArmMapChecker::check(). Per counted capsule,
// over the blocks of its bounding box: a block whose summary has none of the states still
// sought is skipped, and so is one whose centre is farther than radius + half diagonal from
// the segment; a brick all of whose voxels are met (see brick_inner) needs no distance test,
// so any voxel of it decides; the bricks between are examined voxel by voxel (voxel_met()).
// Occupied is sought until the end (it decides at once); unknown until one is met.
template <class Blocks>
ConfigCheck block_search(const VoxelGrid& map, const Capsule* capsules, double margin_m,
                         const Blocks& blocks) {
  Segment segs[kNumArmCapsules];
  const int n = counted_segments(capsules, margin_m, segs);
  bool leaves = false;
  for (int c = 0; c < n; ++c) leaves = leaves || leaves_grid(map, segs[c]);
  std::uint8_t mask = kBitOccupied | (leaves ? 0 : kBitUnknown);
  std::int64_t unknown = leaves ? ConfigCheck::kOutsideGrid : ConfigCheck::kNone;

  const double res = map.resolution_m();
  const double brick_m = kBlockBrick * res, super_m = kBlockSuper * brick_m;
  const Eigen::Vector3d& origin = map.origin_W();
  const std::uint8_t* states = map.states().data();
  const Eigen::Vector3i& dims = map.dims();

  for (int c = 0; c < n; ++c) {
    const Segment& s = segs[c];
    Eigen::Vector3i vlo, vhi;
    if (!voxel_range(map, s, &vlo, &vhi)) continue;
    const Eigen::Vector3i blo = vlo / kBlockBrick, bhi = vhi / kBlockBrick;
    const double super_outer = s.radius + kHalfSqrt3 * super_m;
    const double brick_outer = s.radius + kHalfSqrt3 * brick_m;
    // Every voxel of a brick is within (kBlockBrick / 2 - 1) sqrt(3) res of the brick's centre
    // (the inner corner of a corner voxel; the voxel only has to be touched, not contained),
    // so all are met when the centre is within the radius less that.
    const double brick_inner = s.radius - (kBlockBrick / 2 - 1) * 2.0 * kHalfSqrt3 * res;
    const double voxel_outer = s.radius + kHalfSqrt3 * res;
    const double super_outer_sq = super_outer * super_outer;
    const double brick_outer_sq = brick_outer * brick_outer;
    const double brick_inner_sq = brick_inner >= 0.0 ? brick_inner * brick_inner : -1.0;
    const double voxel_outer_sq = voxel_outer * voxel_outer;

    // Returns the index of a met occupied voxel of brick b, or -1 (and updates the unknown
    // witness and the mask).
    auto visit_brick = [&](const Eigen::Vector3i& b) -> std::int64_t {
      const std::uint8_t flags = blocks.brick(b.x(), b.y(), b.z()) & mask;
      if (!flags) return -1;
      const Eigen::Vector3d centre = origin + (b.cast<double>().array() + 0.5).matrix() * brick_m;
      const double d2 = point_segment_sq(s, centre);
      if (d2 > brick_outer_sq) return -1;
      const bool inside = d2 <= brick_inner_sq;
      // Inside: every voxel is met, the first in the sought states decides. Else voxel by voxel.
      const Eigen::Vector3i first = b * kBlockBrick;
      const Eigen::Vector3i last = first + Eigen::Vector3i::Constant(kBlockBrick - 1);
      const Eigen::Vector3i v0 = inside ? first : Eigen::Vector3i(vlo.cwiseMax(first));
      const Eigen::Vector3i v1 =
          inside ? Eigen::Vector3i(last.cwiseMin(dims - Eigen::Vector3i::Ones()))
                 : Eigen::Vector3i(vhi.cwiseMin(last));
      for (int k = v0.z(); k <= v1.z(); ++k)
        for (int j = v0.y(); j <= v1.y(); ++j) {
          const std::size_t row = map.index(0, j, k);
          for (int i = v0.x(); i <= v1.x(); ++i) {
            const std::uint8_t state = states[row + i];
            if (!(state_bit(state) & mask)) continue;
            if (!inside &&
                !voxel_met(s, origin + Eigen::Vector3d(i, j, k) * res, res, voxel_outer_sq))
              continue;
            if (state == VoxelGrid::kOccupied) return static_cast<std::int64_t>(row + i);
            unknown = static_cast<std::int64_t>(row + i);
            mask = kBitOccupied;
            if (!(flags & kBitOccupied)) return -1;  // the summary says nothing more to find
          }
        }
      return -1;
    };

    if constexpr (Blocks::kHasSuper) {
      const Eigen::Vector3i slo = blo / kBlockSuper, shi = bhi / kBlockSuper;
      for (int sk = slo.z(); sk <= shi.z(); ++sk)
        for (int sj = slo.y(); sj <= shi.y(); ++sj)
          for (int si = slo.x(); si <= shi.x(); ++si) {
            if (!(blocks.super(si, sj, sk) & mask)) continue;
            const Eigen::Vector3i sb(si, sj, sk);
            const Eigen::Vector3d centre =
                origin + (sb.cast<double>().array() + 0.5).matrix() * super_m;
            if (point_segment_sq(s, centre) > super_outer_sq) continue;
            const Eigen::Vector3i b0 = blo.cwiseMax(sb * kBlockSuper);
            const Eigen::Vector3i b1 =
                bhi.cwiseMin(sb * kBlockSuper + Eigen::Vector3i::Constant(kBlockSuper - 1));
            for (int bk = b0.z(); bk <= b1.z(); ++bk)
              for (int bj = b0.y(); bj <= b1.y(); ++bj)
                for (int bi = b0.x(); bi <= b1.x(); ++bi) {
                  const std::int64_t hit = visit_brick({bi, bj, bk});
                  if (hit >= 0) return {ConfigStatus::kCollision, hit};
                }
          }
    } else {
      for (int bk = blo.z(); bk <= bhi.z(); ++bk)
        for (int bj = blo.y(); bj <= bhi.y(); ++bj)
          for (int bi = blo.x(); bi <= bhi.x(); ++bi) {
            const std::int64_t hit = visit_brick({bi, bj, bk});
            if (hit >= 0) return {ConfigStatus::kCollision, hit};
          }
    }
  }
  if (unknown != ConfigCheck::kNone) return {ConfigStatus::kUnknown, unknown};
  return {};
}

}  // namespace

double segment_box_distance_sq(const Eigen::Vector3d& a_W, const Eigen::Vector3d& b_W,
                               const Eigen::Vector3d& lo_W, const Eigen::Vector3d& hi_W) {
  const Eigen::Vector3d d = b_W - a_W;
  auto excess = [&](int i, double t) {
    const double p = a_W[i] + t * d[i];
    return p < lo_W[i] ? p - lo_W[i] : (p > hi_W[i] ? p - hi_W[i] : 0.0);
  };
  auto value = [&](double t) {
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) sum += excess(i, t) * excess(i, t);
    return sum;
  };
  // f(t) = value(t) is convex and C1; half its derivative, non-decreasing, piecewise linear
  // with breakpoints where a coordinate crosses a face plane.
  auto slope = [&](double t) {
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) sum += d[i] * excess(i, t);
    return sum;
  };
  const double s0 = slope(0.0);
  if (s0 >= 0.0) return value(0.0);
  const double s1 = slope(1.0);
  if (s1 <= 0.0) return value(1.0);
  // Shrink [t_lo, t_hi] (slope <= 0 at t_lo, > 0 at t_hi) over the breakpoints: afterwards
  // none lies strictly inside, so the slope is linear there and its root is interpolated.
  double t_lo = 0.0, t_hi = 1.0, s_lo = s0, s_hi = s1;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) continue;
    for (const double face : {lo_W[i], hi_W[i]}) {
      const double t = (face - a_W[i]) / d[i];
      if (!(t > t_lo && t < t_hi)) continue;
      const double s = slope(t);
      if (s <= 0.0) {
        t_lo = t;
        s_lo = s;
      } else {
        t_hi = t;
        s_hi = s;
      }
    }
  }
  const double t = t_lo + (t_hi - t_lo) * (-s_lo / (s_hi - s_lo));
  return value(std::clamp(t, t_lo, t_hi));
}

bool capsule_meets_voxel(const VoxelGrid& map, const Capsule& capsule, double margin_m,
                         const Eigen::Vector3i& ijk) {
  const double radius = capsule.radius_m + margin_m;
  if (!(radius >= 0.0)) return false;
  const Eigen::Vector3d lo = map.origin_W() + ijk.cast<double>() * map.resolution_m();
  const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(map.resolution_m());
  return segment_box_distance_sq(capsule.a_W, capsule.b_W, lo, hi) <= radius * radius;
}

bool capsule_leaves_grid(const VoxelGrid& map, const Capsule& capsule, double margin_m) {
  return leaves_grid(map, make_segment(capsule, margin_m));
}

ConfigCheck capsules_status(const VoxelGrid& map, const Capsule* capsules,
                            const ArmMapCheckConfig& config) {
  return block_search(map, capsules, config.margin_m, NoSummary{});
}

ConfigCheck capsules_status_reference(const VoxelGrid& map, const Capsule* capsules,
                                      const ArmMapCheckConfig& config) {
  bool leaves = false;
  std::int64_t unknown = ConfigCheck::kNone;
  for (int c = 0; c < kNumArmCapsules; ++c) {
    if (!is_counted(c)) continue;
    const Segment s = make_segment(capsules[c], config.margin_m);
    leaves = leaves || leaves_grid(map, s);
    Eigen::Vector3i lo, hi;
    if (!voxel_range(map, s, &lo, &hi)) continue;
    for (int k = lo.z(); k <= hi.z(); ++k)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int i = lo.x(); i <= hi.x(); ++i) {
          const std::uint8_t state = map.state(i, j, k);
          if (state == VoxelGrid::kFree) continue;
          const Eigen::Vector3d voxel_lo =
              map.origin_W() + Eigen::Vector3d(i, j, k) * map.resolution_m();
          const Eigen::Vector3d voxel_hi = voxel_lo + Eigen::Vector3d::Constant(map.resolution_m());
          if (segment_box_distance_sq(s.a, s.b, voxel_lo, voxel_hi) > s.radius_sq) continue;
          const auto index = static_cast<std::int64_t>(map.index(i, j, k));
          if (state == VoxelGrid::kOccupied) return {ConfigStatus::kCollision, index};
          if (unknown == ConfigCheck::kNone) unknown = index;
        }
  }
  if (leaves) return {ConfigStatus::kUnknown, ConfigCheck::kOutsideGrid};
  if (unknown != ConfigCheck::kNone) return {ConfigStatus::kUnknown, unknown};
  return {};
}

ConfigCheck config_status(const VoxelGrid& map, const RobotConfig& robot, const Pose& X_FS,
                          const JointVector& q_rad, const ArmMapCheckConfig& config) {
  Capsule capsules[kNumArmCapsules];
  arm_capsules(robot, X_FS, q_rad, capsules);
  return capsules_status(map, capsules, config);
}

std::size_t met_voxels(const VoxelGrid& map, const Capsule* capsules, double margin_m,
                       std::uint8_t state, std::size_t capacity, std::uint32_t* out) {
  Segment segs[kNumArmCapsules];
  const int n = counted_segments(capsules, margin_m, segs);
  std::size_t count = 0;
  for_each_met_voxel(map, segs, n, state, [&](std::size_t index) {
    if (count < capacity) out[count] = static_cast<std::uint32_t>(index);
    ++count;
  });
  return count;
}

std::size_t free_body_region(VoxelGrid* map, const Capsule* capsules, double margin_m) {
  Segment segs[kNumArmCapsules];
  const int n = counted_segments(capsules, margin_m, segs);
  std::uint8_t* states = map->mutable_states().data();
  std::size_t changed = 0;
  // Freeing a visited voxel changes no later decision: each voxel is visited once.
  for_each_met_voxel(*map, segs, n, VoxelGrid::kUnknown, [&](std::size_t index) {
    states[index] = VoxelGrid::kFree;
    ++changed;
  });
  return changed;
}

// ---------------------------------------------------------------------------------------------
// ArmMapChecker

ArmMapChecker::ArmMapChecker(const VoxelGrid& map, const ArmMapCheckConfig& config,
                             Parallelism parallelism)
    : map_(&map), config_(config) {
  if (!(config.margin_m >= 0.0) || !std::isfinite(config.margin_m)) {
    throw std::invalid_argument("ArmMapChecker: margin_m must be finite and >= 0, got " +
                                std::to_string(config.margin_m));
  }
  const Eigen::Vector3i& dims = map.dims();
  for (int a = 0; a < 3; ++a) {
    brick_dims_[a] = (dims[a] + kBrick - 1) / kBrick;
    super_dims_[a] = (brick_dims_[a] + kSuper - 1) / kSuper;
  }
  brick_flags_.assign(static_cast<std::size_t>(brick_dims_.prod()), 0);
  super_flags_.assign(static_cast<std::size_t>(super_dims_.prod()), 0);
  refresh(parallelism);
}

void ArmMapChecker::refresh(Parallelism parallelism) {
  const VoxelGrid& map = *map_;
  const Eigen::Vector3i& dims = map.dims();
  const std::uint8_t* states = map.states().data();
  const auto bx = static_cast<std::size_t>(brick_dims_.x());
  const auto bxy = bx * static_cast<std::size_t>(brick_dims_.y());
  // One task per brick layer: the layers write disjoint bricks.
  parallel_for(static_cast<std::size_t>(brick_dims_.z()), parallelism, [&](std::size_t bk) {
    std::uint8_t* layer = brick_flags_.data() + bk * bxy;
    std::fill(layer, layer + bxy, std::uint8_t{0});
    const int k_end = std::min(dims.z(), static_cast<int>(bk + 1) * kBrick);
    for (int k = static_cast<int>(bk) * kBrick; k < k_end; ++k)
      for (int j = 0; j < dims.y(); ++j) {
        std::uint8_t* brick_row = layer + static_cast<std::size_t>(j / kBrick) * bx;
        const std::uint8_t* row = states + map.index(0, j, k);
        for (int i = 0; i < dims.x(); i += kBrick) {
          const int end = std::min(dims.x(), i + kBrick);
          std::uint8_t bits = 0;
          for (int ii = i; ii < end; ++ii) bits |= state_bit(row[ii]);
          brick_row[i / kBrick] |= bits;
        }
      }
  });
  std::fill(super_flags_.begin(), super_flags_.end(), std::uint8_t{0});
  const auto sx = static_cast<std::size_t>(super_dims_.x());
  const auto sxy = sx * static_cast<std::size_t>(super_dims_.y());
  for (int bk = 0; bk < brick_dims_.z(); ++bk)
    for (int bj = 0; bj < brick_dims_.y(); ++bj)
      for (int bi = 0; bi < brick_dims_.x(); ++bi) {
        super_flags_[static_cast<std::size_t>(bi / kSuper) + sx * (bj / kSuper) +
                     sxy * (bk / kSuper)] |= brick_flags_[bi + bx * bj + bxy * bk];
      }
}

ConfigCheck ArmMapChecker::check(const RobotConfig& robot, const Pose& X_FS,
                                 const JointVector& q_rad) const {
  Capsule capsules[kNumArmCapsules];
  arm_capsules(robot, X_FS, q_rad, capsules);
  return check(capsules);
}

ConfigCheck ArmMapChecker::check(const Capsule* capsules) const {
  const Summary summary{brick_flags_.data(),
                        super_flags_.data(),
                        static_cast<std::size_t>(brick_dims_.x()),
                        static_cast<std::size_t>(brick_dims_.x()) * brick_dims_.y(),
                        static_cast<std::size_t>(super_dims_.x()),
                        static_cast<std::size_t>(super_dims_.x()) * super_dims_.y()};
  return block_search(*map_, capsules, config_.margin_m, summary);
}

}  // namespace insitu
