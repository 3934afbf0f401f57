#pragma once
/// @file
/// The ranking of the viewpoints by their votes (Torabi & Gupta 2012, section 3.5): the
/// qualifying viewpoints of a vote tensor (kernels/view_votes.h) in order, and the best one.

#include <cstddef>
#include <vector>

#include "kernels/parallel.h"
#include "schemas/view_tensor.h"

namespace insitu {

/// The paper's ranking of the viewpoints (section 3.5: "the viewpoints are sorted based on the
/// number of visible target points").
struct ViewSelectConfig {
  /// A viewpoint qualifies if its votes exceed min_fraction * target_count (the paper's 15%).
  double min_fraction = 0.15;
  /// At most this many viewpoints are returned.
  std::size_t max_count = 256;
};

/// The qualifying viewpoints of `tensor` (over `space`), sorted by votes descending, ties by
/// flat index ascending (deterministic), at most config.max_count of them; empty if none
/// qualifies. Precondition: tensor.sphere_count() == space.sphere_count().
/// Work: one parallel pass over the tensor gathers the qualifying counters in flat-index order,
/// then a counting sort by votes (votes are small integers) places the kept ones, so the cost
/// is linear in the tensor and in what qualifies; the result does not depend on
/// parallelism.threads.
std::vector<Viewpoint> select_viewpoints(const ViewTensor& tensor, const ViewSpace& space,
                                         std::size_t target_count, const ViewSelectConfig& config,
                                         Parallelism parallelism = {});

/// The viewpoint with the most votes (the smallest flat index among equals), whatever its
/// count (0 for an all-zero tensor). Precondition: as select_viewpoints(), tensor not empty.
Viewpoint best_viewpoint(const ViewTensor& tensor, const ViewSpace& space,
                         Parallelism parallelism = {});

}  // namespace insitu
