#include "kernels/view_votes.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "kernels/multiversion.h"
#include "kernels/view_occluders.h"
#include "kernels/view_pattern_table.h"
#include "kernels/view_walks.h"

// The vote kernel's pieces: the orientation pattern table (kernels/view_pattern_table.h), the
// occluder bricks (view_occluders.h), the segments and their walks (view_walks.h); this file
// holds the exact vote accumulation and ViewVoter.

namespace insitu {

namespace detail {

struct ViewVoterScratch {
  // The map's occluders, rebuilt by every vote().
  OccluderBricks occluders;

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
};

}  // namespace detail

namespace {

using namespace detail;  // the kernel's internal pieces (kernels/view_*.h)
using Scratch = detail::ViewVoterScratch;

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
  build_occluders(map, config.unknown_occludes, parallelism_, &sc.occluders);
  build_brick_sums(&sc.occluders);
  const OccluderBricks& bricks = sc.occluders;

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
            !((bricks.brick_mask[bricks.brick_index(pw.ve[0] >> kBrickShift,
                                                    pw.ve[1] >> kBrickShift,
                                                    pw.ve[2] >> kBrickShift)] >>
               brick_bit(pw.ve[0], pw.ve[1], pw.ve[2])) &
              1u);
        if (reachable) {
          const int toward[3] = {space.centre_W()[0] > px[jp] ? 1 : -1,
                                 space.centre_W()[1] > py[jp] ? 1 : -1,
                                 space.centre_W()[2] > pz[jp] ? 1 : -1};
          position_box(bricks, pw.ve, toward, pw.box_lo, pw.box_hi);
          const double p_W[3] = {px[jp], py[jp], pz[jp]};
          set_up_segments(bricks, config.unknown_occludes, cand.size(), cand.data(), position_W,
                          p_W, origin_W, inv_res, config.occlusion_start_m, pw, tk.segments);
#if defined(INSITU_VECTOR_WALK)
          if (vector_walk)
            walk_segments_avx512(bricks, tk.segments, cand.size(), tk.clear.data());
          else
#endif
            walk_segments(bricks, tk.segments, cand.size(), tk.clear.data());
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

}  // namespace insitu
