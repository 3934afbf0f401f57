#pragma once
/// @file
/// SBIC-PRM, the sensor-based incremental roadmap of the arm's C-space (Torabi & Gupta 2012,
/// section 4.1; Yu & Gupta 2004): random samples classified free / in-collision / unknown against
/// the workspace map, free ones connected by a discretised straight-line local planner, and the
/// unknown ones (and unknown edges) re-checked incrementally after every scan.
///
/// OMPL (state space, seeded sampler, GNAT nearest neighbours) is used inside sbic_prm.cpp,
/// sbic_prm_update.cpp and their internal header sbic_prm_internal.h only; nothing of it appears
/// here.

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "kernels/parallel.h"
#include "schemas/config_status.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"

namespace insitu {

/// The status of an arm configuration against the current workspace map: what the roadmap asks
/// of the map. The integration over the real map (kernels/arm_map_check.h) implements it.
///
/// SBIC-PRM assumes a monotone map: a voxel once known free or occupied keeps its state, so a
/// configuration once free stays free and one once in collision stays in collision (in-collision
/// samples and edges are discarded for good); only unknown results are re-checked, when their
/// witness changes. A real map is not quite monotone (OccupiedPolicy::kLatestScanWins): an
/// occupied voxel may later be seen free (such configurations stay discarded: conservative), and
/// a voxel seen free may later be seen occupied, which would leave free nodes and edges the map
/// no longer calls free. For the latter an oracle may describe its space as coarse CELLS (ids of
/// its choosing): check_with_cells() also reports the cells the configuration's body may reach,
/// and blocked_cells() the cells in which a free voxel has turned occupied since the previous
/// SbicPrm::update(). The roadmap then re-checks only the free nodes and the edges whose bodies
/// reach a blocked cell (see SbicPrm::update()). An oracle that reports no cells promises that
/// free results stay free.
class ConfigOracle {
 public:
  virtual ~ConfigOracle() = default;
  /// The status of configuration q_rad (joint angles, radians) with its witness (see
  /// ConfigCheck). Must be thread-safe: the roadmap calls it from several threads at once.
  virtual ConfigCheck check(const JointVector& q_rad) const = 0;
  /// True if a configuration for which check() returned `check` (status kUnknown) may have a
  /// different status now, i.e. its witness voxel changed state. Must be conservative: false
  /// promises that check() would still not return kFree for it. Thread-safe like check().
  virtual bool witness_changed(const ConfigCheck& check) const = 0;
  /// check(q_rad), and appends to *cells (not cleared; duplicates allowed) every cell in which
  /// a voxel that decides the status of q_rad may lie: a superset is fine, a missing cell is not.
  /// Thread-safe like check(). The default appends nothing.
  virtual ConfigCheck check_with_cells(const JointVector& q_rad,
                                       std::vector<std::uint32_t>* cells) const {
    (void)cells;
    return check(q_rad);
  }
  /// For a configuration that was free at the previous SbicPrm::update() (or build()) with
  /// this oracle: the same as check_with_cells(q_rad, cells), which it may compute faster, by
  /// skipping the body's full check when the body cannot reach a voxel that turned occupied
  /// since (a free body met only free voxels, and free voxels only ever turn occupied).
  /// Thread-safe like check(). The default is check_with_cells().
  virtual ConfigCheck recheck_with_cells(const JointVector& q_rad,
                                         std::vector<std::uint32_t>* cells) const {
    return check_with_cells(q_rad, cells);
  }
  /// The cells (ascending, unique) in which some voxel turned from free to occupied since the
  /// previous SbicPrm::update() (or build()) with this oracle. The default: none.
  virtual const std::vector<std::uint32_t>& blocked_cells() const {
    static const std::vector<std::uint32_t> kNone;
    return kNone;
  }
};

struct SbicPrmConfig {
  /// C-space samples placed by build(), > 0 (the paper's roadmap has 6000).
  int num_samples = 6000;
  /// A node becoming free is connected to its k nearest free nodes (joint-space L2), and to
  /// every free node of which it becomes one of the k nearest; >= 1.
  int k_neighbors = 10;
  /// Local planner resolution: an edge is checked at equal steps of at most this on every joint,
  /// radians, > 0. The paper's 1 degree.
  double max_step_rad = deg_to_rad(1.0);
  /// Neighbours farther than this (joint-space L2, radians) are not connected (> 0; infinity:
  /// no limit). Long edges cost many checks (an edge of L_inf length L has L / max_step_rad
  /// steps) and are the most likely to be blocked.
  double max_edge_length_rad = std::numeric_limits<double>::infinity();
  /// Seed of the sampler: the same seed gives the same samples, roadmap and paths.
  std::uint64_t seed = 1;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// How a path query ended (OMPL PlannerStatus style: converts to true only when found).
enum class PathStatus : std::uint8_t {
  kFound = 0,
  kNoPath = 1,       ///< the two nodes lie in different connected components of free edges
  kInvalidNode = 2,  ///< a node id is out of range
};

const char* to_string(PathStatus status);

struct PathResult {
  PathStatus status = PathStatus::kNoPath;
  /// Node ids along the path, first = from, last = to (empty unless kFound).
  std::vector<int> nodes;
  /// Their configurations (radians). Consecutive ones are joined by a free roadmap edge: every
  /// configuration a + (b - a) * i / n, i = 0..n, n = ceil(max_j |b_j - a_j| / max_step_rad),
  /// was checked free. An executor moving along straight joint-space segments between them
  /// follows checked configurations up to that resolution.
  std::vector<JointVector> waypoints_rad;
  /// Sum of the joint-space L2 lengths of the edges, radians.
  double length_rad = 0.0;

  explicit operator bool() const { return status == PathStatus::kFound; }
};

/// What one build(), update() or add_node() did (for the report and the tests).
struct RoadmapStats {
  std::size_t samples_checked = 0;     ///< sample statuses computed (update: the re-checked L_u)
  std::size_t samples_newly_free = 0;  ///< samples that became roadmap nodes
  std::size_t samples_discarded = 0;   ///< samples found in collision (dropped for good)
  std::size_t edges_rechecked = 0;     ///< unknown edges re-checked because their witness changed
  std::size_t edges_newly_free = 0;    ///< of those, now free
  std::size_t edges_new = 0;           ///< new node pairs checked (new nodes and their neighbours)
  std::size_t edges_new_free = 0;      ///< of those, free
  std::size_t config_checks = 0;       ///< calls of ConfigOracle::check (the work done)
  /// Invalidation (update() with blocked cells): free nodes and free edges whose bodies reach a
  /// blocked cell, re-checked; and of those, the ones no longer free (removed from the roadmap).
  std::size_t stale_nodes_rechecked = 0;
  std::size_t stale_nodes_removed = 0;
  std::size_t stale_edges_rechecked = 0;
  std::size_t stale_edges_removed = 0;

  RoadmapStats& operator+=(const RoadmapStats& o) {
    samples_checked += o.samples_checked;
    samples_newly_free += o.samples_newly_free;
    samples_discarded += o.samples_discarded;
    edges_rechecked += o.edges_rechecked;
    edges_newly_free += o.edges_newly_free;
    edges_new += o.edges_new;
    edges_new_free += o.edges_new_free;
    config_checks += o.config_checks;
    stale_nodes_rechecked += o.stale_nodes_rechecked;
    stale_nodes_removed += o.stale_nodes_removed;
    stale_edges_rechecked += o.stale_edges_rechecked;
    stale_edges_removed += o.stale_edges_removed;
    return *this;
  }
};

/// The roadmap. Nodes are the free configurations (samples and added ones), numbered 0, 1, ...
/// in the order they became free; edges are free local-planner segments between them, weighted
/// by their joint-space L2 length.
///
/// Sampling box: per joint a window of width at most 2 pi inside the joint limits, [-pi, pi]
/// when the limits contain it (the presets' +-360 degrees), else shifted the least to fit. Angles
/// q and q + 2 pi put the arm in the same pose, so a wider box would spread the samples over
/// repeated poses (32-fold for five +-360-degree joints) without reaching any new one, and the
/// straight-line planner would still treat the copies as distant. Centring it on 0 keeps the
/// cable winding small. Added nodes (add_node) may lie anywhere within the joint limits.
///
/// Edges: a node that becomes free is paired with its k nearest free nodes and with every free
/// node of which it becomes one of the k nearest (ties broken by node id); pairs longer than
/// max_edge_length_rad are skipped. A pair is checked once: the interior steps of the local
/// planner in bisection order (midpoint first), stopping at the first step that is not free;
/// the edge is free if all are free, in collision if that step collides, unknown otherwise
/// (then it keeps the step and its witness, and a later re-check resumes there: the steps before
/// it stay free). An unknown edge may thus also hold colliding steps beyond the unknown one.
/// Incremental versus a rebuild: with a monotone map (see ConfigOracle), the roadmap after
/// updates has the same nodes as a build() from scratch on the final map with the same seed,
/// and every edge of it (barring exact distance ties, broken by node id, and ids differ between
/// the two); it may hold more edges, pairs that were among the k nearest when made, so its
/// components are unions of the rebuild's. Its L_u may keep samples a
/// fresh check would find in collision: their witness is still unknown, so they are not asked.
///
/// Determinism: the same seed and oracle answers give the same roadmap and paths at any
/// parallelism.threads (checks run in parallel into per-item slots, merged in a fixed order;
/// neighbour queries are exact and run serially). Not thread-safe itself: one call at a time.
class SbicPrm {
 public:
  /// @throws std::invalid_argument if !config.is_valid() (the message names the field) or a
  /// joint limit has hi <= lo.
  SbicPrm(const RobotConfig& robot, SbicPrmConfig config);
  ~SbicPrm();
  SbicPrm(SbicPrm&&) noexcept;
  SbicPrm& operator=(SbicPrm&&) noexcept;

  /// Discards any roadmap, places config.num_samples samples in the sampling box, classifies
  /// them (free: node; unknown: list L_u; in collision: dropped) and connects the free ones.
  RoadmapStats build(const ConfigOracle& oracle, Parallelism parallelism);
  /// After a map update: re-checks the samples of L_u and the unknown edges whose witness
  /// changed (oracle.witness_changed), makes the newly free samples nodes and connects them.
  /// With no witness changed it checks nothing.
  ///
  /// Stale results first, when oracle.blocked_cells() is not empty: every free node and every
  /// free edge whose body (at any step, as check_with_cells() reported it when it was checked)
  /// reaches a blocked cell is checked again, nodes as a whole and edges at every interior step.
  /// A node no longer free is removed (with its edges; its id stays, see node_removed()); an
  /// edge no longer free leaves the roadmap (unknown: it joins the unknown edges, to be resumed
  /// when its witness changes; in collision: dropped for good). Unknown edges that reach a
  /// blocked cell restart their local planner from the first step when next re-checked.
  /// Nodes and edges whose bodies reach no blocked cell are not checked.
  RoadmapStats update(const ConfigOracle& oracle, Parallelism parallelism);
  /// Adds more samples, classified like build()'s: the free ones become nodes and are connected,
  /// the unknown ones join L_u, the colliding ones are dropped. For sampling densely where the
  /// robot is (the assumed free region around home), which uniform samples over the whole
  /// C-space reach only rarely. Samples outside the joint limits are ignored.
  RoadmapStats add_samples(const std::vector<JointVector>& samples_rad, const ConfigOracle& oracle,
                           Parallelism parallelism);
  /// Adds q_rad (e.g. the robot's current configuration or a goal view configuration) as a node
  /// if it is within the joint limits and oracle.check says free, connecting it like a new
  /// sample; returns its node id, or -1 (nothing changes). If q_rad equals a node that is not
  /// removed exactly, returns that node's id and checks nothing. `stats`, if given, receives the work.
  int add_node(const JointVector& q_rad, const ConfigOracle& oracle,
               Parallelism parallelism = Parallelism{1}, RoadmapStats* stats = nullptr);

  /// Adds every configuration of `path_rad` as a node (as add_node() does: with its k nearest
  /// edges) and joins each consecutive pair by an edge, checked by the local planner like any
  /// other (for a path found by another planner, stages/tree_connect.h). Returns the node ids
  /// along the path (consecutive duplicates merged), or empty if a configuration is not free or
  /// a consecutive pair's edge is not; the nodes and edges found free stay either way.
  std::vector<int> add_path(const std::vector<JointVector>& path_rad, const ConfigOracle& oracle,
                            Parallelism parallelism = Parallelism{1},
                            RoadmapStats* stats = nullptr);

  /// Shortest path along free edges (Dijkstra on edge length) from node `from` to node `to`.
  PathResult shortest_path(int from_node, int to_node) const;
  /// The node ids (ascending) of the connected component of `node` (free edges); empty if the
  /// id is out of range.
  std::vector<int> component(int node) const;

  /// Node ids ever given, removed ones included (ids are never reused).
  int num_nodes() const;
  /// True if node `id` was removed by update() (its body now meets an occupied voxel): it has
  /// no edges and is never connected again. id checked.
  bool node_removed(int id) const;
  /// Configuration of node `id` (radians); id in [0, num_nodes()), checked.
  const JointVector& node(int id) const;
  /// Node ids joined to `id` by a free edge, in the order the edges were made; id checked.
  std::vector<int> neighbors(int id) const;
  /// The free edges as node-id pairs (a < b), in the order they became free.
  std::vector<std::pair<int, int>> free_edges() const;
  std::size_t num_free_edges() const;
  std::size_t num_unknown_edges() const;
  /// Size of L_u: samples whose status is unknown.
  std::size_t num_unknown_samples() const;
  /// Configuration of the i-th sample of L_u (i < num_unknown_samples(), checked), radians.
  const JointVector& unknown_sample(std::size_t i) const;
  /// The sampling box (see the class comment), radians.
  const std::array<JointLimit, 6>& sampling_box() const;
  const SbicPrmConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace insitu
