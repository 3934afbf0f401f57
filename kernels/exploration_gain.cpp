#include "kernels/exploration_gain.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace insitu {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The scratch form summarises the map in a pyramid of aligned cubes of 8, 16, 32 and 64 voxels
// a side: per cube the OR of (1 << state) over its voxels, so a cube is homogeneous when that is
// a single bit. A ray in a homogeneous cube jumps to where it leaves the largest one around it.
// Not smaller cubes: a jump's steps depend on one another through a load and a branch, while
// the slices of the voxel walk overlap in the processor, so a jump costs about as much as three
// slices (measured on the benchmark's map: 4^3 cubes were 10 % slower overall than 8^3).
constexpr int kMinCubeShift = 3;
constexpr int kNumCubeLevels = 4;
static_assert(kNumCubeLevels == ExplorationGain::kNumCubeLevels);
constexpr std::uint8_t kAllUnknown = 1u << VoxelGrid::kUnknown;
constexpr std::uint8_t kAllFree = 1u << VoxelGrid::kFree;
constexpr std::uint8_t kAllOccupied = 1u << VoxelGrid::kOccupied;
// The listed voxels are grouped by aligned blocks of 8^3 voxels for culling.
constexpr int kGroupShift = 3;

// A ray's voxels are counted, not multiplied: unknown adds 1, occupied adds kOccupiedCount,
// which no count of unknown voxels inside a grid of < 2^31 voxels reaches (a ray passes fewer
// than 3 * 2^31 of them). Index 3 is not a state; it reads as occupied.
constexpr std::uint64_t kOccupiedCount = std::uint64_t{1} << 40;
constexpr std::uint64_t kCountOf[4] = {1, 0, kOccupiedCount, kOccupiedCount};
constexpr std::uint64_t kOccluded = std::numeric_limits<std::uint64_t>::max();

// Poses go to tasks in blocks of 8 consecutive ones (one cache line of `gain`), block b to task
// b mod tasks, which balances near and far poses between tasks.
constexpr std::size_t kPosesPerBlock = 8;
// exploration_gain() decodes the listed voxels into stack chunks of this many.
constexpr std::size_t kVoxelsPerChunk = 256;

// (1 - p)^k. Below the table size by repeated multiplication: the very products the reference
// forms voxel by voxel, so the two agree to the bit on every ray they traverse alike.
class Transmittance {
 public:
  explicit Transmittance(double prior_occupancy) : q_(1.0 - prior_occupancy) {
    table_[0] = 1.0;
    for (std::size_t k = 1; k < table_.size(); ++k) table_[k] = table_[k - 1] * q_;
  }
  double operator()(std::uint64_t unknown) const {
    return unknown < table_.size() ? table_[unknown] : std::pow(q_, static_cast<double>(unknown));
  }

 private:
  double q_;
  std::array<double, 1024> table_;
};

// clamp(floor(v), 0, hi) for finite v: truncation differs from floor only on (-1, 0), which
// the clamp maps to 0 either way.
inline int cell(double v, int hi) {
  return static_cast<int>(std::min(std::max(v, 0.0), static_cast<double>(hi)));
}

// x clamped to the closed range between a and b (either order).
inline int between(int x, int a, int b) { return std::clamp(x, std::min(a, b), std::max(a, b)); }

struct MapView {
  const std::uint8_t* states = nullptr;
  int dims[3] = {0, 0, 0};
  std::int64_t stride[3] = {0, 0, 0};
  // The cube pyramid, level l of cubes of 8 << l voxels a side (unknown_before<true> only).
  const std::uint8_t* cubes[kNumCubeLevels] = {};
  std::int64_t cube_stride[kNumCubeLevels][3] = {};
};

// Cubes of level l per axis over n voxels.
inline int cubes_along(int n, int level) {
  const int shift = kMinCubeShift + level;
  return (n + (1 << shift) - 1) >> shift;
}

MapView view_of(const VoxelGrid& map, const std::vector<std::uint8_t>* cubes, int levels) {
  MapView view;
  view.states = map.states().data();
  for (int a = 0; a < 3; ++a) view.dims[a] = map.dims()[a];
  view.stride[0] = 1;
  view.stride[1] = static_cast<std::int64_t>(map.stride_y());
  view.stride[2] = static_cast<std::int64_t>(map.stride_z());
  for (int l = 0; l < levels; ++l) {
    view.cubes[l] = cubes[l].data();
    const std::int64_t nx = cubes_along(view.dims[0], l), ny = cubes_along(view.dims[1], l);
    view.cube_stride[l][0] = 1;
    view.cube_stride[l][1] = nx;
    view.cube_stride[l][2] = nx * ny;
  }
  return view;
}

// The number of unknown voxels before voxel v on the segment from o to v's centre (both in
// voxel units, (p_W - origin_W) / res; v inside the grid, o anywhere finite), counting the
// voxels outside the grid as unknown; kOccluded if one of them is occupied.
//
// The part outside the grid is counted, not walked: the voxels a segment passes form a chain
// that is monotone along each axis, so the number of chain voxels from voxel a up to (not
// including) voxel b is their L1 distance. Inside, the walk goes along the major axis (largest
// |direction|) one voxel slice at a time, as integrate_rays() does: within a slice each minor
// coordinate crosses at most one boundary, so the ray passes the slice's entry voxel, its exit
// voxel and, when both minor coordinates change, one voxel between them; the counts of all three
// are added with masks rather than branches. With the cube pyramid, a slice entry voxel u in a
// homogeneous cube C (the largest around u) ends the walk if v is in C too (the rest of the
// chain lies in C: L1(v - u) more unknown voxels if C is unknown, none if free), and otherwise
// jumps to the first voxel past C, adding C's part of the chain (again an L1 distance) when C
// is unknown; an occupied C occludes v.
template <bool kPyramid>
std::uint64_t unknown_before(const MapView& map, const double o_in[3], const int v_in[3]) {
  double d_in[3];
  for (int a = 0; a < 3; ++a) d_in[a] = (v_in[a] + 0.5) - o_in[a];
  // Where the segment enters the grid: lambda in [0, 1) along o + lambda d (v is inside).
  double lambda_in = 0.0;
  for (int a = 0; a < 3; ++a) {
    if (d_in[a] == 0.0 || (o_in[a] >= 0.0 && o_in[a] < map.dims[a])) continue;
    const double l1 = -o_in[a] / d_in[a];
    const double l2 = (map.dims[a] - o_in[a]) / d_in[a];
    lambda_in = std::max(lambda_in, std::min(l1, l2));
  }
  int m = 0;
  if (std::abs(d_in[1]) > std::abs(d_in[m])) m = 1;
  if (std::abs(d_in[2]) > std::abs(d_in[m])) m = 2;
  const int axis_of[3] = {m, m == 0 ? 1 : 0, m == 2 ? 1 : 2};

  // Everything below in the permuted order (major, minor 1, minor 2).
  double o[3], d[3], p[3];
  int v[3], dims[3];
  std::int64_t stride[3];
  std::uint64_t outside = 0;
  for (int i = 0; i < 3; ++i) {
    const int a = axis_of[i];
    o[i] = o_in[a];
    d[i] = d_in[a];
    v[i] = v_in[a];
    dims[i] = map.dims[a];
    stride[i] = map.stride[a];
    p[i] = o[i] + lambda_in * d[i];
    const double origin_cell = std::clamp(std::floor(o[i]), -1099511627776.0, 1099511627776.0);
    outside += static_cast<std::uint64_t>(
        std::abs(static_cast<std::int64_t>(cell(p[i], dims[i] - 1)) -
                 static_cast<std::int64_t>(origin_cell)));
  }
  const std::uint8_t* states = map.states;
  const int step = d[0] > 0.0 ? 1 : -1;
  const double slope1 = d[1] / d[0];
  const double slope2 = d[2] / d[0];
  const double abs_slope1 = std::abs(slope1);
  const double abs_slope2 = std::abs(slope2);
  const int hi1 = dims[1] - 1, hi2 = dims[2] - 1;

  int c = cell(p[0], dims[0] - 1), j = cell(p[1], hi1), k = cell(p[2], hi2);
  // The walk restarts from (in_m, in1, in2), the point where it entered voxel (c, j, k);
  // `boundary` is the major coordinate of the slice's far boundary relative to in_m.
  double in_m = p[0], in1 = p[1], in2 = p[2];
  double y = in1, z = in2;
  double boundary = (step > 0 ? c + 1 : c) - in_m;
  std::uint64_t count = 0;

  auto middle_of = [&](std::int64_t base, int j2, int k2) {
    const double to_boundary1 = std::abs(std::max(j, j2) - y);
    const double to_boundary2 = std::abs(std::max(k, k2) - z);
    const bool first1 = to_boundary1 * abs_slope2 < to_boundary2 * abs_slope1;
    return first1 ? base + j2 * stride[1] + k * stride[2] : base + j * stride[1] + k2 * stride[2];
  };
  std::int64_t cube_stride[kNumCubeLevels][3];
  double inv_d[3];
  if constexpr (kPyramid) {
    for (int l = 0; l < kNumCubeLevels; ++l)
      for (int i = 0; i < 3; ++i) cube_stride[l][i] = map.cube_stride[l][axis_of[i]];
    // +inf where d[i] == 0 (d[i] is then +0.0): that axis is never the exit axis.
    for (int i = 0; i < 3; ++i) inv_d[i] = 1.0 / d[i];
  }

  while ((v[0] - c) * step > 0) {
    if constexpr (kPyramid) {
      // The largest homogeneous cube around (c, j, k), if any. The cubes inside a homogeneous
      // cube are homogeneous (in the same state), so the homogeneous levels are a prefix and
      // counting them gives the largest, with independent loads.
      auto cube = [&](int l) {
        const int sh = kMinCubeShift + l;
        return map.cubes[l][(c >> sh) * cube_stride[l][0] + (j >> sh) * cube_stride[l][1] +
                            (k >> sh) * cube_stride[l][2]];
      };
      const std::uint8_t bits = cube(0);
      if (bits == kAllUnknown || bits == kAllFree || bits == kAllOccupied) {
        if (bits == kAllOccupied) return kOccluded;
        int levels = 1;
        for (int l = 1; l < kNumCubeLevels; ++l) levels += cube(l) == bits;
        const int shift = kMinCubeShift + levels - 1;
        const bool unknown = bits == kAllUnknown;
        if ((((v[0] ^ c) | (v[1] ^ j) | (v[2] ^ k)) >> shift) == 0) {
          if (unknown)
            count += static_cast<std::uint64_t>(std::abs(v[0] - c) + std::abs(v[1] - j) +
                                                std::abs(v[2] - k));
          return count + outside;
        }
        // Leave the cube through the face the ray meets first.
        const int cur[3] = {c, j, k};
        double lambda = kInf;
        int exit_axis = 0, exit_face = 0;
        for (int i = 0; i < 3; ++i) {
          const int lo = (cur[i] >> shift) << shift;
          const int face = d[i] >= 0.0 ? std::min(lo + (1 << shift), dims[i]) : lo;
          const double l = (face - o[i]) * inv_d[i];
          if (l < lambda) lambda = l, exit_axis = i, exit_face = face;
        }
        double q[3];
        int next[3];
        for (int i = 0; i < 3; ++i) {
          q[i] = i == exit_axis ? exit_face : o[i] + lambda * d[i];
          const int n = i == exit_axis ? (d[i] > 0.0 ? exit_face : exit_face - 1)
                                       : cell(q[i], dims[i] - 1);
          next[i] = between(n, cur[i], v[i]);  // rounding never walks back nor past v
        }
        // A tie settled by rounding may keep the walk in the cube: walk it voxel by voxel.
        if (((next[0] ^ c) | (next[1] ^ j) | (next[2] ^ k)) >> shift) {
          if (unknown)
            count += static_cast<std::uint64_t>(std::abs(next[0] - c) + std::abs(next[1] - j) +
                                                std::abs(next[2] - k));
          c = next[0], j = next[1], k = next[2];
          in_m = q[0], in1 = q[1], in2 = q[2];
          y = in1, z = in2;
          boundary = (step > 0 ? c + 1 : c) - in_m;
          continue;
        }
      }
    }
    const double y2 = in1 + boundary * slope1;
    const double z2 = in2 + boundary * slope2;
    const int j2 = cell(y2, hi1);
    const int k2 = cell(z2, hi2);
    const std::int64_t base = c * stride[0];
    const std::int64_t entry = base + j * stride[1] + k * stride[2];
    const std::int64_t exit = base + j2 * stride[1] + k2 * stride[2];
    const std::uint64_t change1 = j2 != j, change2 = k2 != k;
    count += kCountOf[states[entry] & 3] + (change1 | change2) * kCountOf[states[exit] & 3] +
             (change1 & change2) * kCountOf[states[middle_of(base, j2, k2)] & 3];
    if (count >= kOccupiedCount) return kOccluded;
    y = y2, z = z2;
    c += step;
    boundary += step;
    j = j2, k = k2;
  }
  // The last slice, v's: the voxels before v in it (none, one, or two).
  const std::int64_t base = c * stride[0];
  const std::uint64_t change1 = j != v[1], change2 = k != v[2];
  count += (change1 | change2) * kCountOf[states[base + j * stride[1] + k * stride[2]] & 3] +
           (change1 & change2) * kCountOf[states[middle_of(base, v[1], v[2])] & 3];
  if (count >= kOccupiedCount) return kOccluded;
  return count + outside;
}

// One pose, ready for the tests: origin and axis in W, origin in voxel units.
struct PoseFrame {
  double o_W[3];
  double z_W[3];
  double o_voxel[3];
};

bool frame_of(const Pose& X_WS, const VoxelGrid& map, PoseFrame* f) {
  if (!X_WS.matrix().allFinite()) return false;
  const Eigen::Vector3d o = X_WS.translation();
  const Eigen::Vector3d z = X_WS.linear().col(2);
  for (int a = 0; a < 3; ++a) {
    f->o_W[a] = o[a];
    f->z_W[a] = z[a];
    f->o_voxel[a] = (o[a] - map.origin_W()[a]) / map.resolution_m();
  }
  return true;
}

// The field of view as squared-distance and cosine limits.
struct ViewLimits {
  double min2, max2;            // squared range limits, m^2
  double min_m, max_m;
  double cos_half, cos_half2;   // cos(fov / 2) >= 0, and its square
  explicit ViewLimits(const ExplorationGainConfig& config)
      : min2(config.min_range_m * config.min_range_m),
        max2(config.max_range_m * config.max_range_m),
        min_m(config.min_range_m),
        max_m(config.max_range_m),
        cos_half(std::max(0.0, std::cos(0.5 * config.fov_rad))),
        cos_half2(cos_half * cos_half) {}
};

// True if no point of the ball (center_W, radius_m) is in the field of view. Conservative: the
// margins (1e-9 m, 1e-9 in cosine) keep the answer on the safe side of rounding.
bool ball_out_of_view(const PoseFrame& f, const ViewLimits& lim, const double center_W[3],
                      double radius_m) {
  const double dx = center_W[0] - f.o_W[0], dy = center_W[1] - f.o_W[1],
               dz = center_W[2] - f.o_W[2];
  const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
  if (dist - radius_m > lim.max_m + 1e-9 || dist + radius_m < lim.min_m - 1e-9) return true;
  if (dist <= radius_m) return false;
  // The ball subtends the half-angle beta = asin(r / dist) around its direction, at theta from
  // the axis: it misses the cone iff theta - beta > fov / 2.
  const double cos_theta = (f.z_W[0] * dx + f.z_W[1] * dy + f.z_W[2] * dz) / dist;
  const double sin_beta = radius_m / dist;
  const double cos_beta = std::sqrt(1.0 - sin_beta * sin_beta);
  if (cos_theta >= cos_beta) return false;  // theta <= beta: the axis points into the ball
  const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
  return cos_theta * cos_beta + sin_theta * sin_beta < lim.cos_half - 1e-9;
}

// Listed voxels as structure of arrays: voxel coordinates, centres (W, metres), weights.
struct VoxelSpan {
  std::size_t n;
  const std::int32_t* ijk[3];
  const double* center_W[3];
  const float* weight;
};

// sum over the span of w * P_see for one pose.
template <bool kPyramid>
double span_gain(const MapView& map, const Transmittance& transmittance, const PoseFrame& f,
                 const ViewLimits& lim, const VoxelSpan& s) {
  double sum = 0.0;
  for (std::size_t i = 0; i < s.n; ++i) {
    const double dx = s.center_W[0][i] - f.o_W[0];
    const double dy = s.center_W[1][i] - f.o_W[1];
    const double dz = s.center_W[2][i] - f.o_W[2];
    const double r2 = dx * dx + dy * dy + dz * dz;
    if (!(r2 >= lim.min2 && r2 <= lim.max2 && r2 > 0.0)) continue;
    const double along = f.z_W[0] * dx + f.z_W[1] * dy + f.z_W[2] * dz;
    if (!(along >= 0.0 && along * along >= lim.cos_half2 * r2)) continue;
    const int v[3] = {s.ijk[0][i], s.ijk[1][i], s.ijk[2][i]};
    const std::uint64_t unknown = unknown_before<kPyramid>(map, f.o_voxel, v);
    if (unknown == kOccluded) continue;
    sum += static_cast<double>(s.weight[i]) * transmittance(unknown);
  }
  return sum;
}

// Bounding ball of n centres: the centre of their box, the largest distance from it.
void bounding_ball(std::size_t n, const double* const center_W[3], double ball_W[3],
                   double* radius_m) {
  double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
  for (std::size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], center_W[a][i]);
      hi[a] = std::max(hi[a], center_W[a][i]);
    }
  for (int a = 0; a < 3; ++a) ball_W[a] = 0.5 * (lo[a] + hi[a]);
  double r2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = center_W[0][i] - ball_W[0], dy = center_W[1][i] - ball_W[1],
                 dz = center_W[2][i] - ball_W[2];
    r2 = std::max(r2, dx * dx + dy * dy + dz * dz);
  }
  *radius_m = std::sqrt(r2);
}

// Runs fn(task, pose) for every pose, pose blocks interleaved over the tasks.
template <class Fn>
void for_pose_blocks(std::size_t num_poses, Parallelism parallelism, Fn&& fn) {
  const std::size_t blocks = (num_poses + kPosesPerBlock - 1) / kPosesPerBlock;
  const std::size_t tasks = std::clamp<std::size_t>(
      static_cast<std::size_t>(std::max(1, parallelism.threads)), 1, std::max<std::size_t>(blocks, 1));
  parallel_chunks(tasks, tasks, parallelism, [&](std::size_t task, std::size_t, std::size_t) {
    fn(task, tasks, blocks);
  });
}

}  // namespace

ExplorationGainConfig ExplorationGainConfig::for_scanner(const ScannerConfig& scanner,
                                                         double prior_occupancy) {
  ExplorationGainConfig c;
  c.fov_rad = scanner.fov_rad;
  c.min_range_m = scanner.min_range_m;
  c.max_range_m = scanner.max_range_m;
  c.prior_occupancy = prior_occupancy;
  return c;
}

bool ExplorationGainConfig::is_valid(std::string* error) const {
  auto fail = [&](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(fov_rad > 0.0 && fov_rad <= kPi)) return fail("fov_rad: must be in (0, pi]");
  if (!(min_range_m >= 0.0) || !std::isfinite(min_range_m))
    return fail("min_range_m: must be a finite number >= 0");
  if (!(max_range_m > min_range_m) || !std::isfinite(max_range_m))
    return fail("max_range_m: must be finite and > min_range_m");
  if (!(prior_occupancy >= 0.0 && prior_occupancy <= 1.0))
    return fail("prior_occupancy: must be in [0, 1]");
  return true;
}

void exploration_gain(const VoxelGrid& map, std::size_t num_voxels,
                      const std::uint32_t* voxel_index, const float* weight,
                      std::size_t num_poses, const Pose* X_WS,
                      const ExplorationGainConfig& config, Parallelism parallelism,
                      double* gain) {
  if (num_poses == 0) return;
  const Transmittance transmittance(config.prior_occupancy);
  const MapView view = view_of(map, nullptr, 0);
  const ViewLimits lim(config);
  for_pose_blocks(num_poses, parallelism, [&](std::size_t task, std::size_t tasks,
                                               std::size_t blocks) {
    auto for_my_poses = [&](auto&& fn) {
      for (std::size_t b = task; b < blocks; b += tasks)
        for (std::size_t p = b * kPosesPerBlock; p < std::min(num_poses, (b + 1) * kPosesPerBlock);
             ++p)
          fn(p);
    };
    for_my_poses([&](std::size_t p) { gain[p] = 0.0; });
    // Each task decodes the voxels once per chunk and scores all its poses against the chunk;
    // a pose's gain adds the chunks' sums in chunk order whatever the task.
    std::int32_t ijk[3][kVoxelsPerChunk];
    double center_W[3][kVoxelsPerChunk];
    for (std::size_t first = 0; first < num_voxels; first += kVoxelsPerChunk) {
      const std::size_t n = std::min(kVoxelsPerChunk, num_voxels - first);
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3i v = map.voxel_of_index(voxel_index[first + i]);
        const Eigen::Vector3d c = map.center_W(v);
        for (int a = 0; a < 3; ++a) ijk[a][i] = v[a], center_W[a][i] = c[a];
      }
      const VoxelSpan span{n, {ijk[0], ijk[1], ijk[2]},
                           {center_W[0], center_W[1], center_W[2]}, weight + first};
      double ball_W[3], radius_m;
      bounding_ball(n, span.center_W, ball_W, &radius_m);
      for_my_poses([&](std::size_t p) {
        PoseFrame f;
        if (!frame_of(X_WS[p], map, &f) || ball_out_of_view(f, lim, ball_W, radius_m)) return;
        gain[p] += span_gain<false>(view, transmittance, f, lim, span);
      });
    }
  });
}

void ExplorationGain::compute(const VoxelGrid& map, std::size_t num_voxels,
                              const std::uint32_t* voxel_index, const float* weight,
                              std::size_t num_poses, const Pose* X_WS,
                              const ExplorationGainConfig& config, Parallelism parallelism,
                              double* gain) {
  if (num_poses == 0) return;
  const Eigen::Vector3i dims = map.dims();
  // The cube pyramid: level 0 from the voxels, one z layer of cubes per chunk (disjoint
  // writes); each further level from the one below.
  int nx[kNumCubeLevels], ny[kNumCubeLevels], nz[kNumCubeLevels];
  for (int l = 0; l < kNumCubeLevels; ++l) {
    nx[l] = cubes_along(dims.x(), l), ny[l] = cubes_along(dims.y(), l), nz[l] = cubes_along(dims.z(), l);
    cubes_[l].resize(static_cast<std::size_t>(nx[l]) * ny[l] * nz[l]);
  }
  const std::uint8_t* states = map.states().data();
  parallel_chunks(static_cast<std::size_t>(nz[0]),
                  std::min<std::size_t>(static_cast<std::size_t>(std::max(1, parallelism.threads)),
                                        static_cast<std::size_t>(nz[0])),
                  parallelism, [&](std::size_t, std::size_t begin, std::size_t end) {
    const std::size_t layer_size = static_cast<std::size_t>(nx[0]) * ny[0];
    for (std::size_t kc = begin; kc < end; ++kc) {
      std::uint8_t* layer = cubes_[0].data() + kc * layer_size;
      std::fill(layer, layer + layer_size, std::uint8_t{0});
      const int k_end = std::min<int>(dims.z(), static_cast<int>(kc + 1) << kMinCubeShift);
      for (int k = static_cast<int>(kc) << kMinCubeShift; k < k_end; ++k)
        for (int j = 0; j < dims.y(); ++j) {
          const std::uint8_t* row = states + map.index(0, j, k);
          std::uint8_t* out = layer + static_cast<std::size_t>(j >> kMinCubeShift) * nx[0];
          for (int b = 0; b < nx[0]; ++b) {
            std::uint8_t bits = 0;
            const int i_end = std::min(dims.x(), (b + 1) << kMinCubeShift);
            for (int i = b << kMinCubeShift; i < i_end; ++i)
              bits |= static_cast<std::uint8_t>(1u << (row[i] & 7));
            out[b] |= bits;
          }
        }
    }
  });
  for (int l = 1; l < kNumCubeLevels; ++l) {
    const std::uint8_t* below = cubes_[l - 1].data();
    std::uint8_t* out = cubes_[l].data();
    for (int k = 0; k < nz[l]; ++k)
      for (int j = 0; j < ny[l]; ++j)
        for (int i = 0; i < nx[l]; ++i) {
          std::uint8_t bits = 0;
          for (int kk = 2 * k; kk < std::min(2 * k + 2, nz[l - 1]); ++kk)
            for (int jj = 2 * j; jj < std::min(2 * j + 2, ny[l - 1]); ++jj)
              for (int ii = 2 * i; ii < std::min(2 * i + 2, nx[l - 1]); ++ii)
                bits |= below[ii + static_cast<std::size_t>(nx[l - 1]) *
                                      (jj + static_cast<std::size_t>(ny[l - 1]) * kk)];
          out[i + static_cast<std::size_t>(nx[l]) * (j + static_cast<std::size_t>(ny[l]) * k)] = bits;
        }
  }

  // The listed voxels sorted by group block (then by their place in the input).
  const std::uint64_t gx = static_cast<std::uint64_t>((dims.x() + (1 << kGroupShift) - 1) >> kGroupShift);
  const std::uint64_t gy = static_cast<std::uint64_t>((dims.y() + (1 << kGroupShift) - 1) >> kGroupShift);
  sort_keys_.resize(num_voxels);
  for (std::size_t i = 0; i < num_voxels; ++i) {
    const Eigen::Vector3i v = map.voxel_of_index(voxel_index[i]);
    const std::uint64_t block =
        static_cast<std::uint64_t>(v.x() >> kGroupShift) +
        gx * (static_cast<std::uint64_t>(v.y() >> kGroupShift) +
              gy * static_cast<std::uint64_t>(v.z() >> kGroupShift));
    sort_keys_[i] = block << 32 | i;
  }
  std::sort(sort_keys_.begin(), sort_keys_.end());
  for (int a = 0; a < 3; ++a) {
    ijk_[a].resize(num_voxels);
    center_W_[a].resize(num_voxels);
  }
  weight_.resize(num_voxels);
  groups_.clear();
  for (std::size_t s = 0; s < num_voxels; ++s) {
    const std::size_t i = sort_keys_[s] & 0xffffffffu;
    const Eigen::Vector3i v = map.voxel_of_index(voxel_index[i]);
    const Eigen::Vector3d c = map.center_W(v);
    for (int a = 0; a < 3; ++a) ijk_[a][s] = v[a], center_W_[a][s] = c[a];
    weight_[s] = weight[i];
    if (s == 0 || sort_keys_[s] >> 32 != sort_keys_[s - 1] >> 32) {
      Group g;
      g.begin = static_cast<std::uint32_t>(s);
      groups_.push_back(g);
    }
    groups_.back().end = static_cast<std::uint32_t>(s + 1);
  }
  auto span_of = [&](std::size_t begin, std::size_t end) {
    return VoxelSpan{end - begin,
                     {ijk_[0].data() + begin, ijk_[1].data() + begin, ijk_[2].data() + begin},
                     {center_W_[0].data() + begin, center_W_[1].data() + begin,
                      center_W_[2].data() + begin},
                     weight_.data() + begin};
  };
  for (Group& g : groups_) {
    const VoxelSpan span = span_of(g.begin, g.end);
    bounding_ball(span.n, span.center_W, g.center_W, &g.radius_m);
  }
  double all_W[3] = {0, 0, 0}, all_radius_m = 0.0;
  const VoxelSpan all = span_of(0, num_voxels);
  if (num_voxels > 0) bounding_ball(num_voxels, all.center_W, all_W, &all_radius_m);

  const Transmittance transmittance(config.prior_occupancy);
  const MapView view = view_of(map, cubes_, kNumCubeLevels);
  const ViewLimits lim(config);
  for_pose_blocks(num_poses, parallelism, [&](std::size_t task, std::size_t tasks,
                                               std::size_t blocks) {
    for (std::size_t b = task; b < blocks; b += tasks)
      for (std::size_t p = b * kPosesPerBlock; p < std::min(num_poses, (b + 1) * kPosesPerBlock);
           ++p) {
        double sum = 0.0;
        PoseFrame f;
        if (num_voxels > 0 && frame_of(X_WS[p], map, &f) &&
            !ball_out_of_view(f, lim, all_W, all_radius_m)) {
          for (const Group& g : groups_) {
            if (ball_out_of_view(f, lim, g.center_W, g.radius_m)) continue;
            sum += span_gain<true>(view, transmittance, f, lim, span_of(g.begin, g.end));
          }
        }
        gain[p] = sum;
      }
  });
}

void exploration_gain_reference(const VoxelGrid& map, std::size_t num_voxels,
                                const std::uint32_t* voxel_index, const float* weight,
                                std::size_t num_poses, const Pose* X_WS,
                                const ExplorationGainConfig& config, double* gain) {
  const double res = map.resolution_m();
  const double tau_unknown = 1.0 - config.prior_occupancy;
  for (std::size_t p = 0; p < num_poses; ++p) {
    gain[p] = 0.0;
    if (!X_WS[p].matrix().allFinite()) continue;
    const Eigen::Vector3d o = X_WS[p].translation();
    const Eigen::Vector3d axis = X_WS[p].linear().col(2);
    const Eigen::Vector3i start = map.voxel_of(o);
    for (std::size_t i = 0; i < num_voxels; ++i) {
      const Eigen::Vector3i target = map.voxel_of_index(voxel_index[i]);
      const Eigen::Vector3d d = map.center_W(target) - o;
      const double range_m = d.norm();
      if (!(range_m > 0.0) || range_m < config.min_range_m || range_m > config.max_range_m)
        continue;
      const double angle = std::acos(std::clamp(axis.dot(d) / range_m, -1.0, 1.0));
      if (angle > 0.5 * config.fov_rad) continue;

      // Amanatides & Woo from the scanner's voxel, one boundary crossing at a time, until the
      // target: the axis of the nearest boundary among those with crossings left.
      int step[3];
      std::int64_t left[3];
      double t_next[3], t_delta[3];
      for (int a = 0; a < 3; ++a) {
        step[a] = target[a] > start[a] ? 1 : (target[a] < start[a] ? -1 : 0);
        left[a] = std::abs(static_cast<std::int64_t>(target[a]) - start[a]);
        if (step[a] == 0) {
          t_next[a] = kInf;
          t_delta[a] = kInf;
          continue;
        }
        const double boundary_m = map.origin_W()[a] + (start[a] + (step[a] > 0 ? 1 : 0)) * res;
        t_next[a] = (boundary_m - o[a]) / d[a];
        t_delta[a] = res / std::abs(d[a]);
      }
      double see = 1.0;
      Eigen::Vector3i voxel = start;
      while (left[0] + left[1] + left[2] > 0 && see > 0.0) {
        const std::uint8_t state = map.state(voxel);
        if (state == VoxelGrid::kOccupied) see = 0.0;
        else if (state == VoxelGrid::kUnknown) see *= tau_unknown;
        int a = -1;
        for (int b = 0; b < 3; ++b)
          if (left[b] > 0 && (a < 0 || t_next[b] < t_next[a])) a = b;
        voxel[a] += step[a];
        t_next[a] += t_delta[a];
        --left[a];
      }
      gain[p] += static_cast<double>(weight[i]) * see;
    }
  }
}

}  // namespace insitu
