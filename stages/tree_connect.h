#pragma once
/// @file
/// A bidirectional RRT-Connect (Kuffner & LaValle 2000) between two configurations, within the
/// configurations a ConfigOracle calls free: what joins a free modeling view configuration to
/// the robot when SBIC-PRM's k-nearest edges do not. The roadmap's samples are spread over the
/// whole joint space, so early in a run, when the known-free space is a thin region around the
/// first scans, few of them fall in it and a free view configuration may have no free edge to
/// the robot's component although a free path to it exists. The trees grow from both ends
/// inside that region.
///
/// Free means ConfigStatus::kFree: an unknown configuration is not free, so no path crosses
/// unknown space. Every motion is checked as the path search checks one (path_is_free():
/// straight joint-space steps of at most max_step_rad on every joint). The random choices come
/// from config.seed alone (std::mt19937_64, serial): the same inputs give the same path.

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "schemas/robot_config.h"
#include "stages/sbic_prm.h"

namespace insitu {

/// Joint-space L2 distance, radians.
inline double joint_distance(const JointVector& a, const JointVector& b) {
  double d2 = 0.0;
  for (int j = 0; j < 6; ++j) d2 += (b[j] - a[j]) * (b[j] - a[j]);
  return std::sqrt(d2);
}

struct TreeConnectConfig {
  /// Random samples drawn at most (each extends one tree and tries to connect the other), >= 1.
  int max_samples = 200;
  /// Longest extension, joint-space L2, radians, > 0.
  double range_rad = 0.35;
  std::uint64_t seed = 1;
  /// Optimistic: configurations of unknown status count as free too (only kCollision blocks),
  /// for the path a motion would most likely take once the space is known; exploration aims
  /// at the unknown space such a path crosses. Never for a path to be executed.
  bool through_unknown = false;
};

/// A free path from `from_rad` to `to_rad` (first and last entries those two; the straight
/// motion between consecutive entries is free, and is the direct one when that is free, else
/// at most range_rad long), or empty when none was found within max_samples. Samples are
/// drawn uniformly in `box`. Both ends must be free (else empty, after one check each);
/// "free" is widened by config.through_unknown.
std::vector<JointVector> tree_connect(const JointVector& from_rad, const JointVector& to_rad,
                                      const std::array<JointLimit, 6>& box,
                                      const ConfigOracle& oracle, double max_step_rad,
                                      const TreeConnectConfig& config);

}  // namespace insitu
