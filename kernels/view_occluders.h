#pragma once
/// @file
/// The map's occluders as the vote kernel's segment walks read them: a 64-bit mask per brick of
/// 4 x 4 x 4 voxels, per octant of directions the largest occluder-free cube of bricks ahead of
/// every brick, a summed-area table of the bricks that hold an occluder, and the free box around
/// a position. Internal to ViewVoter (kernels/view_votes.h), not public API.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "kernels/parallel.h"
#include "schemas/voxel_grid.h"

namespace insitu::detail {

// Bricks of 4 x 4 x 4 voxels: one uint64 occluder mask each, bit (x & 3) + 4 (y & 3) + 16 (z & 3).
constexpr int kBrickShift = 2;
constexpr int kBrickMask = (1 << kBrickShift) - 1;

inline int brick_bit(int x, int y, int z) {
  return (x & kBrickMask) | ((y & kBrickMask) << 2) | ((z & kBrickMask) << 4);
}

// The occluder summary of one map (one ViewVoter::vote() call).
struct OccluderBricks {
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

  std::size_t brick_index(int bx, int by, int bz) const {
    return static_cast<std::size_t>(bx) +
           static_cast<std::size_t>(brick_dims[0]) *
               (static_cast<std::size_t>(by) + static_cast<std::size_t>(brick_dims[1]) * bz);
  }
};

// Brick masks (parallel over brick layers), then per octant of directions the forward free
// cube of every brick (see OccluderBricks::forward_free).
void build_occluders(const VoxelGrid& map, bool unknown_occludes, Parallelism parallelism,
                     OccluderBricks* sc);

// Summed-area table of the bricks holding an occluder, (bx+1) x (by+1) x (bz+1).
void build_brick_sums(OccluderBricks* sc);

// A box around position voxel v holding no occluder: v's brick grown one brick layer at a time,
// first on the faces towards the object (toward[a] = +-1 per axis), then on every face in turn,
// while the box stays free of bricks with an occluder, within the grid; just the voxel v if its
// brick holds one. Voxel units, [lo, hi).
void position_box(const OccluderBricks& sc, const int v[3], const int toward[3], int lo[3],
                  int hi[3]);

}  // namespace insitu::detail
