// SbicPrmPlanner driven only through OMPL's interfaces (SimpleSetup, Planner::solve,
// PlannerData, ParamSet). The analytic worlds are rectangles in the (q0, q1) plane of a
// 6-dimensional joint space, occupied or unknown whatever the other joints are; the planner sees
// them inflated by kInflateRad, and every path is checked against the true rectangles exactly
// (segment-rectangle clipping), not at the planner's steps. The real-map case plans UR5e motions
// on a VoxelGrid through ArmMapValidityChecker and checks them with the brute-force
// capsules_status_reference().

#include "stages/sbic_prm_planner.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <ompl/base/PlannerData.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/util/Console.h>
#include <ompl/util/Exception.h>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"
#include "schemas/voxel_grid.h"

namespace insitu {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

/// The planner's checker sees every rectangle grown by this (on q0 and q1). Its local planner
/// steps at most kStepRad on every joint, so every point of an edge lies within kStepRad / 2 of
/// a checked step: edges it calls free keep clear of the true rectangles.
constexpr double kInflateRad = 0.02;
constexpr double kStepRad = 0.02;

/// A closed rectangle of the (q0, q1) plane, any value of q2..q5.
struct Rect {
  double lo0, hi0, lo1, hi1;

  bool contains(const JointVector& q, double grow) const {
    return q[0] >= lo0 - grow && q[0] <= hi0 + grow && q[1] >= lo1 - grow && q[1] <= hi1 + grow;
  }
  /// Whether the segment a-b (projected onto (q0, q1)) meets the rectangle: Liang-Barsky.
  bool meets(const JointVector& a, const JointVector& b) const {
    double t0 = 0.0, t1 = 1.0;
    const std::array<std::array<double, 2>, 2> bounds{{{lo0, hi0}, {lo1, hi1}}};
    for (int axis = 0; axis < 2; ++axis) {
      const double d = b[axis] - a[axis];
      const double lo = bounds[axis][0], hi = bounds[axis][1];
      if (d == 0.0) {
        if (a[axis] < lo || a[axis] > hi) return false;
        continue;
      }
      double ta = (lo - a[axis]) / d, tb = (hi - a[axis]) / d;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) return false;
    }
    return true;
  }
};

/// A wall across q0 = 0 (|q0| <= 0.3) with two gaps: q1 in [-0.5, 0.5], unknown (free once
/// revealed), on the straight line from start to goal; and q1 in [1.8, 2.8], free.
struct World {
  std::vector<Rect> occupied = {{-0.3, 0.3, -10.0, -0.5}, {-0.3, 0.3, 0.5, 1.8},
                                {-0.3, 0.3, 2.8, 10.0}};
  std::vector<Rect> unknown = {{-0.3, 0.3, -0.5, 0.5}};
  bool revealed = false;

  /// The true status (no inflation) of the segment a-b: whether any point of it is occupied or
  /// (unrevealed) unknown.
  bool segment_free(const JointVector& a, const JointVector& b) const {
    for (const Rect& r : occupied)
      if (r.meets(a, b)) return false;
    if (!revealed)
      for (const Rect& r : unknown)
        if (r.meets(a, b)) return false;
    return true;
  }
};

/// The goal (2, 0) enclosed by an occupied square ring.
void enclose_goal(World* world) {
  world->occupied.push_back({1.5, 2.5, -0.5, -0.3});
  world->occupied.push_back({1.5, 2.5, 0.3, 0.5});
  world->occupied.push_back({1.5, 1.7, -0.5, 0.5});
  world->occupied.push_back({2.3, 2.5, -0.5, 0.5});
}

JointVector joints(const ob::State* state) {
  const double* v = state->as<ob::RealVectorStateSpace::StateType>()->values;
  return {v[0], v[1], v[2], v[3], v[4], v[5]};
}

/// The world, inflated, as a three-state checker; witnesses are 100 + the unknown rectangle's
/// index (occupied ones: their index). Counts its calls.
class RectChecker final : public ThreeStateValidityChecker {
 public:
  RectChecker(const ob::SpaceInformationPtr& si, const World& world)
      : ThreeStateValidityChecker(si), world_(world) {}

  ConfigCheck status(const ob::State* state) const override {
    ++calls_;
    const JointVector q = joints(state);
    for (std::size_t i = 0; i < world_.occupied.size(); ++i)
      if (world_.occupied[i].contains(q, kInflateRad))
        return {ConfigStatus::kCollision, static_cast<std::int64_t>(i)};
    if (!world_.revealed)
      for (std::size_t i = 0; i < world_.unknown.size(); ++i)
        if (world_.unknown[i].contains(q, kInflateRad))
          return {ConfigStatus::kUnknown, static_cast<std::int64_t>(100 + i)};
    return {};
  }
  bool witness_changed(const ConfigCheck& check) const override {
    return check.witness >= 100 && world_.revealed;
  }
  std::size_t calls() const { return calls_.load(); }

 private:
  const World& world_;
  mutable std::atomic<std::size_t> calls_{0};
};

/// Terminates after `n` evaluations: the planner's rounds, independent of time.
ob::PlannerTerminationCondition after_evaluations(int n) {
  auto count = std::make_shared<int>(0);
  return ob::PlannerTerminationCondition([count, n] { return ++*count > n; });
}

constexpr JointVector kStart = {-2.0, 0.0, 0.3, -0.2, 0.1, 0.0};
constexpr JointVector kGoal = {2.0, 0.0, -0.3, 0.2, 0.0, 0.4};

/// A SimpleSetup over [-pi, pi]^6 with an SbicPrmPlanner and start kStart, goal `goal`.
struct Planning {
  explicit Planning(const JointVector& goal = kGoal) {
    auto space = std::make_shared<ob::RealVectorStateSpace>(6);
    space->setBounds(-kPi, kPi);
    ss = std::make_unique<og::SimpleSetup>(space);
    planner = std::make_shared<SbicPrmPlanner>(ss->getSpaceInformation());
    planner->params().setParam("max_step", std::to_string(kStepRad));
    planner->params().setParam("initial_samples", "1000");
    ss->setPlanner(planner);
    set_query(kStart, goal);
  }
  void set_query(const JointVector& start, const JointVector& goal) {
    ob::ScopedState<> s(ss->getStateSpace()), g(ss->getStateSpace());
    for (int j = 0; j < 6; ++j) {
      s[j] = start[j];
      g[j] = goal[j];
    }
    ss->setStartAndGoalStates(s, g);
  }
  void use(const World& world) {
    checker = std::make_shared<RectChecker>(ss->getSpaceInformation(), world);
    ss->setStateValidityChecker(checker);
  }

  std::unique_ptr<og::SimpleSetup> ss;
  std::shared_ptr<SbicPrmPlanner> planner;
  std::shared_ptr<RectChecker> checker;
};

/// Every state and every segment of the solution is free in `world` (exactly), and it runs
/// from `start` to `goal`.
void expect_path_free(const og::PathGeometric& path, const World& world, const JointVector& start,
                      const JointVector& goal) {
  ASSERT_GE(path.getStateCount(), 2u);
  EXPECT_EQ(joints(path.getState(0)), start);
  EXPECT_EQ(joints(path.getState(path.getStateCount() - 1)), goal);
  for (std::size_t i = 0; i < path.getStateCount(); ++i) {
    EXPECT_TRUE(path.getSpaceInformation()->isValid(path.getState(i))) << "state " << i;
    if (i == 0) continue;
    const JointVector a = joints(path.getState(i - 1)), b = joints(path.getState(i));
    EXPECT_TRUE(world.segment_free(a, b)) << "segment " << i - 1 << "-" << i;
  }
}

/// The wall world (the checker reads `world`, so a test may change it) and a planning set-up.
class SbicPrmPlannerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    setup.use(world);
  }

  World world;
  Planning setup;
};

TEST_F(SbicPrmPlannerTest, FindsAPathThroughKnownFreeSpaceOnly) {
  // The straight line crosses the unknown gap: a planner that took unknown for free would.
  ASSERT_FALSE(world.segment_free(kStart, kGoal));
  const ob::PlannerStatus status = setup.ss->solve(after_evaluations(40));
  ASSERT_EQ(status, ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_TRUE(setup.ss->haveExactSolutionPath());
  expect_path_free(setup.ss->getSolutionPath(), world, kStart, kGoal);
  // The roadmap kept the samples in the unknown gap instead of discarding them.
  ASSERT_NE(setup.planner->roadmap(), nullptr);
  EXPECT_GT(setup.planner->roadmap()->num_unknown_samples(), 0u);
}

TEST_F(SbicPrmPlannerTest, RepeatedSolveChecksNothingAndUsesUnknownSpaceOnceFree) {
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  const std::vector<ob::State*> first = setup.ss->getSolutionPath().getStates();
  const std::size_t unknown_before = setup.planner->roadmap()->num_unknown_samples();
  ASSERT_GT(unknown_before, 0u);

  // Nothing changed: no witness changed, starts and goals are nodes already.
  std::size_t calls = setup.checker->calls();
  setup.ss->getProblemDefinition()->clearSolutionPaths();
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_EQ(setup.checker->calls(), calls);
  EXPECT_EQ(setup.ss->getSolutionPath().getStateCount(), first.size());

  // The gap turns out free: the next solve re-checks its samples (same roadmap, no clear()).
  world.revealed = true;
  setup.ss->getProblemDefinition()->clearSolutionPaths();
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_GT(setup.checker->calls(), calls);
  EXPECT_EQ(setup.planner->roadmap()->num_unknown_samples(), 0u);
  expect_path_free(setup.ss->getSolutionPath(), world, kStart, kGoal);
  ob::PlannerData data(setup.ss->getSpaceInformation());
  setup.ss->getPlannerData(data);
  int in_gap = 0;
  for (unsigned int v = 0; v < data.numVertices(); ++v)
    in_gap += world.unknown[0].contains(joints(data.getVertex(v).getState()), 0.0) ? 1 : 0;
  EXPECT_GT(in_gap, 0);

  // Nothing unknown is left: the next solve checks nothing again.
  calls = setup.checker->calls();
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_EQ(setup.checker->calls(), calls);
}

TEST_F(SbicPrmPlannerTest, EnclosedGoalIsNotSolved) {
  world.revealed = true;
  enclose_goal(&world);
  setup.planner->setBatchSamples(200);
  const ob::PlannerStatus status = setup.ss->solve(after_evaluations(4));
  EXPECT_EQ(status, ob::PlannerStatus::TIMEOUT);
  EXPECT_FALSE(status);
  EXPECT_FALSE(setup.ss->haveSolutionPath());
  // The roadmap grew by the batches (more nodes than the 1000 initial samples), and the start
  // and goal nodes stayed in different components.
  ob::PlannerData data(setup.ss->getSpaceInformation());
  setup.ss->getPlannerData(data);
  ASSERT_EQ(data.numStartVertices(), 1u);
  ASSERT_EQ(data.numGoalVertices(), 1u);
  EXPECT_NE(data.getStartVertex(0).getTag(), data.getGoalVertex(0).getTag());
  EXPECT_GT(static_cast<int>(data.numVertices()), 1000);

  // Without growth: one query, the same answer.
  setup.planner->setBatchSamples(0);
  EXPECT_EQ(setup.ss->solve(after_evaluations(1000)), ob::PlannerStatus::TIMEOUT);
}

TEST_F(SbicPrmPlannerTest, StartOrGoalNotKnownFree) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);  // the planner reports these as errors
  setup.set_query({0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, kGoal);  // in the unknown gap
  EXPECT_EQ(setup.ss->solve(after_evaluations(5)), ob::PlannerStatus::INVALID_START);
  setup.set_query(kStart, {0.0, 1.0, 0.0, 0.0, 0.0, 0.0});  // in the wall
  EXPECT_EQ(setup.ss->solve(after_evaluations(5)), ob::PlannerStatus::INVALID_GOAL);
  // Once the gap is free, the same start is asked again and planned from.
  world.revealed = true;
  setup.set_query({0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, kGoal);
  EXPECT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
}

TEST_F(SbicPrmPlannerTest, PlannerDataIsTheRoadmap) {
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  ob::PlannerData data(setup.ss->getSpaceInformation());
  setup.ss->getPlannerData(data);
  const SbicPrm& prm = *setup.planner->roadmap();

  // Vertex -> node id by configuration (node configurations are distinct samples).
  std::map<JointVector, int> node_of;
  for (int id = 0; id < prm.num_nodes(); ++id) node_of.emplace(prm.node(id), id);
  ASSERT_EQ(static_cast<int>(node_of.size()), prm.num_nodes());
  ASSERT_EQ(data.numVertices(), static_cast<unsigned int>(prm.num_nodes()));
  EXPECT_EQ(data.numEdges(), 2 * prm.num_free_edges());
  EXPECT_EQ(data.numStartVertices(), 1u);
  EXPECT_EQ(data.numGoalVertices(), 1u);
  EXPECT_EQ(joints(data.getStartVertex(0).getState()), kStart);
  EXPECT_EQ(joints(data.getGoalVertex(0).getState()), kGoal);

  std::set<std::pair<int, int>> reported;
  for (unsigned int v = 0; v < data.numVertices(); ++v) {
    const JointVector a = joints(data.getVertex(v).getState());
    ASSERT_TRUE(node_of.count(a));
    EXPECT_TRUE(world.segment_free(a, a)) << "vertex " << v;
    std::vector<unsigned int> out;
    data.getEdges(v, out);
    for (unsigned int w : out) {
      const JointVector b = joints(data.getVertex(w).getState());
      EXPECT_TRUE(world.segment_free(a, b)) << "edge " << v << "-" << w;
      EXPECT_TRUE(data.edgeExists(w, v));
      ob::Cost weight;
      ASSERT_TRUE(data.getEdgeWeight(v, w, &weight));
      double sq = 0.0;
      for (int j = 0; j < 6; ++j) sq += (a[j] - b[j]) * (a[j] - b[j]);
      EXPECT_NEAR(weight.value(), std::sqrt(sq), 1e-12);
      const int na = node_of.at(a), nb = node_of.at(b);
      reported.emplace(std::min(na, nb), std::max(na, nb));
    }
  }
  const std::vector<std::pair<int, int>> edges = prm.free_edges();
  const std::set<std::pair<int, int>> expected(edges.begin(), edges.end());
  EXPECT_EQ(reported, expected);
  EXPECT_EQ(data.properties.at("roadmap_nodes INTEGER"), std::to_string(prm.num_nodes()));
  EXPECT_EQ(data.properties.at("unknown_samples INTEGER"),
            std::to_string(prm.num_unknown_samples()));
}

TEST_F(SbicPrmPlannerTest, PlainCheckerInvalidIsOccupied) {
  const RectChecker three(setup.ss->getSpaceInformation(), world);
  // A plain function checker: unknown reads invalid, so it is occupied to the planner.
  setup.ss->setStateValidityChecker([&three](const ob::State* s) { return three.isValid(s); });
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  expect_path_free(setup.ss->getSolutionPath(), world, kStart, kGoal);
  EXPECT_EQ(setup.planner->roadmap()->num_unknown_samples(), 0u);
  EXPECT_EQ(setup.planner->roadmap()->num_unknown_edges(), 0u);
}

TEST_F(SbicPrmPlannerTest, Parameters) {
  const ob::ParamSet& params = setup.planner->params();
  for (const char* name : {"initial_samples", "batch_samples", "max_nearest_neighbors", "max_step",
                           "max_edge_length", "seed", "threads"})
    EXPECT_TRUE(params.hasParam(name)) << name;
  EXPECT_EQ(setup.planner->getInitialSamples(), 1000);
  EXPECT_EQ(setup.planner->getMaxNearestNeighbors(), 10);
  EXPECT_DOUBLE_EQ(setup.planner->getMaxStep(), kStepRad);
  ASSERT_TRUE(setup.planner->params().setParam("max_nearest_neighbors", "0"));
  EXPECT_THAT([&] { setup.ss->solve(after_evaluations(1)); },
              ::testing::ThrowsMessage<ompl::Exception>(
                  ::testing::HasSubstr("max_nearest_neighbors must be >= 1")));
  // A parameter that shapes the roadmap discards it.
  setup.planner->setMaxNearestNeighbors(8);
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  ASSERT_NE(setup.planner->roadmap(), nullptr);
  EXPECT_EQ(setup.planner->roadmap()->config().k_neighbors, 8);
  setup.planner->setSeed(7);
  EXPECT_EQ(setup.planner->roadmap(), nullptr);
  // Same seed, same roadmap; and at two threads.
  setup.planner->setThreads(2);
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  const std::vector<std::pair<int, int>> two_threads = setup.planner->roadmap()->free_edges();
  setup.planner->clear();
  setup.planner->setThreads(1);
  ASSERT_EQ(setup.ss->solve(after_evaluations(40)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_EQ(setup.planner->roadmap()->free_edges(), two_threads);
}

// --- insitu's map through ArmMapValidityChecker -------------------------------------------------

constexpr double kMarginM = 0.03;

/// Free by the brute-force reference with no margin, at every 0.1 degree along `path`
/// (joint space, straight segments): the planner's own check has kMarginM of margin.
bool path_free_on_map(const og::PathGeometric& path, const VoxelGrid& map,
                      const RobotConfig& robot, const Pose& X_FS) {
  const ArmMapCheckConfig exact{.margin_m = 0.0};
  std::array<Capsule, kNumArmCapsules> capsules;
  for (std::size_t i = 0; i + 1 < path.getStateCount(); ++i) {
    const JointVector a = joints(path.getState(i)), b = joints(path.getState(i + 1));
    double linf = 0.0;
    for (int j = 0; j < 6; ++j) linf = std::max(linf, std::abs(b[j] - a[j]));
    const int n = std::max(1, static_cast<int>(std::ceil(linf / deg_to_rad(0.1))));
    for (int s = 0; s <= n; ++s) {
      JointVector q;
      for (int j = 0; j < 6; ++j) q[j] = a[j] + (b[j] - a[j]) * s / n;
      arm_capsules(robot, X_FS, q, capsules.data());
      if (capsules_status_reference(map, capsules.data(), exact).status != ConfigStatus::kFree)
        return false;
    }
  }
  return true;
}

ConfigStatus reference_status(const VoxelGrid& map, const RobotConfig& robot, const Pose& X_FS,
                              const JointVector& q, double margin_m) {
  std::array<Capsule, kNumArmCapsules> capsules;
  arm_capsules(robot, X_FS, q, capsules.data());
  return capsules_status_reference(map, capsules.data(), ArmMapCheckConfig{.margin_m = margin_m})
      .status;
}

/// Marks occupied every voxel whose centre lies within radius_m of the scanner's tip at q.
void block_at_tip(VoxelGrid* map, const RobotConfig& robot, const Pose& X_FS, const JointVector& q,
                  double radius_m) {
  std::array<Capsule, kNumArmCapsules> capsules;
  arm_capsules(robot, X_FS, q, capsules.data());
  const Eigen::Vector3d tip = capsules[kCapsuleScanner].b_W;
  for (std::size_t i = 0; i < map->size(); ++i) {
    const Eigen::Vector3d centre =
        map->origin_W() + (map->voxel_of_index(i).cast<double>().array() + 0.5).matrix() *
                              map->resolution_m();
    if ((centre - tip).norm() <= radius_m) map->mutable_states()[i] = VoxelGrid::kOccupied;
  }
}

TEST(SbicPrmPlannerOnMap, PlansOnAVoxelMapThroughArmMapValidityChecker) {
  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur5e", &robot));
  const Pose X_FS = Pose(Eigen::Translation3d(0.0, 0.0, 0.05));
  VoxelGrid map({Eigen::Vector3d(-1.2, -1.2, -0.3), Eigen::Vector3d(1.2, 1.2, 1.3)}, 0.05);
  std::fill(map.mutable_states().begin(), map.mutable_states().end(), VoxelGrid::kFree);
  // Behind the robot, unknown.
  for (std::size_t i = 0; i < map.size(); ++i)
    if (map.voxel_of_index(i).x() < 8) map.mutable_states()[i] = VoxelGrid::kUnknown;

  JointVector start = robot.home_rad, goal = robot.home_rad;
  start[0] -= 0.6;
  goal[0] += 0.6;
  block_at_tip(&map, robot, X_FS, robot.home_rad, 0.08);  // on the straight line's midpoint
  ASSERT_EQ(reference_status(map, robot, X_FS, start, kMarginM), ConfigStatus::kFree);
  ASSERT_EQ(reference_status(map, robot, X_FS, goal, kMarginM), ConfigStatus::kFree);
  ASSERT_EQ(reference_status(map, robot, X_FS, robot.home_rad, 0.0), ConfigStatus::kCollision);

  auto space = std::make_shared<ob::RealVectorStateSpace>(6);
  ob::RealVectorBounds bounds(6);
  for (int j = 0; j < 6; ++j) {
    bounds.setLow(j, robot.home_rad[j] - 0.8);
    bounds.setHigh(j, robot.home_rad[j] + 0.8);
  }
  space->setBounds(bounds);
  og::SimpleSetup ss(space);
  auto checker = std::make_shared<ArmMapValidityChecker>(
      ss.getSpaceInformation(), map, robot, X_FS, ArmMapCheckConfig{.margin_m = kMarginM});
  ss.setStateValidityChecker(checker);
  auto planner = std::make_shared<SbicPrmPlanner>(ss.getSpaceInformation());
  // At 0.25 degree per joint a step moves no point of the arm by more than 2 * kMarginM.
  planner->setMaxStep(deg_to_rad(0.25));
  planner->setInitialSamples(300);
  planner->setBatchSamples(100);
  ss.setPlanner(planner);
  ob::ScopedState<> s(space), g(space);
  for (int j = 0; j < 6; ++j) {
    s[j] = start[j];
    g[j] = goal[j];
  }
  ss.setStartAndGoalStates(s, g);

  ASSERT_EQ(ss.solve(after_evaluations(30)), ob::PlannerStatus::EXACT_SOLUTION);
  const og::PathGeometric first = ss.getSolutionPath();
  EXPECT_TRUE(path_free_on_map(first, map, robot, X_FS));

  // A voxel seen free turns occupied where the path runs (not a monotone map): after refresh()
  // the planner re-checks the roadmap near it, and the next path avoids it.
  ASSERT_GE(first.getStateCount(), 3u);
  const JointVector middle = joints(first.getState(first.getStateCount() / 2));
  block_at_tip(&map, robot, X_FS, middle, 0.06);
  ASSERT_FALSE(path_free_on_map(first, map, robot, X_FS));
  ASSERT_EQ(reference_status(map, robot, X_FS, start, kMarginM), ConfigStatus::kFree);
  ASSERT_EQ(reference_status(map, robot, X_FS, goal, kMarginM), ConfigStatus::kFree);
  checker->refresh();
  ss.getProblemDefinition()->clearSolutionPaths();
  ASSERT_EQ(ss.solve(after_evaluations(30)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_TRUE(path_free_on_map(ss.getSolutionPath(), map, robot, X_FS));
  ob::PlannerData data(ss.getSpaceInformation());
  ss.getPlannerData(data);
  EXPECT_LT(data.numVertices(), static_cast<unsigned int>(planner->roadmap()->num_nodes()));
}

}  // namespace
}  // namespace insitu
