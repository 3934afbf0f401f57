#pragma once
/// @file
/// Internal to SBIC-PRM, NOT public API: the roadmap's state (SbicPrm::Impl) and the helpers
/// shared by sbic_prm.cpp (construction, connection, queries) and sbic_prm_update.cpp (the
/// incremental re-check after a map update). Include it from those two files only: it brings
/// in OMPL's headers, which sbic_prm.h keeps out of everything else.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/datastructures/NearestNeighborsGNAT.h>

#include "kernels/parallel.h"
#include "stages/sbic_prm.h"

namespace insitu {

namespace ob = ompl::base;

namespace detail {

/// Sorts and dedupes a cell list.
inline void sort_unique(std::vector<std::uint32_t>* cells) {
  std::sort(cells->begin(), cells->end());
  cells->erase(std::unique(cells->begin(), cells->end()), cells->end());
}

/// A neighbour of a node: ordered by distance, then id, so that "the k nearest" is unique.
struct Neighbor {
  double distance_rad = 0.0;
  int id = -1;
};

inline bool operator<(const Neighbor& a, const Neighbor& b) {
  return a.distance_rad < b.distance_rad || (a.distance_rad == b.distance_rad && a.id < b.id);
}

inline std::uint64_t pair_key(int a, int b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

/// Calls fn(task, i) for every i in [0, n) on parallelism.threads tasks, task t taking items
/// t, t + T, t + 2T, ... Edge checks stop at their first blocked step, so their costs differ by
/// orders of magnitude and neighbouring items (the edges of one node) are alike; striding
/// balances the tasks in one wave of parallel_chunks. Each item writes only its own slots, so
/// the result does not depend on the task count.
template <class Fn>
void for_each_strided(std::size_t n, Parallelism parallelism, Fn&& fn) {
  const std::size_t tasks =
      std::min(n, static_cast<std::size_t>(std::max(1, parallelism.threads)));
  parallel_chunks(tasks, tasks, parallelism, [&](std::size_t task, std::size_t, std::size_t) {
    for (std::size_t i = task; i < n; i += tasks) fn(task, i);
  });
}

}  // namespace detail

struct SbicPrm::Impl {
  using Neighbor = detail::Neighbor;

  /// A checked pair of nodes.
  struct Edge {
    int a = -1;  ///< node ids, a < b
    int b = -1;
    double length_rad = 0.0;  ///< joint-space L2
    int segments = 1;         ///< the local planner's n: steps at t = i / n
    ConfigStatus status = ConfigStatus::kUnknown;
    /// Position in bisection_order(segments) of the first step not known free (the blocker).
    int resume = 0;
    ConfigCheck blocker;  ///< that step's check (kUnknown / kCollision edges)
    /// The oracle cells of the steps checked so far (ascending; see ConfigOracle).
    std::vector<std::uint32_t> cells;
  };

  struct UnknownSample {
    JointVector q_rad{};
    ConfigCheck check;
  };

  Impl(const RobotConfig& robot, SbicPrmConfig cfg);
  ~Impl();
  void release_states();
  void reset();

  double distance(int a, int b) const { return space->distance(states[a], states[b]); }
  int num_nodes_int() const { return static_cast<int>(nodes.size()); }

  /// Appends a node (not yet in the GNAT) with the oracle cells of its check; returns its id.
  int push_node(const JointVector& q_rad, std::vector<std::uint32_t> cells);

  /// The k nearest other nodes of node `id` (which is in the GNAT), by (distance, id).
  std::vector<Neighbor> nearest(int id) const;

  /// Makes the node pairs of the nodes [first, num_nodes) (all already in the GNAT): their own k
  /// nearest, and the older nodes whose k nearest they join. Appends an Edge for every pair not
  /// made before and not too long; their ids go to *to_check.
  void connect_new_nodes(int first, Parallelism parallelism, std::vector<int>* to_check);

  /// Appends the Edge of the pair (a, b), a < b, not made before, unchecked; returns its id.
  int make_edge(int a, int b, double length_rad);

  const std::vector<int>& order(int segments) const { return orders[segments]; }
  void ensure_orders(const std::vector<int>& ids);

  /// Runs the local planner on the edges `ids` from their resume positions, in parallel (each
  /// edge is its own slot). `were_free`: the edges were free at the previous update (the
  /// oracle's recheck_with_cells() applies). Returns the number of oracle checks.
  std::size_t check_edges(const std::vector<int>& ids, const ConfigOracle& oracle,
                          Parallelism parallelism, bool were_free = false);

  void commit_free_edge(int id);
  /// After check_edges: files the edges `ids` (in order) as free, unknown or dropped.
  /// Counts the free ones.
  std::size_t file_edges(const std::vector<int>& ids, std::vector<int>* still_unknown);

  /// Classifies `samples` (in parallel into their own slots): free ones become nodes, unknown
  /// ones join L_u, colliding ones are dropped.
  void classify(const std::vector<JointVector>& samples, const ConfigOracle& oracle,
                Parallelism parallelism, RoadmapStats* stats);

  /// Puts the nodes [first, num_nodes) into the GNAT, makes and checks their pairs, and files
  /// the unknown ones in unknown_edges (kept ascending).
  void connect_from(int first, const ConfigOracle& oracle, Parallelism parallelism,
                    RoadmapStats* stats);

  /// Takes free edge `id` out of the adjacency lists (free_edge_list is rebuilt by the caller).
  void uncommit_edge(int id);

  /// Removes node `id` with its free edges: it is no longer connected to anything.
  void remove_node(int id);

  /// The stale-result pass of update() (see SbicPrm::update): re-checks the free nodes and free
  /// edges whose cells meet `blocked`, and removes the ones no longer free.
  void invalidate(const std::vector<std::uint32_t>& blocked, const ConfigOracle& oracle,
                  Parallelism parallelism, RoadmapStats* stats);

  void add_to_nn(int first);

  std::array<JointLimit, 6> limits{};
  std::array<JointLimit, 6> box{};
  SbicPrmConfig config;
  std::shared_ptr<ob::RealVectorStateSpace> space;

  std::vector<JointVector> nodes;
  std::vector<std::vector<std::uint32_t>> node_cells;     ///< each node's oracle cells, ascending
  std::vector<std::uint8_t> removed;                      ///< 1: node removed (stale)
  std::vector<ob::State*> states;                         ///< node states (for OMPL's metric)
  std::vector<std::vector<Neighbor>> knn;                 ///< each node's k nearest free nodes
  std::vector<std::vector<std::pair<int, int>>> adjacency;  ///< (neighbour, edge id), free edges
  std::unique_ptr<ompl::NearestNeighborsGNAT<int>> nn;    ///< all nodes
  std::vector<UnknownSample> unknown_samples;             ///< L_u, in sample order

  std::vector<Edge> edges;  ///< every pair checked, whatever its status
  std::unordered_map<std::uint64_t, int> edge_of_pair;
  std::vector<int> unknown_edges;  ///< ids of the kUnknown edges, ascending
  std::vector<std::pair<int, int>> free_edge_list;
  std::vector<std::vector<int>> orders;  ///< bisection_order(n) at [n], made on demand
};

}  // namespace insitu
