#pragma once
/// @file
/// Heap churn for tests that a result does not depend on where the allocator puts things.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <numeric>
#include <random>
#include <vector>

namespace insitu::testing {

/// Fills the heap with `n` live blocks of pseudo-random small sizes and frees half of them in a
/// random order, so that what the allocator hands out next lies elsewhere and in another order.
/// The other half stays allocated while the returned blocks live.
inline std::vector<std::unique_ptr<char[]>> churn_heap(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> size(16, 512);
  std::vector<std::unique_ptr<char[]>> blocks;
  for (int i = 0; i < n; ++i) blocks.push_back(std::make_unique<char[]>(static_cast<std::size_t>(size(rng))));
  std::vector<std::size_t> order(blocks.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::shuffle(order.begin(), order.end(), rng);
  for (std::size_t i = 0; i < order.size() / 2; ++i) blocks[order[i]].reset();
  return blocks;
}

}  // namespace insitu::testing
