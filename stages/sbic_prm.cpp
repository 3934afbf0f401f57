/// @file
/// SbicPrm: the roadmap's construction (sampling, classification), the connection of new nodes
/// (k nearest, local planner) and the queries. The incremental update after a map change is in
/// sbic_prm_update.cpp; the state both share is in sbic_prm_internal.h.

#include "stages/sbic_prm.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <queue>
#include <stdexcept>
#include <unordered_map>

#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/datastructures/NearestNeighborsGNAT.h>

#include "stages/sbic_prm_internal.h"

namespace insitu {

using detail::for_each_strided;
using detail::Neighbor;
using detail::pair_key;
using detail::sort_unique;

namespace {

/// OMPL's uniform sampler of a RealVectorStateSpace with an explicit seed. StateSampler's RNG is
/// protected and seeded from OMPL's process-wide seed generator; ompl::RNG::setLocalSeed (OMPL
/// >= 1.2) restarts it from our seed, so the samples depend on SbicPrmConfig::seed alone.
class SeededRealVectorSampler : public ob::RealVectorStateSampler {
 public:
  SeededRealVectorSampler(const ob::StateSpace* space, std::uint64_t seed)
      : ob::RealVectorStateSampler(space) {
    // ompl::RNG runs a std::mt19937 (32-bit seed): fold the 64 bits rather than drop half.
    rng_.setLocalSeed(static_cast<std::uint32_t>(seed ^ (seed >> 32)));
  }
};

/// A set of cell ids as a bitmap that grows to the largest id seen, for collecting the distinct
/// cells of an edge's many steps (most of them repeat from step to step) without sorting them
/// all. clear(cells) empties it by the ids it holds.
class CellBits {
 public:
  /// Adds `cell`; true if it was not there.
  bool insert(std::uint32_t cell) {
    const std::size_t word = cell >> 6;
    if (word >= words_.size()) words_.resize(word + 1, 0);
    const std::uint64_t bit = std::uint64_t{1} << (cell & 63);
    if ((words_[word] & bit) != 0) return false;
    words_[word] |= bit;
    return true;
  }
  void clear(const std::vector<std::uint32_t>& cells) {
    for (std::uint32_t cell : cells) words_[cell >> 6] = 0;
  }

 private:
  std::vector<std::uint64_t> words_;
};

/// The interior step indices 1..n-1 of an edge of n segments, coarse to fine: n/2 first, then
/// the midpoints of the two halves, and so on. A blocked edge usually shows it at one of the
/// first few, long before a sequential sweep would reach the obstacle.
std::vector<int> bisection_order(int n) {
  std::vector<int> order;
  order.reserve(n > 1 ? n - 1 : 0);
  std::deque<std::pair<int, int>> intervals{{0, n}};
  while (!intervals.empty()) {
    const auto [lo, hi] = intervals.front();
    intervals.pop_front();
    if (hi - lo < 2) continue;
    const int mid = lo + (hi - lo) / 2;
    order.push_back(mid);
    intervals.emplace_back(lo, mid);
    intervals.emplace_back(mid, hi);
  }
  return order;
}

}  // namespace

const char* to_string(PathStatus status) {
  switch (status) {
    case PathStatus::kFound: return "found";
    case PathStatus::kNoPath: return "no_path";
    case PathStatus::kInvalidNode: return "invalid_node";
  }
  return "?";
}

bool SbicPrmConfig::is_valid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (num_samples <= 0) return fail("num_samples must be > 0");
  if (k_neighbors < 1) return fail("k_neighbors must be >= 1");
  if (!(max_step_rad > 0.0) || !std::isfinite(max_step_rad))
    return fail("max_step_rad must be > 0");
  if (!(max_edge_length_rad > 0.0)) return fail("max_edge_length_rad must be > 0");
  return true;
}

SbicPrm::Impl::Impl(const RobotConfig& robot, SbicPrmConfig cfg) : config(cfg) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("SbicPrmConfig: " + error);
  ob::RealVectorBounds bounds(6);
  for (int j = 0; j < 6; ++j) {
    const JointLimit& limit = robot.joint_limits[j];
    if (!(limit.hi_rad > limit.lo_rad) || !std::isfinite(limit.lo_rad) ||
        !std::isfinite(limit.hi_rad))
      throw std::invalid_argument("SbicPrm: joint_limits[" + std::to_string(j) +
                                  "] must have lo < hi");
    limits[j] = limit;
    if (limit.hi_rad - limit.lo_rad <= 2.0 * kPi) {
      box[j] = limit;
    } else {
      const double centre = std::clamp(0.0, limit.lo_rad + kPi, limit.hi_rad - kPi);
      box[j] = {centre - kPi, centre + kPi};
    }
    bounds.setLow(j, box[j].lo_rad);
    bounds.setHigh(j, box[j].hi_rad);
  }
  space = std::make_shared<ob::RealVectorStateSpace>(6);
  space->setBounds(bounds);
  space->setup();
  reset();
}

SbicPrm::Impl::~Impl() { release_states(); }

void SbicPrm::Impl::release_states() {
  for (ob::State* state : states) space->freeState(state);
  states.clear();
}

void SbicPrm::Impl::reset() {
  release_states();
  nodes.clear();
  node_cells.clear();
  removed.clear();
  knn.clear();
  adjacency.clear();
  unknown_samples.clear();
  edges.clear();
  edge_of_pair.clear();
  unknown_edges.clear();
  free_edge_list.clear();
  // GNAT's pivots are chosen with its own unseeded RNG, so its tree shape varies from run to
  // run; its k-nearest answers are exact, and nearest() below orders them by (distance, id)
  // and resolves a tie at the k-th place, so the neighbour sets never depend on the shape.
  nn = std::make_unique<ompl::NearestNeighborsGNAT<int>>();
  nn->setDistanceFunction([this](const int& a, const int& b) { return distance(a, b); });
}

int SbicPrm::Impl::push_node(const JointVector& q_rad, std::vector<std::uint32_t> cells) {
  ob::State* state = space->allocState();
  auto* values = state->as<ob::RealVectorStateSpace::StateType>()->values;
  std::copy(q_rad.begin(), q_rad.end(), values);
  states.push_back(state);
  nodes.push_back(q_rad);
  sort_unique(&cells);
  node_cells.push_back(std::move(cells));
  removed.push_back(0);
  knn.emplace_back();
  adjacency.emplace_back();
  return static_cast<int>(nodes.size()) - 1;
}

std::vector<Neighbor> SbicPrm::Impl::nearest(int id) const {
  const std::size_t k = static_cast<std::size_t>(config.k_neighbors);
  std::vector<int> found;
  // Itself, k others, and one more to see whether the k-th place is tied.
  nn->nearestK(id, k + 2, found);
  auto to_neighbors = [&](const std::vector<int>& ids) {
    std::vector<Neighbor> list;
    list.reserve(ids.size());
    for (int other : ids)
      if (other != id) list.push_back({distance(id, other), other});
    std::sort(list.begin(), list.end());
    return list;
  };
  std::vector<Neighbor> list = to_neighbors(found);
  // A tie (or a near-tie: GNAT's triangle-inequality pruning is exact only up to rounding) at
  // the k-th place: GNAT kept an arbitrary subset of the tied nodes. Gather them all with a
  // radius query a little wider than the k-th distance, then order exactly.
  constexpr double kTieTolerance = 1e-9;  // relative
  if (list.size() > k && list[k].distance_rad <= list[k - 1].distance_rad * (1.0 + kTieTolerance)) {
    nn->nearestR(id, list[k - 1].distance_rad * (1.0 + 2.0 * kTieTolerance), found);
    list = to_neighbors(found);
  }
  if (list.size() > k) list.resize(k);
  return list;
}

void SbicPrm::Impl::connect_new_nodes(int first, Parallelism parallelism,
                                      std::vector<int>* to_check) {
  const int n = static_cast<int>(nodes.size());
  const std::size_t k = static_cast<std::size_t>(config.k_neighbors);
  std::vector<std::pair<int, int>> pairs;
  if (first > 0 && first < n) {
    // Reverse k-nearest: the old nodes' lists change only by the new nodes, so a scan of the
    // new ones (n_old x n_new distances) suffices; each old node writes its own slot.
    std::vector<std::vector<Neighbor>> merged(static_cast<std::size_t>(first));
    std::vector<std::uint8_t> changed(static_cast<std::size_t>(first), 0);
    parallel_for(static_cast<std::size_t>(first), parallelism, [&](std::size_t a) {
      if (removed[a]) return;
      const std::vector<Neighbor>& list = knn[a];
      std::vector<Neighbor> joined;
      for (int b = first; b < n; ++b) {
        const Neighbor candidate{distance(static_cast<int>(a), b), b};
        if (list.size() < k || candidate < list.back()) joined.push_back(candidate);
      }
      if (joined.empty()) return;
      joined.insert(joined.end(), list.begin(), list.end());
      std::sort(joined.begin(), joined.end());
      if (joined.size() > k) joined.resize(k);
      merged[a] = std::move(joined);
      changed[a] = 1;
    });
    for (int a = 0; a < first; ++a) {
      if (!changed[a]) continue;
      knn[a] = std::move(merged[a]);
      for (const Neighbor& neighbor : knn[a])
        if (neighbor.id >= first) pairs.emplace_back(a, neighbor.id);
    }
  }
  for (int b = first; b < n; ++b) {
    knn[b] = nearest(b);
    for (const Neighbor& neighbor : knn[b]) pairs.emplace_back(b, neighbor.id);
  }
  for (auto [a, b] : pairs) {
    if (a > b) std::swap(a, b);
    const std::uint64_t key = pair_key(a, b);
    if (edge_of_pair.count(key) != 0) continue;
    const double length_rad = distance(a, b);
    if (length_rad > config.max_edge_length_rad) continue;
    to_check->push_back(make_edge(a, b, length_rad));
  }
}

int SbicPrm::Impl::make_edge(int a, int b, double length_rad) {
  Edge edge;
  edge.a = a;
  edge.b = b;
  edge.length_rad = length_rad;
  double linf_rad = 0.0;
  for (int j = 0; j < 6; ++j) linf_rad = std::max(linf_rad, std::abs(nodes[b][j] - nodes[a][j]));
  edge.segments = std::max(1, static_cast<int>(std::ceil(linf_rad / config.max_step_rad)));
  const int id = static_cast<int>(edges.size());
  edges.push_back(edge);
  edge_of_pair.emplace(pair_key(a, b), id);
  return id;
}

void SbicPrm::Impl::ensure_orders(const std::vector<int>& ids) {
  for (int id : ids) {
    const int segments = edges[id].segments;
    if (static_cast<int>(orders.size()) <= segments) orders.resize(segments + 1);
    if (orders[segments].empty() && segments > 1) orders[segments] = bisection_order(segments);
  }
}

std::size_t SbicPrm::Impl::check_edges(const std::vector<int>& ids, const ConfigOracle& oracle,
                                       Parallelism parallelism, bool were_free) {
  ensure_orders(ids);
  std::vector<std::size_t> checks(ids.size(), 0);
  const std::size_t tasks =
      std::min(ids.size(), static_cast<std::size_t>(std::max(1, parallelism.threads)));
  std::vector<ob::State*> scratch(tasks);
  for (ob::State*& state : scratch) state = space->allocState();
  std::vector<CellBits> seen(tasks);
  for_each_strided(ids.size(), parallelism, [&](std::size_t task, std::size_t i) {
    ob::State* step = scratch[task];
    const double* step_values = step->as<ob::RealVectorStateSpace::StateType>()->values;
    JointVector q_rad{};
    Edge& edge = edges[ids[i]];
    const std::vector<int>& steps = order(edge.segments);
    const double n = edge.segments;
    // edge.cells is sorted and distinct (empty, or from an earlier, unfinished check); each
    // step appends its cells, and only those not seen before are kept.
    std::vector<std::uint32_t>& cells = edge.cells;
    CellBits& distinct = seen[task];
    for (std::uint32_t cell : cells) distinct.insert(cell);
    edge.status = ConfigStatus::kFree;
    for (; edge.resume < static_cast<int>(steps.size()); ++edge.resume) {
      space->interpolate(states[edge.a], states[edge.b], steps[edge.resume] / n, step);
      std::copy(step_values, step_values + 6, q_rad.begin());
      const std::size_t before = cells.size();
      const ConfigCheck result = were_free ? oracle.recheck_with_cells(q_rad, &cells)
                                           : oracle.check_with_cells(q_rad, &cells);
      std::size_t kept = before;
      for (std::size_t c = before; c < cells.size(); ++c)
        if (distinct.insert(cells[c])) cells[kept++] = cells[c];
      cells.resize(kept);
      ++checks[i];
      if (result.status != ConfigStatus::kFree) {
        edge.status = result.status;
        edge.blocker = result;
        break;
      }
    }
    distinct.clear(cells);
    if (edge.status == ConfigStatus::kFree) edge.blocker = ConfigCheck{};
    if (edge.status == ConfigStatus::kCollision)
      std::vector<std::uint32_t>().swap(cells);
    else
      std::sort(cells.begin(), cells.end());
  });
  for (ob::State* state : scratch) space->freeState(state);
  std::size_t total = 0;
  for (std::size_t c : checks) total += c;
  return total;
}

void SbicPrm::Impl::commit_free_edge(int id) {
  const Edge& edge = edges[id];
  adjacency[edge.a].emplace_back(edge.b, id);
  adjacency[edge.b].emplace_back(edge.a, id);
  free_edge_list.emplace_back(edge.a, edge.b);
}

std::size_t SbicPrm::Impl::file_edges(const std::vector<int>& ids,
                                      std::vector<int>* still_unknown) {
  std::size_t free = 0;
  for (int id : ids) {
    Edge& edge = edges[id];
    if (removed[edge.a] || removed[edge.b]) {
      edge.status = ConfigStatus::kCollision;
      std::vector<std::uint32_t>().swap(edge.cells);
      continue;
    }
    switch (edge.status) {
      case ConfigStatus::kFree:
        commit_free_edge(id);
        ++free;
        break;
      case ConfigStatus::kUnknown: still_unknown->push_back(id); break;
      case ConfigStatus::kCollision: break;
    }
  }
  return free;
}

void SbicPrm::Impl::classify(const std::vector<JointVector>& samples, const ConfigOracle& oracle,
                             Parallelism parallelism, RoadmapStats* stats) {
  std::vector<ConfigCheck> results(samples.size());
  std::vector<std::vector<std::uint32_t>> cells(samples.size());
  for_each_strided(samples.size(), parallelism, [&](std::size_t, std::size_t i) {
    results[i] = oracle.check_with_cells(samples[i], &cells[i]);
  });
  stats->samples_checked += samples.size();
  stats->config_checks += samples.size();
  for (std::size_t i = 0; i < samples.size(); ++i) {
    switch (results[i].status) {
      case ConfigStatus::kFree:
        push_node(samples[i], std::move(cells[i]));
        ++stats->samples_newly_free;
        break;
      case ConfigStatus::kUnknown: unknown_samples.push_back({samples[i], results[i]}); break;
      case ConfigStatus::kCollision: ++stats->samples_discarded; break;
    }
  }
}

void SbicPrm::Impl::connect_from(int first, const ConfigOracle& oracle, Parallelism parallelism,
                                 RoadmapStats* stats) {
  add_to_nn(first);
  std::vector<int> to_check;
  connect_new_nodes(first, parallelism, &to_check);
  stats->edges_new += to_check.size();
  stats->config_checks += check_edges(to_check, oracle, parallelism);
  std::vector<int> unknown;
  stats->edges_new_free += file_edges(to_check, &unknown);
  unknown_edges.insert(unknown_edges.end(), unknown.begin(), unknown.end());
  std::sort(unknown_edges.begin(), unknown_edges.end());
}

void SbicPrm::Impl::add_to_nn(int first) {
  std::vector<int> ids;
  for (int id = first; id < static_cast<int>(nodes.size()); ++id) ids.push_back(id);
  if (!ids.empty()) nn->add(ids);
}

SbicPrm::SbicPrm(const RobotConfig& robot, SbicPrmConfig config)
    : impl_(std::make_unique<Impl>(robot, config)) {}
SbicPrm::~SbicPrm() = default;
SbicPrm::SbicPrm(SbicPrm&&) noexcept = default;
SbicPrm& SbicPrm::operator=(SbicPrm&&) noexcept = default;

RoadmapStats SbicPrm::build(const ConfigOracle& oracle, Parallelism parallelism) {
  Impl& m = *impl_;
  m.reset();
  RoadmapStats stats;
  const std::size_t n = static_cast<std::size_t>(m.config.num_samples);

  std::vector<JointVector> samples(n);
  {
    SeededRealVectorSampler sampler(m.space.get(), m.config.seed);
    ob::State* state = m.space->allocState();
    const double* values = state->as<ob::RealVectorStateSpace::StateType>()->values;
    for (JointVector& q : samples) {
      sampler.sampleUniform(state);
      std::copy(values, values + 6, q.begin());
    }
    m.space->freeState(state);
  }
  m.classify(samples, oracle, parallelism, &stats);
  m.connect_from(0, oracle, parallelism, &stats);
  return stats;
}

RoadmapStats SbicPrm::add_samples(const std::vector<JointVector>& samples_rad,
                                  const ConfigOracle& oracle, Parallelism parallelism) {
  Impl& m = *impl_;
  RoadmapStats stats;
  std::vector<JointVector> samples;
  samples.reserve(samples_rad.size());
  for (const JointVector& q : samples_rad) {
    bool inside = true;
    for (int j = 0; j < 6; ++j)
      inside = inside && q[j] >= m.limits[j].lo_rad && q[j] <= m.limits[j].hi_rad;
    if (inside) samples.push_back(q);
  }
  const int first_new = m.num_nodes_int();
  m.classify(samples, oracle, parallelism, &stats);
  m.connect_from(first_new, oracle, parallelism, &stats);
  return stats;
}

int SbicPrm::add_node(const JointVector& q_rad, const ConfigOracle& oracle, Parallelism parallelism,
                      RoadmapStats* stats_out) {
  Impl& m = *impl_;
  RoadmapStats stats;
  for (int j = 0; j < 6; ++j) {
    if (!(q_rad[j] >= m.limits[j].lo_rad && q_rad[j] <= m.limits[j].hi_rad)) {
      if (stats_out != nullptr) *stats_out = stats;
      return -1;
    }
  }
  // An exact copy of a node is that node (a caller may add the same goal scan after scan).
  for (int id = 0; id < m.num_nodes_int(); ++id) {
    if (!m.removed[id] && m.nodes[id] == q_rad) {
      if (stats_out != nullptr) *stats_out = stats;
      return id;
    }
  }
  std::vector<std::uint32_t> cells;
  const ConfigCheck check = oracle.check_with_cells(q_rad, &cells);
  stats.samples_checked = 1;
  stats.config_checks = 1;
  if (check.status != ConfigStatus::kFree) {
    if (stats_out != nullptr) *stats_out = stats;
    return -1;
  }
  const int id = m.push_node(q_rad, std::move(cells));
  m.connect_from(id, oracle, parallelism, &stats);
  if (stats_out != nullptr) *stats_out = stats;
  return id;
}

std::vector<int> SbicPrm::add_path(const std::vector<JointVector>& path_rad,
                                   const ConfigOracle& oracle, Parallelism parallelism,
                                   RoadmapStats* stats_out) {
  Impl& m = *impl_;
  RoadmapStats stats;
  std::vector<int> ids;
  bool joined = true;
  for (const JointVector& q : path_rad) {
    RoadmapStats one;
    const int id = add_node(q, oracle, parallelism, &one);
    stats += one;
    if (id < 0) {
      joined = false;
      break;
    }
    if (ids.empty() || ids.back() != id) ids.push_back(id);
  }
  // Each consecutive pair joined by a free edge: the one connect_from() made, or a new one.
  std::vector<int> to_check;
  for (std::size_t i = 1; joined && i < ids.size(); ++i) {
    const int a = std::min(ids[i - 1], ids[i]);
    const int b = std::max(ids[i - 1], ids[i]);
    const auto made = m.edge_of_pair.find(pair_key(a, b));
    if (made == m.edge_of_pair.end())
      to_check.push_back(m.make_edge(a, b, m.distance(a, b)));
    else if (m.edges[made->second].status != ConfigStatus::kFree)
      joined = false;
  }
  if (!to_check.empty()) {
    stats.edges_new += to_check.size();
    stats.config_checks += m.check_edges(to_check, oracle, parallelism);
    std::vector<int> unknown;
    const std::size_t free = m.file_edges(to_check, &unknown);
    stats.edges_new_free += free;
    m.unknown_edges.insert(m.unknown_edges.end(), unknown.begin(), unknown.end());
    std::sort(m.unknown_edges.begin(), m.unknown_edges.end());
    if (free != to_check.size()) joined = false;
  }
  if (stats_out != nullptr) *stats_out = stats;
  if (!joined) ids.clear();
  return ids;
}

PathResult SbicPrm::shortest_path(int from_node, int to_node) const {
  const Impl& m = *impl_;
  PathResult result;
  const int n = m.num_nodes_int();
  if (from_node < 0 || from_node >= n || to_node < 0 || to_node >= n) {
    result.status = PathStatus::kInvalidNode;
    return result;
  }
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> cost(n, kInf);
  std::vector<int> previous(n, -1);
  // (cost, node) pairs: equal costs pop by node id, so ties resolve the same way every run.
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  cost[from_node] = 0.0;
  open.emplace(0.0, from_node);
  while (!open.empty()) {
    const auto [c, u] = open.top();
    open.pop();
    if (c > cost[u]) continue;
    if (u == to_node) break;
    for (const auto& [v, edge] : m.adjacency[u]) {
      const double candidate = c + m.edges[edge].length_rad;
      if (candidate < cost[v]) {
        cost[v] = candidate;
        previous[v] = u;
        open.emplace(candidate, v);
      }
    }
  }
  if (cost[to_node] == kInf) {
    result.status = PathStatus::kNoPath;
    return result;
  }
  for (int v = to_node; v != -1; v = previous[v]) result.nodes.push_back(v);
  std::reverse(result.nodes.begin(), result.nodes.end());
  for (int v : result.nodes) result.waypoints_rad.push_back(m.nodes[v]);
  result.length_rad = cost[to_node];
  result.status = PathStatus::kFound;
  return result;
}

std::vector<int> SbicPrm::component(int node) const {
  const Impl& m = *impl_;
  std::vector<int> members;
  if (node < 0 || node >= m.num_nodes_int()) return members;
  std::vector<std::uint8_t> seen(m.nodes.size(), 0);
  seen[node] = 1;
  members.push_back(node);
  for (std::size_t i = 0; i < members.size(); ++i) {
    for (const auto& [v, edge] : m.adjacency[members[i]]) {
      if (seen[v]) continue;
      seen[v] = 1;
      members.push_back(v);
    }
  }
  std::sort(members.begin(), members.end());
  return members;
}

int SbicPrm::num_nodes() const { return impl_->num_nodes_int(); }

bool SbicPrm::node_removed(int id) const {
  if (id < 0 || id >= impl_->num_nodes_int())
    throw std::out_of_range("SbicPrm::node_removed: id " + std::to_string(id) + " out of range");
  return impl_->removed[id] != 0;
}

const JointVector& SbicPrm::node(int id) const {
  if (id < 0 || id >= impl_->num_nodes_int())
    throw std::out_of_range("SbicPrm::node: id " + std::to_string(id) + " out of range");
  return impl_->nodes[id];
}

std::vector<int> SbicPrm::neighbors(int id) const {
  if (id < 0 || id >= impl_->num_nodes_int())
    throw std::out_of_range("SbicPrm::neighbors: id " + std::to_string(id) + " out of range");
  std::vector<int> out;
  for (const auto& [v, edge] : impl_->adjacency[id]) out.push_back(v);
  return out;
}

std::vector<std::pair<int, int>> SbicPrm::free_edges() const { return impl_->free_edge_list; }
std::size_t SbicPrm::num_free_edges() const { return impl_->free_edge_list.size(); }
std::size_t SbicPrm::num_unknown_edges() const { return impl_->unknown_edges.size(); }
std::size_t SbicPrm::num_unknown_samples() const { return impl_->unknown_samples.size(); }
const JointVector& SbicPrm::unknown_sample(std::size_t i) const {
  if (i >= impl_->unknown_samples.size())
    throw std::out_of_range("SbicPrm::unknown_sample: " + std::to_string(i) + " of " +
                            std::to_string(impl_->unknown_samples.size()));
  return impl_->unknown_samples[i].q_rad;
}

const std::array<JointLimit, 6>& SbicPrm::sampling_box() const { return impl_->box; }
const SbicPrmConfig& SbicPrm::config() const { return impl_->config; }

}  // namespace insitu
