#include "kernels/voxel_raycast.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

namespace insitu {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Rays are processed in blocks of consecutive rays (two image rows at 256 px: neighbouring
// rays touch neighbouring voxels, so a block stays in cache); task t takes blocks t, t + T, ...
// which balances near and far parts of the image between tasks.
constexpr std::size_t kRaysPerBlock = 512;

// One ray of the reference, clipped to the grid, ready to walk: parameters t are metres along
// the unit direction from origin_W.
struct RayWalk {
  Eigen::Vector3i voxel;    // first voxel inside the grid
  int step[3];              // -1, 0, +1 per axis
  double t_max[3];          // t at which the ray crosses the next voxel boundary on each axis
  double t_delta[3];        // t between two boundaries on each axis
  double t_last;            // walk while the next boundary is before this
  bool free_last;           // the ray ends outside the grid: its last grid voxel is passed too
};

// Reference traversal (Amanatides & Woo): clips ray origin_W -> end_W to the grid and sets up
// the DDA. Returns false if the ray frees nothing (misses the grid, zero length, not finite).
bool set_up_walk(const VoxelGrid& grid, const Eigen::Vector3d& o, const Eigen::Vector3d& end,
                 RayWalk* walk) {
  const Eigen::Vector3d d = end - o;
  const double length = d.norm();
  if (!(length > 0.0) || !std::isfinite(length)) return false;
  const Eigen::Vector3d u = d / length;
  const Eigen::Vector3d b0 = grid.origin_W();
  const Eigen::Vector3d b1 = grid.box_W().max;
  const double res = grid.resolution_m();

  // Slab clipping against the grid box [b0, b1).
  double t_in = 0.0;
  double t_out = kInf;
  for (int a = 0; a < 3; ++a) {
    if (u[a] != 0.0) {
      const double t1 = (b0[a] - o[a]) / u[a];
      const double t2 = (b1[a] - o[a]) / u[a];
      t_in = std::max(t_in, std::min(t1, t2));
      t_out = std::min(t_out, std::max(t1, t2));
    } else if (!(o[a] >= b0[a] && o[a] < b1[a])) {
      return false;  // parallel to this slab and outside it
    }
  }
  const bool end_in_grid = grid.contains(grid.voxel_of(end));
  walk->free_last = !end_in_grid;
  walk->t_last = end_in_grid ? length : std::min(length, t_out);
  if (!(t_in < walk->t_last)) return false;

  const Eigen::Vector3d p_in = o + t_in * u;
  for (int a = 0; a < 3; ++a) {
    // p_in is on the box or inside; rounding may put it one voxel out.
    const double v = std::floor((p_in[a] - b0[a]) / res);
    walk->voxel[a] = static_cast<int>(std::clamp(v, 0.0, grid.dims()[a] - 1.0));
    if (u[a] > 0.0) {
      walk->step[a] = 1;
      walk->t_max[a] = (b0[a] + (walk->voxel[a] + 1) * res - o[a]) / u[a];
      walk->t_delta[a] = res / u[a];
    } else if (u[a] < 0.0) {
      walk->step[a] = -1;
      walk->t_max[a] = (b0[a] + walk->voxel[a] * res - o[a]) / u[a];
      walk->t_delta[a] = -res / u[a];
    } else {
      walk->step[a] = 0;
      walk->t_max[a] = kInf;
      walk->t_delta[a] = kInf;
    }
  }
  return true;
}

// The axis of the nearest boundary; ties go as in OctoMap's computeRayKeys.
inline int next_axis(const double t_max[3]) {
  if (t_max[0] < t_max[1]) return t_max[0] < t_max[2] ? 0 : 2;
  return t_max[1] < t_max[2] ? 1 : 2;
}

// Free pass of the optimised kernel. Several tasks may store to the same byte; every store of
// this pass writes kFree, so the outcome is order-independent, and atomic_ref (a plain byte
// move on x86) makes the concurrent accesses well defined.
//
// mark_free() loads first and stores only on a change. Near the scanner every ray of every task
// crosses the same few voxels: loading keeps those cache lines shared between cores instead of
// bouncing them with every store. Farther out, a voxel is crossed by the rays of neighbouring
// pixels, which are in the same block and so the same task, and a plain store (store_free(),
// kLatestScanWins only) is cheaper than load, compare and branch.
template <OccupiedPolicy kPolicy>
inline void mark_free(std::uint8_t* states, std::int64_t index) {
  std::atomic_ref<std::uint8_t> state(states[index]);
  const std::uint8_t old = state.load(std::memory_order_relaxed);
  const bool change = kPolicy == OccupiedPolicy::kLatestScanWins ? old != VoxelGrid::kFree
                                                                 : old == VoxelGrid::kUnknown;
  if (change) state.store(VoxelGrid::kFree, std::memory_order_relaxed);
}

template <OccupiedPolicy kPolicy>
inline void store_free(std::uint8_t* states, std::int64_t index) {
  if constexpr (kPolicy == OccupiedPolicy::kLatestScanWins)
    std::atomic_ref<std::uint8_t>(states[index]).store(VoxelGrid::kFree, std::memory_order_relaxed);
  else
    mark_free<kPolicy>(states, index);
}

// Slices from the ray's start marked with mark_free(): the first 16 voxels (32 cm at 2 cm), where
// a voxel is crossed by the rays of many blocks, hence of every task.
constexpr int kSharedSlices = 16;

// clamp(floor(v), 0, hi) for finite v: truncation differs from floor only on (-1, 0), which
// the clamp maps to 0 either way.
inline int cell(double v, int hi) {
  const double c = std::min(std::max(v, 0.0), static_cast<double>(hi));
  return static_cast<int>(c);
}

// The optimised traversal walks the ray's major axis (largest |direction| component) one
// voxel slice at a time. Within a slice each minor coordinate crosses at most one voxel
// boundary (|slope| <= 1), so the ray passes the slice's entry voxel, its exit voxel, and when
// both minor coordinates change one voxel between them, whichever boundary comes first. The
// loop has no data-dependent branch, unlike Amanatides-Woo's choice of the next axis at every
// voxel (the reference), and visits the same voxels: the set of voxels the segment passes
// through. The two can only differ for a ray running through a voxel edge or corner to within
// rounding, where either answer is a traversal of that ray.
//
// Coordinates are in voxel units, P = (p_W - origin_W) / res, the grid being [0, dims).
template <OccupiedPolicy kPolicy>
void free_pass(std::size_t begin, std::size_t end, const Eigen::Vector3d& origin_W,
               const Eigen::Vector3d* end_W, VoxelGrid& grid) {
  std::uint8_t* states = grid.mutable_states().data();
  const double res = grid.resolution_m();
  const Eigen::Vector3d b0 = grid.origin_W();
  const Eigen::Vector3i dims = grid.dims();
  const std::int64_t stride[3] = {1, static_cast<std::int64_t>(grid.stride_y()),
                                  static_cast<std::int64_t>(grid.stride_z())};
  const Eigen::Vector3d o = (origin_W - b0) / res;

  for (std::size_t r = begin; r < end; ++r) {
    const Eigen::Vector3d e = (end_W[r] - b0) / res;
    const Eigen::Vector3d d = e - o;
    if (!d.allFinite() || d.isZero(0.0)) continue;

    // Clip lambda in [0, 1] (o + lambda d) to the grid box.
    double lambda_in = 0.0;
    double lambda_out = kInf;
    bool misses = false;
    for (int a = 0; a < 3; ++a) {
      if (d[a] != 0.0) {
        const double l1 = -o[a] / d[a];
        const double l2 = (dims[a] - o[a]) / d[a];
        lambda_in = std::max(lambda_in, std::min(l1, l2));
        lambda_out = std::min(lambda_out, std::max(l1, l2));
      } else {
        misses |= !(o[a] >= 0.0 && o[a] < dims[a]);
      }
    }
    const Eigen::Vector3i end_voxel = grid.voxel_of(end_W[r]);
    const bool end_in_grid = grid.contains(end_voxel);
    const double lambda_last = end_in_grid ? 1.0 : std::min(1.0, lambda_out);
    if (misses || !(lambda_in < lambda_last)) continue;

    int m = 0;
    if (std::abs(d[1]) > std::abs(d[m])) m = 1;
    if (std::abs(d[2]) > std::abs(d[m])) m = 2;
    const int a1 = m == 0 ? 1 : 0;
    const int a2 = m == 2 ? 1 : 2;
    const double slope1 = d[a1] / d[m];
    const double slope2 = d[a2] / d[m];
    const double abs_slope1 = std::abs(slope1);
    const double abs_slope2 = std::abs(slope2);
    const int step = d[m] > 0.0 ? 1 : -1;
    const int hi_m = dims[m] - 1, hi1 = dims[a1] - 1, hi2 = dims[a2] - 1;
    const std::int64_t stride_m = stride[m], stride1 = stride[a1], stride2 = stride[a2];

    const Eigen::Vector3d p_in = o + lambda_in * d;
    // Scalars rather than p_in[a1] etc., which the compiler reloads from memory every slice.
    const double in_m = p_in[m], in1 = p_in[a1], in2 = p_in[a2];
    const double last_m = o[m] + lambda_last * d[m];
    int c = cell(in_m, hi_m);
    const int c_last = end_in_grid ? end_voxel[m] : cell(last_m, hi_m);
    const int slices = std::max(1, (c_last - c) * step + 1);

    double y = in1, z = in2;
    int j = cell(y, hi1), k = cell(z, hi2);
    // Voxels of slice c from entry (j, k) at (y, z) to exit (j2, k2).
    auto slice_voxels = [&](int j2, int k2, std::int64_t* entry, std::int64_t* middle,
                            std::int64_t* exit) {
      const double to_boundary1 = std::abs(std::max(j, j2) - y);
      const double to_boundary2 = std::abs(std::max(k, k2) - z);
      const bool first1 = to_boundary1 * abs_slope2 < to_boundary2 * abs_slope1;
      const std::int64_t base = c * stride_m;
      *entry = base + j * stride1 + k * stride2;
      *exit = base + j2 * stride1 + k2 * stride2;
      *middle = first1 ? base + j2 * stride1 + k * stride2 : base + j * stride1 + k2 * stride2;
    };
    // The major coordinate of the boundary that ends slice c, relative to the entry point.
    double boundary = (step > 0 ? c + 1 : c) - in_m;
    for (int i = 0; i + 1 < slices; ++i) {
      const double y2 = in1 + boundary * slope1;
      const double z2 = in2 + boundary * slope2;
      const int j2 = cell(y2, hi1), k2 = cell(z2, hi2);
      std::int64_t entry, middle, exit;
      slice_voxels(j2, k2, &entry, &middle, &exit);
      if (i < kSharedSlices) {
        mark_free<kPolicy>(states, entry);
        mark_free<kPolicy>(states, middle);
        mark_free<kPolicy>(states, exit);
      } else {
        store_free<kPolicy>(states, entry);
        store_free<kPolicy>(states, middle);
        store_free<kPolicy>(states, exit);
      }
      c += step;
      boundary += step;
      y = y2, z = z2, j = j2, k = k2;
    }
    // The last slice ends at the end voxel (not passed) or where the ray leaves the grid.
    std::int64_t entry, middle, exit;
    if (end_in_grid) {
      slice_voxels(end_voxel[a1], end_voxel[a2], &entry, &middle, &exit);
      if (entry != exit) mark_free<kPolicy>(states, entry);
      if (middle != exit) mark_free<kPolicy>(states, middle);
    } else {
      slice_voxels(cell(in1 + (last_m - in_m) * slope1, hi1),
                   cell(in2 + (last_m - in_m) * slope2, hi2), &entry, &middle, &exit);
      mark_free<kPolicy>(states, entry);
      mark_free<kPolicy>(states, middle);
      mark_free<kPolicy>(states, exit);
    }
  }
}

void hit_pass(std::size_t begin, std::size_t end, const Eigen::Vector3d* end_W,
              const std::uint8_t* end_is_hit, VoxelGrid& grid) {
  std::uint8_t* states = grid.mutable_states().data();
  for (std::size_t r = begin; r < end; ++r) {
    if (!end_is_hit[r]) continue;
    const Eigen::Vector3i v = grid.voxel_of(end_W[r]);
    if (!grid.contains(v)) continue;
    std::atomic_ref<std::uint8_t> state(states[grid.index(v)]);
    if (state.load(std::memory_order_relaxed) != VoxelGrid::kOccupied)
      state.store(VoxelGrid::kOccupied, std::memory_order_relaxed);
  }
}

// Runs fn(begin, end) over the blocks of [0, n), interleaved over parallelism.threads tasks.
template <class Fn>
void for_ray_blocks(std::size_t n, Parallelism parallelism, Fn&& fn) {
  const std::size_t blocks = (n + kRaysPerBlock - 1) / kRaysPerBlock;
  const std::size_t tasks = std::clamp<std::size_t>(static_cast<std::size_t>(
                                                        std::max(1, parallelism.threads)),
                                                    1, std::max<std::size_t>(blocks, 1));
  parallel_chunks(tasks, tasks, parallelism, [&](std::size_t task, std::size_t, std::size_t) {
    for (std::size_t b = task; b < blocks; b += tasks)
      fn(b * kRaysPerBlock, std::min(n, (b + 1) * kRaysPerBlock));
  });
}

}  // namespace

void integrate_rays(std::size_t n, const Eigen::Vector3d& origin_W, const Eigen::Vector3d* end_W,
                    const std::uint8_t* end_is_hit, OccupiedPolicy policy, Parallelism parallelism,
                    VoxelGrid& grid) {
  if (n == 0 || grid.size() == 0) return;
  if (origin_W.allFinite()) {
    for_ray_blocks(n, parallelism, [&](std::size_t begin, std::size_t end) {
      if (policy == OccupiedPolicy::kLatestScanWins)
        free_pass<OccupiedPolicy::kLatestScanWins>(begin, end, origin_W, end_W, grid);
      else
        free_pass<OccupiedPolicy::kKeepOccupied>(begin, end, origin_W, end_W, grid);
    });
  }
  // Hits after all frees: a voxel both passed and hit in this scan ends occupied.
  for_ray_blocks(n, parallelism, [&](std::size_t begin, std::size_t end) {
    hit_pass(begin, end, end_W, end_is_hit, grid);
  });
}

void integrate_rays_reference(std::size_t n, const Eigen::Vector3d& origin_W,
                              const Eigen::Vector3d* end_W, const std::uint8_t* end_is_hit,
                              OccupiedPolicy policy, VoxelGrid& grid) {
  auto states = grid.mutable_states();
  auto pass = [&](const Eigen::Vector3i& v) {
    std::uint8_t& s = states[grid.index(v)];
    if (policy == OccupiedPolicy::kLatestScanWins || s == VoxelGrid::kUnknown)
      s = VoxelGrid::kFree;
  };
  for (std::size_t r = 0; r < n && origin_W.allFinite(); ++r) {
    RayWalk w;
    if (!set_up_walk(grid, origin_W, end_W[r], &w)) continue;
    Eigen::Vector3i v = w.voxel;
    bool inside = true;
    while (true) {
      const int a = next_axis(w.t_max);
      if (!(w.t_max[a] < w.t_last)) break;
      pass(v);
      v[a] += w.step[a];
      if (!grid.contains(v)) {
        inside = false;
        break;
      }
      w.t_max[a] += w.t_delta[a];
    }
    if (w.free_last && inside) pass(v);
  }
  for (std::size_t r = 0; r < n; ++r) {
    if (!end_is_hit[r]) continue;
    const Eigen::Vector3i v = grid.voxel_of(end_W[r]);
    if (grid.contains(v)) states[grid.index(v)] = VoxelGrid::kOccupied;
  }
}

}  // namespace insitu
