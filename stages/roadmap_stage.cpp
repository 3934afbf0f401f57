#include "stages/roadmap_stage.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <random>

#include "kernels/arm_geometry.h"
#include "schemas/voxel_grid.h"
#include "stages/path_search.h"

namespace insitu {
namespace {

using Clock = std::chrono::steady_clock;

/// Milliseconds from t0 to now, for RoadmapPhases.
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace

MapOracle::MapOracle(const ArmMapChecker& checker, const RobotConfig& robot, const Pose& X_FS)
    : checker_(checker), robot_(robot), X_FS_(X_FS) {
  const Eigen::Vector3i& dims = checker_.map().dims();
  for (int a = 0; a < 3; ++a) cell_dims_[a] = (dims[a] + kCellVoxels - 1) / kCellVoxels;
}

namespace {

/// Calls fn(lo, hi) with the voxel box (inclusive, clamped to the grid) of each capsule that
/// ArmMapChecker counts (all but the fixed shoulder column), inflated by its radius, the margin
/// and one voxel, that overlaps the grid: every voxel the body meets lies in one of them.
/// Returns false if a counted capsule is degenerate (an empty body, or NaN: never free).
template <class Fn>
bool for_each_body_box(const std::array<Capsule, kNumArmCapsules>& capsules, const VoxelGrid& map,
                       double margin_m, Fn&& fn) {
  const double res = map.resolution_m();
  const Eigen::Vector3i& dims = map.dims();
  bool whole = true;
  for (int c = kCapsuleShoulderHousing; c < kNumArmCapsules; ++c) {
    const Capsule& capsule = capsules[c];
    const double reach_m = capsule.radius_m + margin_m;
    if (!(reach_m >= 0.0)) {
      whole = false;
      continue;
    }
    const Eigen::Vector3d lo_W = capsule.a_W.cwiseMin(capsule.b_W).array() - (reach_m + res);
    const Eigen::Vector3d hi_W = capsule.a_W.cwiseMax(capsule.b_W).array() + (reach_m + res);
    Eigen::Vector3i lo, hi;
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      const double l = std::floor((lo_W[a] - map.origin_W()[a]) / res);
      const double h = std::floor((hi_W[a] - map.origin_W()[a]) / res);
      if (!(h >= 0.0) || !(l < dims[a])) inside = false;
      lo[a] = static_cast<int>(std::clamp(l, 0.0, dims[a] - 1.0));
      hi[a] = static_cast<int>(std::clamp(h, 0.0, dims[a] - 1.0));
    }
    if (inside) fn(lo, hi);
  }
  return whole;
}

}  // namespace

void MapOracle::append_cells(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi,
                             std::vector<std::uint32_t>* cells) const {
  const Eigen::Vector3i clo = lo / kCellVoxels;
  const Eigen::Vector3i chi = hi / kCellVoxels;
  for (int z = clo.z(); z <= chi.z(); ++z)
    for (int y = clo.y(); y <= chi.y(); ++y)
      for (int x = clo.x(); x <= chi.x(); ++x)
        cells->push_back(static_cast<std::uint32_t>(x + cell_dims_.x() * (y + cell_dims_.y() * z)));
}

ConfigCheck MapOracle::check_with_cells(const JointVector& q_rad,
                                        std::vector<std::uint32_t>* cells) const {
  std::array<Capsule, kNumArmCapsules> capsules;
  arm_capsules(robot_, X_FS_, q_rad, capsules.data());
  for_each_body_box(capsules, checker_.map(), checker_.config().margin_m,
                    [&](const Eigen::Vector3i& lo, const Eigen::Vector3i& hi) {
                      append_cells(lo, hi, cells);
                    });
  return checker_.check(capsules.data());
}

ConfigCheck MapOracle::recheck_with_cells(const JointVector& q_rad,
                                          std::vector<std::uint32_t>* cells) const {
  std::array<Capsule, kNumArmCapsules> capsules;
  arm_capsules(robot_, X_FS_, q_rad, capsules.data());
  bool reaches_turned = turned_sum_.empty();  // nothing noted: no shortcut
  const bool whole = for_each_body_box(
      capsules, checker_.map(), checker_.config().margin_m,
      [&](const Eigen::Vector3i& lo, const Eigen::Vector3i& hi) {
        append_cells(lo, hi, cells);
        reaches_turned = reaches_turned || turned_in(lo, hi) > 0;
      });
  if (reaches_turned || !whole) return checker_.check(capsules.data());
  return ConfigCheck{};  // it met only free voxels, and none of those near it has changed
}

void MapOracle::note_turned_occupied(std::span<const std::uint8_t> was) {
  blocked_ = cells_turned_occupied(was);
  turned_sum_.clear();
  if (blocked_.empty()) return;
  // Summed-volume table of the voxels that turned occupied: entry (x+1, y+1, z+1) counts those
  // in [0, x] x [0, y] x [0, z], so any box's count is eight lookups.
  const VoxelGrid& map = checker_.map();
  const std::span<const std::uint8_t> now = map.states();
  const Eigen::Vector3i& dims = map.dims();
  sum_dims_ = dims.array() + 1;
  turned_sum_.assign(static_cast<std::size_t>(sum_dims_.prod()), 0);
  for (int z = 0; z < dims.z(); ++z) {
    for (int y = 0; y < dims.y(); ++y) {
      std::uint32_t row = 0;
      for (int x = 0; x < dims.x(); ++x) {
        const std::size_t i = map.index(Eigen::Vector3i(x, y, z));
        row += was[i] == VoxelGrid::kFree && now[i] == VoxelGrid::kOccupied ? 1 : 0;
        turned_sum_[sum_index(x + 1, y + 1, z + 1)] = row + turned_sum_[sum_index(x + 1, y, z + 1)] +
                                                      turned_sum_[sum_index(x + 1, y + 1, z)] -
                                                      turned_sum_[sum_index(x + 1, y, z)];
      }
    }
  }
}

std::uint32_t MapOracle::turned_in(const Eigen::Vector3i& lo, const Eigen::Vector3i& hi) const {
  const int x0 = lo.x(), y0 = lo.y(), z0 = lo.z();
  const int x1 = hi.x() + 1, y1 = hi.y() + 1, z1 = hi.z() + 1;
  // Unsigned wrap-around cancels exactly in the inclusion-exclusion sum.
  return turned_sum_[sum_index(x1, y1, z1)] - turned_sum_[sum_index(x0, y1, z1)] -
         turned_sum_[sum_index(x1, y0, z1)] - turned_sum_[sum_index(x1, y1, z0)] +
         turned_sum_[sum_index(x0, y0, z1)] + turned_sum_[sum_index(x0, y1, z0)] +
         turned_sum_[sum_index(x1, y0, z0)] - turned_sum_[sum_index(x0, y0, z0)];
}

std::vector<std::uint32_t> MapOracle::cells_turned_occupied(
    std::span<const std::uint8_t> was) const {
  std::vector<std::uint32_t> cells;
  const VoxelGrid& map = checker_.map();
  const std::span<const std::uint8_t> now = map.states();
  if (was.size() != now.size()) return cells;
  for (std::size_t i = 0; i < now.size(); ++i)
    if (was[i] == VoxelGrid::kFree && now[i] == VoxelGrid::kOccupied)
      cells.push_back(cell_of_voxel(map.voxel_of_index(i)));
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  return cells;
}

bool MapOracle::witness_changed(const ConfigCheck& check) const {
  if (check.witness == ConfigCheck::kOutsideGrid) return false;  // outside stays unknown
  if (check.witness < 0) return true;
  const std::uint8_t now = checker_.map().states()[static_cast<std::size_t>(check.witness)];
  const std::uint8_t then =
      check.status == ConfigStatus::kCollision ? VoxelGrid::kOccupied : VoxelGrid::kUnknown;
  return now != then;
}

namespace {

// The `count` nodes (not removed, `keep(id)` true) nearest q_rad by the L2 distance over its
// first `joints` joints, nearest first (ties: the lower id).
template <class Keep>
std::vector<int> nearest_nodes(const SbicPrm& prm, const JointVector& q_rad, int joints,
                               std::size_t count, Keep&& keep) {
  std::vector<std::pair<double, int>> by_distance;
  for (int id = 0; id < prm.num_nodes(); ++id) {
    if (prm.node_removed(id) || !keep(id)) continue;
    double d2 = 0;
    for (int j = 0; j < joints; ++j) d2 += std::pow(prm.node(id)[j] - q_rad[j], 2);
    by_distance.emplace_back(d2, id);
  }
  const std::size_t n = std::min(by_distance.size(), count);
  std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(n),
                    by_distance.end());
  std::vector<int> ids;
  for (std::size_t i = 0; i < n; ++i) ids.push_back(by_distance[i].second);
  return ids;
}

}  // namespace

RoadmapStage::RoadmapStage(const RobotConfig& robot, const Pose& X_FS, RoadmapStageConfig config,
                           Parallelism parallelism)
    : robot_(robot), X_FS_(X_FS), config_(config), parallelism_(parallelism) {}

RoadmapStage::~RoadmapStage() = default;

std::vector<JointVector> RoadmapStage::local_samples(const JointVector& centre_rad) const {
  std::mt19937_64 rng(config_.prm.seed ^ 0x6c6f63616cULL);  // "local": a stream of its own
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<JointVector> samples(static_cast<std::size_t>(std::max(0, config_.local_samples)));
  for (JointVector& q : samples)
    for (int j = 0; j < 6; ++j) q[j] = centre_rad[j] + unit(rng) * config_.local_box_rad[j];
  return samples;
}

void RoadmapStage::run(BufferStore& buffers) {
  update_prm(buffers);
  add_goals(buffers);
}

void RoadmapStage::update_prm(BufferStore& buffers) {
  const auto& map = buffers.get(buffer::kMap);
  const auto& robot_state = buffers.get(buffer::kRobotState);
  auto& roadmap = buffers.get(buffer::kRoadmap);

  if (!checker_ || checked_map_ != &map) {
    checker_ = std::make_unique<ArmMapChecker>(map, config_.check, parallelism_);
    oracle_ = std::make_unique<MapOracle>(*checker_, robot_, X_FS_);
    checked_map_ = &map;
  } else {
    checker_->refresh(parallelism_);
  }
  // Voxels seen free and now seen occupied: the roadmap's free nodes and edges near them may
  // be stale (SbicPrm::update re-checks them).
  const Clock::time_point t_prm = Clock::now();
  oracle_->note_turned_occupied(previous_states_);
  previous_states_.assign(map.states().begin(), map.states().end());
  if (!roadmap.built) {
    roadmap.prm = std::make_shared<SbicPrm>(robot_, config_.prm);
    roadmap.last = roadmap.prm->build(*oracle_, parallelism_);
    roadmap.last += roadmap.prm->add_samples(local_samples(robot_state.q_rad), *oracle_,
                                             parallelism_);
    roadmap.built = true;
  } else {
    roadmap.last = roadmap.prm->update(*oracle_, parallelism_);
  }
  roadmap.oracle = oracle_.get();
  roadmap.phases.prm_ms = ms_since(t_prm);
}

void RoadmapStage::add_goals(BufferStore& buffers) {
  const auto& robot_state = buffers.get(buffer::kRobotState);
  const auto& view_configs = buffers.get(buffer::kViewConfigs);
  auto& roadmap = buffers.get(buffer::kRoadmap);
  SbicPrm& prm = *roadmap.prm;
  const Clock::time_point t_goals = Clock::now();

  // The robot stands on the node it last moved to; otherwise (the start, a failed motion) its
  // reported configuration joins the roadmap if the map calls it free.
  roadmap.robot_node = robot_state.node;
  roadmap.connected_goals = 0;
  RoadmapStats added_stats;
  const auto valid = [&](int node) {
    return node >= 0 && node < prm.num_nodes() && !prm.node_removed(node);
  };
  if (!valid(roadmap.robot_node) && valid(robot_state.via_node)) {
    // The arm left the roadmap at via_node (an aimed view): join it back by that motion.
    const std::vector<int> ids = prm.add_path({prm.node(robot_state.via_node), robot_state.q_rad},
                                              *oracle_, parallelism_, &added_stats);
    roadmap.last += added_stats;
    if (!ids.empty()) roadmap.robot_node = ids.back();
  }
  if (!valid(roadmap.robot_node)) {
    roadmap.robot_node = prm.add_node(robot_state.q_rad, *oracle_, parallelism_, &added_stats);
    roadmap.last += added_stats;
  }
  roadmap.escaped = false;
  if (!valid(roadmap.robot_node)) {
    roadmap.robot_node = escape_node(buffers.get(buffer::kMap), robot_state.q_rad, prm);
    roadmap.escaped = roadmap.robot_node >= 0;
  }
  if (valid(roadmap.robot_node) && config_.connect_goals > 0 &&
      prm.neighbors(roadmap.robot_node).empty())
    join_isolated_robot(roadmap);

  roadmap.view_config_nodes.assign(view_configs.configs.size(), -1);
  std::size_t added = 0;
  for (std::size_t i = 0; i < view_configs.configs.size() && added < config_.max_goal_nodes; ++i) {
    const ViewConfig& c = view_configs.configs[i];
    if (c.check.status != ConfigStatus::kFree) continue;
    roadmap.view_config_nodes[i] = prm.add_node(c.q_rad, *oracle_, parallelism_, &added_stats);
    roadmap.last += added_stats;
    ++added;
  }

  roadmap.phases.goal_nodes_ms = ms_since(t_goals);

  // Bridge samples toward the free view configurations the robot cannot reach yet.
  const Clock::time_point t_bridges = Clock::now();
  if (roadmap.robot_node >= 0 && config_.bridge_goals > 0) {
    const std::vector<int> reachable = prm.component(roadmap.robot_node);
    std::vector<JointVector> bridges;
    std::mt19937_64 rng(config_.prm.seed ^ (0x627269646765ULL + static_cast<std::uint64_t>(runs_)));
    std::normal_distribution<double> noise(0.0, config_.bridge_sigma_rad);
    std::uniform_real_distribution<double> along(0.0, 1.0);
    int goals = 0;
    const JointVector& from = prm.node(roadmap.robot_node);
    for (std::size_t i = 0; i < view_configs.configs.size() && goals < config_.bridge_goals; ++i) {
      const int node = roadmap.view_config_nodes[i];
      if (node < 0 || std::binary_search(reachable.begin(), reachable.end(), node)) continue;
      ++goals;
      const JointVector& to = prm.node(node);
      for (int b = 0; b < config_.bridge_samples; ++b) {
        const double t = along(rng);
        JointVector q;
        for (int j = 0; j < 6; ++j) q[j] = from[j] + t * (to[j] - from[j]) + noise(rng);
        bridges.push_back(q);
      }
    }
    if (!bridges.empty()) roadmap.last += prm.add_samples(bridges, *oracle_, parallelism_);
  }
  roadmap.phases.bridges_ms = ms_since(t_bridges);
  const Clock::time_point t_connect = Clock::now();
  if (roadmap.robot_node >= 0 && config_.connect_goals > 0) connect_goals(view_configs, roadmap);
  roadmap.phases.connect_ms = ms_since(t_connect);
  ++runs_;
}

void RoadmapStage::join_isolated_robot(Roadmap& roadmap) {
  SbicPrm& prm = *roadmap.prm;
  const JointVector& from = prm.node(roadmap.robot_node);
  // Nearest by the joints that place the wrist (1-3): an aimed view differs from the node it
  // was aimed from only by joints 4 and 5, so that node comes first.
  const std::vector<int> nearest = nearest_nodes(prm, from, 3, 8, [&](int id) {
    return id != roadmap.robot_node && !prm.neighbors(id).empty();
  });
  for (std::size_t i = 0; i < nearest.size(); ++i) {
    TreeConnectConfig search = config_.connect;
    search.seed = config_.prm.seed ^ (0x6a6f696eULL * (runs_ + 1)) ^ (i << 20);
    const std::vector<JointVector> path =
        tree_connect(from, prm.node(nearest[i]), prm.sampling_box(), *oracle_,
                     prm.config().max_step_rad, search);
    if (path.empty()) continue;
    RoadmapStats stats;
    const bool joined = !prm.add_path(path, *oracle_, parallelism_, &stats).empty();
    roadmap.last += stats;
    if (joined) return;
  }
}

int RoadmapStage::escape_node(const VoxelGrid& map, const JointVector& q_rad,
                              const SbicPrm& prm) const {
  if (config_.escape_candidates <= 0) return -1;
  ArmMapCheckConfig body = config_.check;
  body.margin_m = 0.0;
  const ArmMapChecker checker(map, body, parallelism_);
  const MapOracle oracle(checker, robot_, X_FS_);
  if (oracle.check(q_rad).status != ConfigStatus::kFree) return -1;
  for (int id : nearest_nodes(prm, q_rad, 6, static_cast<std::size_t>(config_.escape_candidates),
                              [](int) { return true; }))
    if (path_is_free({q_rad, prm.node(id)}, oracle, prm.config().max_step_rad)) return id;
  return -1;
}

void RoadmapStage::connect_goals(const ViewConfigSet& view_configs, Roadmap& roadmap) {
  SbicPrm& prm = *roadmap.prm;
  const double step_rad = prm.config().max_step_rad;
  const JointVector& from = prm.node(roadmap.robot_node);
  std::vector<int> reachable = prm.component(roadmap.robot_node);
  std::vector<std::vector<JointVector>> kept;
  int tried = 0;
  for (std::size_t i = 0; i < view_configs.configs.size() && tried < config_.connect_goals; ++i) {
    const int node = roadmap.view_config_nodes[i];
    if (node < 0) continue;
    if (std::binary_search(reachable.begin(), reachable.end(), node)) break;
    ++tried;
    const JointVector& to = prm.node(node);
    // The likely path kept for this goal, while no part of it is known to collide; else a new
    // optimistic search (one path per goal, so that exploration keeps at one until it is known).
    std::vector<JointVector> likely;
    for (const std::vector<JointVector>& path : roadmap.likely_paths) {
      if (path.back() != to) continue;
      std::vector<JointVector> again = path;
      again.front() = from;
      if (for_each_path_step(again, step_rad, [&](const JointVector& q) {
            return oracle_->check(q).status != ConfigStatus::kCollision;
          }))
        likely = std::move(again);
      break;
    }
    TreeConnectConfig search = config_.connect;
    search.seed = config_.prm.seed ^ (0x636f6e6e656374ULL * (runs_ + 1)) ^ (i << 20);
    if (likely.empty()) {
      search.through_unknown = true;
      likely = tree_connect(from, to, prm.sampling_box(), *oracle_, step_rad, search);
      search.through_unknown = false;
    }
    // Joined when the likely path is known free by now, or a search within the known-free
    // space finds another.
    std::vector<JointVector> path;
    if (!likely.empty() && path_is_free(likely, *oracle_, step_rad)) path = likely;
    if (path.empty()) path = tree_connect(from, to, prm.sampling_box(), *oracle_, step_rad, search);
    if (!path.empty()) {
      RoadmapStats stats;
      const std::vector<int> ids = prm.add_path(path, *oracle_, parallelism_, &stats);
      roadmap.last += stats;
      if (!ids.empty()) {
        ++roadmap.connected_goals;
        reachable = prm.component(roadmap.robot_node);
        continue;
      }
    }
    if (!likely.empty()) kept.push_back(std::move(likely));
  }
  roadmap.likely_paths = std::move(kept);
}

}  // namespace insitu
