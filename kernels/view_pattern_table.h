#pragma once
/// @file
/// The orientation pattern table of the vote kernel, and the difference rows its entries point
/// into. Internal to ViewVoter (kernels/view_votes.h), not public API: the kernel's own layouts,
/// shared by its translation units.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "schemas/pose.h"
#include "schemas/view_tensor.h"

namespace insitu::detail {

constexpr int kB = kViewBins;
constexpr double kDeltaPhi = 2.0 * kPi / kB;

// A position's votes are accumulated as difference rows of 96 entries per orientation row io,
// over an unwrapped azimuth x: bin j is every x with x - 16 = j (mod 32). A run of bins
// j0 .. j0 + len - 1 (j0 in [-16, 47), len <= 32, so x in [0, 95)) adds +1 at x = j0 + 16 and
// -1 at x = j0 + 16 + len; bin j's count is the sum of the prefix sums at its x's. So a pair's
// shift by its azimuth bin is a pointer offset, with no wrap-around case.
constexpr int kDiffWidth = 3 * kB;
constexpr int kDiffOffset = kB / 2;
constexpr int kDiffPerPosition = kB * kDiffWidth;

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

// Fills `table` for the field of view with cos(fov / 2) = cos_half_fov (see PatternTable).
// Allocates.
void build_pattern_table(double cos_half_fov, PatternTable* table);

// rho[i] = |(x[i], y[i])| in float for n pairs. The pattern cells need theta only to within
// kThetaPadRad, far above float's rounding; the SSE root is correctly rounded (std::sqrt may set
// errno, which keeps the compiler from vectorising it).
void xy_norms(std::size_t n, const float* __restrict x, const float* __restrict y,
              float* __restrict rho);

// The pattern cell (see PatternTable) and azimuth bin j* of each of n pairs (e = (x, y, z),
// rho = |(x, y)|), vectorisable.
void pattern_cells(std::size_t n, const float* __restrict ex, const float* __restrict ey,
                   const float* __restrict ez, const float* __restrict erho,
                   std::int32_t* __restrict cell, std::int32_t* __restrict jstar);

}  // namespace insitu::detail
