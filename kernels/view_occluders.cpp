#include "kernels/view_occluders.h"

#include <algorithm>

namespace insitu::detail {

namespace {

inline bool occludes(std::uint8_t state, bool unknown_occludes) {
  return state == VoxelGrid::kOccupied || (unknown_occludes && state == VoxelGrid::kUnknown);
}

}  // namespace

void build_occluders(const VoxelGrid& map, bool unknown_occludes, Parallelism parallelism,
                     OccluderBricks* sc) {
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

void build_brick_sums(OccluderBricks* sc) {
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

void position_box(const OccluderBricks& sc, const int v[3], const int toward[3], int lo[3],
                  int hi[3]) {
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

}  // namespace insitu::detail
