#include "stages/tree_connect.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "stages/path_search.h"

namespace insitu {
namespace {

bool passable(const ConfigOracle& oracle, const JointVector& q, bool through_unknown) {
  const ConfigStatus status = oracle.check(q).status;
  return status == ConfigStatus::kFree || (through_unknown && status == ConfigStatus::kUnknown);
}

// Every configuration strictly after `a` up to and including `b`, at steps of at most
// max_step_rad on every joint, is passable().
bool motion_is_free(const JointVector& a, const JointVector& b, const ConfigOracle& oracle,
                    double max_step_rad, bool through_unknown) {
  return for_each_path_step({a, b}, max_step_rad, [&](const JointVector& q) {
    return passable(oracle, q, through_unknown);
  });
}

struct Tree {
  std::vector<JointVector> q;
  std::vector<int> parent;

  int nearest(const JointVector& x) const {
    int best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (int i = 0; i < static_cast<int>(q.size()); ++i) {
      const double d = joint_distance(q[i], x);
      if (d < best_d) best_d = d, best = i;
    }
    return best;
  }
  // The configurations from node i back to the root, i first.
  std::vector<JointVector> to_root(int i) const {
    std::vector<JointVector> out;
    for (; i >= 0; i = parent[i]) out.push_back(q[i]);
    return out;
  }
};

enum class Grow { kTrapped, kAdvanced, kReached };

// One RRT extension of `tree` toward x: a step of at most range_rad from its nearest node,
// kept if the motion is free.
Grow extend(Tree& tree, const JointVector& x, const ConfigOracle& oracle, double max_step_rad,
            double range_rad, bool through_unknown) {
  const int near = tree.nearest(x);
  const JointVector& from = tree.q[near];
  const double d = joint_distance(from, x);
  JointVector to = x;
  const bool reaches = d <= range_rad;
  if (!reaches)
    for (int j = 0; j < 6; ++j) to[j] = from[j] + (x[j] - from[j]) * (range_rad / d);
  if (!motion_is_free(from, to, oracle, max_step_rad, through_unknown)) return Grow::kTrapped;
  tree.q.push_back(to);
  tree.parent.push_back(near);
  return reaches ? Grow::kReached : Grow::kAdvanced;
}

}  // namespace

std::vector<JointVector> tree_connect(const JointVector& from_rad, const JointVector& to_rad,
                                      const std::array<JointLimit, 6>& box,
                                      const ConfigOracle& oracle, double max_step_rad,
                                      const TreeConnectConfig& config) {
  const bool optimistic = config.through_unknown;
  if (!passable(oracle, from_rad, optimistic) || !passable(oracle, to_rad, optimistic)) return {};
  if (motion_is_free(from_rad, to_rad, oracle, max_step_rad, optimistic)) return {from_rad, to_rad};
  Tree start{{from_rad}, {-1}};
  Tree goal{{to_rad}, {-1}};
  std::mt19937_64 rng(config.seed);
  std::array<std::uniform_real_distribution<double>, 6> uniform;
  for (int j = 0; j < 6; ++j)
    uniform[j] = std::uniform_real_distribution<double>(box[j].lo_rad, box[j].hi_rad);
  Tree* a = &start;
  Tree* b = &goal;
  for (int sample = 0; sample < config.max_samples; ++sample) {
    JointVector x;
    for (int j = 0; j < 6; ++j) x[j] = uniform[j](rng);
    if (extend(*a, x, oracle, max_step_rad, config.range_rad, optimistic) != Grow::kTrapped) {
      // Connect: grow the other tree toward the new node until it is reached or blocked.
      const JointVector& target = a->q.back();
      Grow grown = Grow::kAdvanced;
      while (grown == Grow::kAdvanced)
        grown = extend(*b, target, oracle, max_step_rad, config.range_rad, optimistic);
      if (grown == Grow::kReached) {
        std::vector<JointVector> from_start = start.to_root(
            a == &start ? static_cast<int>(start.q.size()) - 1 : start.parent.back());
        std::vector<JointVector> from_goal = goal.to_root(
            a == &goal ? static_cast<int>(goal.q.size()) - 1 : goal.parent.back());
        // The connecting tree's last node equals the other's newest: drop the copy.
        std::reverse(from_start.begin(), from_start.end());
        from_start.insert(from_start.end(), from_goal.begin(), from_goal.end());
        from_start.erase(std::unique(from_start.begin(), from_start.end()), from_start.end());
        return from_start;
      }
    }
    std::swap(a, b);
  }
  return {};
}

}  // namespace insitu
