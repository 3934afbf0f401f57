#include "stages/sbic_prm_planner.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>

#include <ompl/base/PlannerData.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/util/Console.h>
#include <ompl/util/Exception.h>

#include "stages/roadmap_stage.h"

namespace insitu {

namespace ob = ompl::base;

namespace {

/// The 6-dimensional RealVectorStateSpace of `si`, or nullptr.
const ob::RealVectorStateSpace* joint_space(const ob::SpaceInformation& si) {
  const auto* space = dynamic_cast<const ob::RealVectorStateSpace*>(si.getStateSpace().get());
  return space != nullptr && space->getDimension() == 6 ? space : nullptr;
}

JointVector joints_of(const ob::State* state) {
  const double* values = state->as<ob::RealVectorStateSpace::StateType>()->values;
  JointVector q{};
  std::copy(values, values + 6, q.begin());
  return q;
}

void set_joints(const JointVector& q_rad, ob::State* state) {
  std::copy(q_rad.begin(), q_rad.end(), state->as<ob::RealVectorStateSpace::StateType>()->values);
}

/// A state of `si` holding q_rad for the length of a scope.
class ScratchState {
 public:
  ScratchState(const ob::SpaceInformation& si, const JointVector& q_rad)
      : si_(si), state_(si.allocState()) {
    set_joints(q_rad, state_);
  }
  ~ScratchState() { si_.freeState(state_); }
  ScratchState(const ScratchState&) = delete;
  ScratchState& operator=(const ScratchState&) = delete;
  const ob::State* get() const { return state_; }

 private:
  const ob::SpaceInformation& si_;
  ob::State* state_;
};

/// The SpaceInformation's checker as SbicPrm's ConfigOracle: a ThreeStateValidityChecker's
/// status, or a plain checker's valid as free and invalid as in collision (never unknown, so
/// witness_changed() is never asked of it).
class CheckerOracle final : public ConfigOracle {
 public:
  CheckerOracle(const ob::SpaceInformation& si, const ThreeStateValidityChecker* three)
      : si_(si), three_(three) {}

  ConfigCheck check(const JointVector& q_rad) const override {
    const ScratchState state(si_, q_rad);
    if (three_ != nullptr) return three_->status(state.get());
    if (si_.isValid(state.get())) return ConfigCheck{};
    return ConfigCheck{ConfigStatus::kCollision, ConfigCheck::kNone};
  }
  bool witness_changed(const ConfigCheck& check) const override {
    return three_ == nullptr || three_->witness_changed(check);
  }

 private:
  const ob::SpaceInformation& si_;
  const ThreeStateValidityChecker* three_;
};

}  // namespace

// --- ArmMapValidityChecker --------------------------------------------------------------------

ArmMapValidityChecker::ArmMapValidityChecker(const ob::SpaceInformationPtr& si,
                                             const VoxelGrid& map, const RobotConfig& robot,
                                             const Pose& X_FS, ArmMapCheckConfig check)
    : ThreeStateValidityChecker(si), robot_(robot) {
  if (joint_space(*si) == nullptr)
    throw std::invalid_argument(
        "ArmMapValidityChecker: the state space must be a 6-dimensional RealVectorStateSpace "
        "(joint angles, radians)");
  checker_ = std::make_unique<ArmMapChecker>(map, check, Parallelism{1});
  oracle_ = std::make_unique<MapOracle>(*checker_, robot_, X_FS);
  previous_states_.assign(map.states().begin(), map.states().end());
}

ArmMapValidityChecker::~ArmMapValidityChecker() = default;

ConfigCheck ArmMapValidityChecker::status(const ob::State* state) const {
  return oracle_->check(joints_of(state));
}

bool ArmMapValidityChecker::witness_changed(const ConfigCheck& check) const {
  return oracle_->witness_changed(check);
}

void ArmMapValidityChecker::refresh(Parallelism parallelism) {
  checker_->refresh(parallelism);
  oracle_->note_turned_occupied(previous_states_);
  const VoxelGrid& map = checker_->map();
  previous_states_.assign(map.states().begin(), map.states().end());
}

const ConfigOracle& ArmMapValidityChecker::oracle() const { return *oracle_; }

// --- SbicPrmPlanner ---------------------------------------------------------------------------

SbicPrmPlanner::SbicPrmPlanner(const ob::SpaceInformationPtr& si) : ob::Planner(si, "SBIC-PRM") {
  specs_.recognizedGoal = ob::GOAL_SAMPLEABLE_REGION;
  specs_.approximateSolutions = false;
  specs_.optimizingPaths = false;
  specs_.directed = false;
  specs_.multithreaded = false;
  declareParam<int>("initial_samples", this, &SbicPrmPlanner::setInitialSamples,
                    &SbicPrmPlanner::getInitialSamples, "100:100000");
  declareParam<int>("batch_samples", this, &SbicPrmPlanner::setBatchSamples,
                    &SbicPrmPlanner::getBatchSamples, "0:100000");
  declareParam<int>("max_nearest_neighbors", this, &SbicPrmPlanner::setMaxNearestNeighbors,
                    &SbicPrmPlanner::getMaxNearestNeighbors, "1:100");
  declareParam<double>("max_step", this, &SbicPrmPlanner::setMaxStep, &SbicPrmPlanner::getMaxStep,
                       "0.:0.001:0.1");
  declareParam<double>("max_edge_length", this, &SbicPrmPlanner::setMaxEdgeLength,
                       &SbicPrmPlanner::getMaxEdgeLength);
  declareParam<unsigned long>("seed", this, &SbicPrmPlanner::setSeed, &SbicPrmPlanner::getSeed);
  declareParam<int>("threads", this, &SbicPrmPlanner::setThreads, &SbicPrmPlanner::getThreads,
                    "1:64");
}

SbicPrmPlanner::~SbicPrmPlanner() { free_node_states(); }

void SbicPrmPlanner::setInitialSamples(int n) {
  initial_samples_ = n;
  clear();
}

void SbicPrmPlanner::setMaxNearestNeighbors(int k) {
  k_neighbors_ = k;
  clear();
}

void SbicPrmPlanner::setMaxStep(double step_rad) {
  max_step_rad_ = step_rad;
  clear();
}

void SbicPrmPlanner::setMaxEdgeLength(double length_rad) {
  max_edge_length_rad_ = length_rad;
  clear();
}

void SbicPrmPlanner::setSeed(unsigned long seed) {
  seed_ = seed;
  clear();
}

void SbicPrmPlanner::check_parameters() const {
  auto fail = [&](const std::string& message) { throw ompl::Exception(getName(), message); };
  if (initial_samples_ <= 0) fail("initial_samples must be > 0");
  if (batch_samples_ < 0) fail("batch_samples must be >= 0");
  if (k_neighbors_ < 1) fail("max_nearest_neighbors must be >= 1");
  if (!(max_step_rad_ >= 0.0) || !std::isfinite(max_step_rad_)) fail("max_step must be >= 0");
  if (!(max_edge_length_rad_ > 0.0)) fail("max_edge_length must be > 0");
  if (threads_ < 1) fail("threads must be >= 1");
}

SbicPrmConfig SbicPrmPlanner::prm_config() const {
  SbicPrmConfig config;
  config.num_samples = initial_samples_;
  config.k_neighbors = k_neighbors_;
  // checkMotion() takes steps of at most the longest valid segment in the space's (L2) metric;
  // at most that / sqrt(6) on every joint is at most as long in L2.
  config.max_step_rad = max_step_rad_ > 0.0
                            ? max_step_rad_
                            : si_->getStateSpace()->getLongestValidSegmentLength() / std::sqrt(6.0);
  config.max_edge_length_rad = max_edge_length_rad_;
  config.seed = seed_;
  return config;
}

void SbicPrmPlanner::setup() {
  ob::Planner::setup();
  if (joint_space(*si_) == nullptr)
    throw ompl::Exception(getName(),
                          "needs a 6-dimensional RealVectorStateSpace (joint angles, radians)");
  check_parameters();
}

void SbicPrmPlanner::free_node_states() {
  for (ob::State* state : node_states_) si_->freeState(state);
  node_states_.clear();
}

void SbicPrmPlanner::sync_node_states() {
  if (!prm_) return;
  for (int id = static_cast<int>(node_states_.size()); id < prm_->num_nodes(); ++id) {
    ob::State* state = si_->allocState();
    set_joints(prm_->node(id), state);
    node_states_.push_back(state);
  }
}

void SbicPrmPlanner::clear() {
  ob::Planner::clear();
  clearQuery();
  prm_.reset();
  batches_ = 0;
  free_node_states();
}

void SbicPrmPlanner::clearQuery() {
  // Not ob::Planner::clearQuery(): it calls clear(), which would discard the roadmap.
  pis_.restart();
  goal_.reset();
  goals_rad_.clear();
  start_nodes_.clear();
  goal_nodes_.clear();
}

void SbicPrmPlanner::setProblemDefinition(const ob::ProblemDefinitionPtr& pdef) {
  ob::Planner::setProblemDefinition(pdef);
  clearQuery();
}

ob::PlannerStatus SbicPrmPlanner::solve(const ob::PlannerTerminationCondition& ptc) {
  checkValidity();
  auto* goal = dynamic_cast<ob::GoalSampleableRegion*>(pdef_->getGoal().get());
  if (goal == nullptr) {
    OMPL_ERROR("%s: the goal is not a GoalSampleableRegion", getName().c_str());
    return ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE;
  }
  check_parameters();
  // A new goal object in the same problem definition (SimpleSetup::setStartAndGoalStates()):
  // the goal states drawn from the old one are not goals any more.
  if (goal_ != pdef_->getGoal()) {
    goal_ = pdef_->getGoal();
    goals_rad_.clear();
  }
  const auto* three =
      dynamic_cast<const ThreeStateValidityChecker*>(si_->getStateValidityChecker().get());
  const auto* map_checker = dynamic_cast<const ArmMapValidityChecker*>(three);
  const CheckerOracle checker_oracle(*si_, three);
  const ConfigOracle& oracle = map_checker != nullptr ? map_checker->oracle() : checker_oracle;
  const Parallelism parallelism{threads_};

  const int nodes_before = prm_ ? prm_->num_nodes() : 0;
  if (!prm_) {
    RobotConfig limits;
    const ob::RealVectorBounds& bounds = joint_space(*si_)->getBounds();
    for (int j = 0; j < 6; ++j) limits.joint_limits[j] = {bounds.low[j], bounds.high[j]};
    try {
      prm_ = std::make_unique<SbicPrm>(limits, prm_config());
    } catch (const std::invalid_argument& e) {
      throw ompl::Exception(getName(), e.what());
    }
    prm_->build(oracle, parallelism);
    batches_ = 0;
  } else {
    prm_->update(oracle, parallelism);
  }

  // Every start and goal is asked again at each solve: one unknown at the last may be free now.
  // add_node() returns the node of a configuration already in the roadmap without a check.
  start_nodes_.clear();
  for (unsigned int i = 0; i < pdef_->getStartStateCount(); ++i)
    start_nodes_.push_back(prm_->add_node(joints_of(pdef_->getStartState(i)), oracle, parallelism));
  goal_nodes_.clear();
  for (const JointVector& q : goals_rad_)
    goal_nodes_.push_back(prm_->add_node(q, oracle, parallelism));
  const auto any_node = [](const std::vector<int>& ids) {
    return std::any_of(ids.begin(), ids.end(), [](int id) { return id >= 0; });
  };
  // One more goal state, while the goal has more to give; the first ones until one is free.
  const auto draw_goal = [&] {
    if (goal->maxSampleCount() <= goals_rad_.size()) return false;
    ob::State* state = si_->allocState();
    goal->sampleGoal(state);
    goals_rad_.push_back(joints_of(state));
    si_->freeState(state);
    goal_nodes_.push_back(prm_->add_node(goals_rad_.back(), oracle, parallelism));
    return true;
  };
  while (!any_node(goal_nodes_) && draw_goal() && !ptc) {
  }
  const auto finish = [&](ob::PlannerStatus status) {
    sync_node_states();
    OMPL_INFORM("%s: %s with %d roadmap nodes (%d new), %zu free edges, %zu unknown samples",
                getName().c_str(), status.asString().c_str(), prm_->num_nodes(),
                prm_->num_nodes() - nodes_before, prm_->num_free_edges(),
                prm_->num_unknown_samples());
    return status;
  };
  if (!any_node(start_nodes_)) {
    OMPL_ERROR("%s: no start state is known free", getName().c_str());
    return finish(ob::PlannerStatus::INVALID_START);
  }
  if (!any_node(goal_nodes_)) {
    OMPL_ERROR("%s: no goal state is known free", getName().c_str());
    return finish(ob::PlannerStatus::INVALID_GOAL);
  }

  for (;;) {
    PathResult best;
    for (int from : start_nodes_) {
      for (int to : goal_nodes_) {
        if (from < 0 || to < 0) continue;
        PathResult found = prm_->shortest_path(from, to);
        if (found && (!best || found.length_rad < best.length_rad)) best = std::move(found);
      }
    }
    if (best) {
      auto path = std::make_shared<ompl::geometric::PathGeometric>(si_);
      for (const JointVector& q : best.waypoints_rad) {
        const ScratchState state(*si_, q);
        path->append(state.get());
      }
      pdef_->addSolutionPath(path, false, 0.0, getName());
      return finish(ob::PlannerStatus::EXACT_SOLUTION);
    }
    if (batch_samples_ == 0 || ptc) return finish(ob::PlannerStatus::TIMEOUT);

    // A batch of uniform samples in SbicPrm's sampling box, each batch its own stream.
    const std::array<JointLimit, 6>& box = prm_->sampling_box();
    std::mt19937_64 rng(static_cast<std::uint64_t>(seed_) ^ (0x6261746368ULL + batches_++));
    std::vector<JointVector> samples(static_cast<std::size_t>(batch_samples_));
    for (JointVector& q : samples)
      for (int j = 0; j < 6; ++j)
        q[j] = std::uniform_real_distribution<double>(box[j].lo_rad, box[j].hi_rad)(rng);
    prm_->add_samples(samples, oracle, parallelism);
    draw_goal();
  }
}

void SbicPrmPlanner::getPlannerData(ob::PlannerData& data) const {
  ob::Planner::getPlannerData(data);
  if (!prm_) return;
  const SbicPrm& prm = *prm_;
  const int n = prm.num_nodes();
  const std::vector<std::pair<int, int>> edges = prm.free_edges();

  // Component tags: the smallest node id of each component (union by the smaller root).
  std::vector<int> root(static_cast<std::size_t>(n));
  std::iota(root.begin(), root.end(), 0);
  const auto find = [&](int v) {
    while (root[v] != v) v = root[v] = root[root[v]];
    return v;
  };
  for (const auto& [a, b] : edges) {
    const int ra = find(a);
    const int rb = find(b);
    root[std::max(ra, rb)] = std::min(ra, rb);
  }
  const auto vertex = [&](int id) { return ob::PlannerDataVertex(node_states_[id], find(id)); };

  for (int id : start_nodes_)
    if (id >= 0 && !prm.node_removed(id)) data.addStartVertex(vertex(id));
  for (int id : goal_nodes_)
    if (id >= 0 && !prm.node_removed(id)) data.addGoalVertex(vertex(id));
  for (int id = 0; id < n; ++id)
    if (!prm.node_removed(id)) data.addVertex(vertex(id));
  for (const auto& [a, b] : edges) {
    const ob::Cost length(si_->distance(node_states_[a], node_states_[b]));
    data.addEdge(vertex(a), vertex(b), ob::PlannerDataEdge(), length);
    data.addEdge(vertex(b), vertex(a), ob::PlannerDataEdge(), length);
  }
  int live = 0;
  for (int id = 0; id < n; ++id) live += prm.node_removed(id) ? 0 : 1;
  data.properties["roadmap_nodes INTEGER"] = std::to_string(live);
  data.properties["free_edges INTEGER"] = std::to_string(edges.size());
  data.properties["unknown_samples INTEGER"] = std::to_string(prm.num_unknown_samples());
  data.properties["unknown_edges INTEGER"] = std::to_string(prm.num_unknown_edges());
}

}  // namespace insitu
