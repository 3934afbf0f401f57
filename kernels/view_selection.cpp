#include "kernels/view_selection.h"

#include <algorithm>
#include <cmath>

namespace insitu {

namespace {

// How many chunks select_viewpoints() and best_viewpoint() split the tensor's flat range into:
// four per thread, each of at least 65,536 counters; one on a single thread.
std::size_t select_chunks(std::size_t size, Parallelism parallelism) {
  const std::size_t threads = static_cast<std::size_t>(std::max(1, parallelism.threads));
  if (threads == 1) return 1;
  return std::min<std::size_t>(4 * threads, std::max<std::size_t>(size >> 16, 1));
}

}  // namespace

std::vector<Viewpoint> select_viewpoints(const ViewTensor& tensor, const ViewSpace& space,
                                         std::size_t target_count, const ViewSelectConfig& config,
                                         Parallelism parallelism) {
  const double threshold = config.min_fraction * static_cast<double>(target_count);
  const std::span<const std::uint32_t> votes = tensor.votes();
  if (config.max_count == 0 || votes.empty() || !(threshold < 4294967295.0)) return {};
  // A count v qualifies iff v > threshold, i.e. v >= least (threshold >= 0; v < 2^32 converts
  // to double exactly).
  const auto least = static_cast<std::uint32_t>(std::floor(threshold) + 1.0);

  // Pass 1, per chunk: the qualifying flat indices in order, and the largest count among them.
  const std::size_t chunks = select_chunks(votes.size(), parallelism);
  std::vector<std::vector<std::size_t>> found(chunks);
  std::vector<std::uint32_t> top(chunks, 0);
  parallel_chunks(votes.size(), chunks, parallelism,
                  [&](std::size_t chunk, std::size_t begin, std::size_t end) {
                    std::vector<std::size_t>& out = found[chunk];
                    std::uint32_t most = 0;
                    for (std::size_t k = begin; k < end; ++k) {
                      const std::uint32_t v = votes[k];
                      if (v >= least) {
                        out.push_back(k);
                        most = std::max(most, v);
                      }
                    }
                    top[chunk] = most;
                  });
  std::size_t total = 0;
  std::uint32_t most = 0;
  for (std::size_t c = 0; c < chunks; ++c) {
    total += found[c].size();
    most = std::max(most, top[c]);
  }
  if (total == 0) return {};

  // Counting sort by votes, descending; within a count the flat indices stay in order (chunks
  // in order, each in order). Only the first max_count places are filled.
  const std::size_t range = static_cast<std::size_t>(most - least) + 1;
  std::vector<std::size_t> place(range + 1, 0);  // place[most - v]: where count v starts
  for (const auto& list : found)
    for (std::size_t k : list) ++place[most - votes[k] + 1];
  for (std::size_t r = 1; r <= range; ++r) place[r] += place[r - 1];
  const std::size_t keep = std::min(config.max_count, total);
  std::vector<std::size_t> order(keep);
  for (const auto& list : found)
    for (std::size_t k : list) {
      const std::size_t at = place[most - votes[k]]++;
      if (at < keep) order[at] = k;
    }
  std::vector<Viewpoint> out;
  out.reserve(keep);
  for (std::size_t k : order) out.push_back(space.viewpoint(ViewTensor::unravel(k), votes[k]));
  return out;
}

Viewpoint best_viewpoint(const ViewTensor& tensor, const ViewSpace& space,
                         Parallelism parallelism) {
  const std::span<const std::uint32_t> votes = tensor.votes();
  const std::size_t chunks = select_chunks(votes.size(), parallelism);
  std::vector<std::size_t> first_best(chunks, 0);
  parallel_chunks(votes.size(), chunks, parallelism,
                  [&](std::size_t chunk, std::size_t begin, std::size_t end) {
                    first_best[chunk] = static_cast<std::size_t>(
                        std::max_element(votes.begin() + static_cast<std::ptrdiff_t>(begin),
                                         votes.begin() + static_cast<std::ptrdiff_t>(end)) -
                        votes.begin());
                  });
  std::size_t best = first_best[0];
  for (std::size_t c = 1; c < chunks; ++c)
    if (votes[first_best[c]] > votes[best]) best = first_best[c];
  return space.viewpoint(ViewTensor::unravel(best), votes[best]);
}

}  // namespace insitu
