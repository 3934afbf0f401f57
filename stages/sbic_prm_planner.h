#pragma once
/// @file
/// SBIC-PRM (stages/sbic_prm.h) as an OMPL planner, so that OMPL users can call it:
/// SbicPrmPlanner derives from ompl::base::Planner and drives an SbicPrm through solve(),
/// clear(), setup() and getPlannerData(); ThreeStateValidityChecker is the OMPL validity
/// checker that also tells unknown from occupied; ArmMapValidityChecker is insitu's
/// arm-versus-voxel-map check (kernels/arm_map_check.h, through the MapOracle SBIC-PRM uses in
/// the scan loop) as one.
///
/// This header includes OMPL's, unlike sbic_prm.h: a planner is an OMPL class. That is why
/// insitu_stages exports OMPL's include directories (stages/CMakeLists.txt).

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <ompl/base/Planner.h>
#include <ompl/base/StateValidityChecker.h>

#include "kernels/arm_map_check.h"
#include "kernels/parallel.h"
#include "schemas/config_status.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "stages/sbic_prm.h"

namespace insitu {

class MapOracle;

/// An OMPL validity checker with SBIC-PRM's three states. isValid() is "known free": an unknown
/// state is not valid, so OMPL's own tools (PathGeometric::check(), SpaceInformation::
/// checkMotion(), PathSimplifier) never accept a motion through unknown space; status() tells
/// unknown from occupied, which SbicPrmPlanner needs to keep unknown samples and edges for a
/// later solve() instead of discarding them.
///
/// Monotone map (see ConfigOracle): between solve() calls a state may go from unknown to free or
/// to occupied; a state once free must stay free unless the checker is an ArmMapValidityChecker
/// (which reports the voxels that turned occupied) or the planner is clear()ed.
class ThreeStateValidityChecker : public ompl::base::StateValidityChecker {
 public:
  explicit ThreeStateValidityChecker(ompl::base::SpaceInformation* si)
      : ompl::base::StateValidityChecker(si) {}
  explicit ThreeStateValidityChecker(const ompl::base::SpaceInformationPtr& si)
      : ompl::base::StateValidityChecker(si) {}

  /// The status of `state` with a witness of the checker's choosing (ConfigCheck::kNone when
  /// it has none) that witness_changed() interprets. Must be thread-safe when the planner's
  /// "threads" parameter is above 1.
  virtual ConfigCheck status(const ompl::base::State* state) const = 0;
  /// False promises that status() of a state that returned `check` (kUnknown) would still not
  /// return kFree. The default, true, makes every solve() re-check every unknown sample and
  /// edge. Thread-safe like status().
  virtual bool witness_changed(const ConfigCheck& check) const {
    (void)check;
    return true;
  }

  /// status(state) is kFree.
  bool isValid(const ompl::base::State* state) const final {
    return status(state).status == ConfigStatus::kFree;
  }
  using ompl::base::StateValidityChecker::isValid;
};

/// insitu's map check as an OMPL checker: the state (a 6-dimensional RealVectorStateSpace of
/// joint angles, radians) is the arm's configuration; its status is ArmMapChecker's on `map`
/// for `robot` with the scanner mount X_FS (scanner in flange) and `check`'s safety margin.
/// SbicPrmPlanner asks its MapOracle directly (same statuses), so the roadmap also learns which
/// map cells a node's or an edge's body reaches and re-checks only those a map change touches.
///
/// Map updates: after changing the map, call refresh() once before the next solve(). A voxel
/// may change in any way (unknown to free or occupied, and free to occupied, which refresh()
/// reports to the roadmap; occupied to free leaves configurations discarded: conservative).
class ArmMapValidityChecker final : public ThreeStateValidityChecker {
 public:
  /// `map` must outlive the checker and not move. @throws std::invalid_argument if the space
  /// is not a 6-dimensional ompl::base::RealVectorStateSpace, or check.margin_m is negative.
  ArmMapValidityChecker(const ompl::base::SpaceInformationPtr& si, const VoxelGrid& map,
                        const RobotConfig& robot, const Pose& X_FS, ArmMapCheckConfig check = {});
  ~ArmMapValidityChecker() override;

  ConfigCheck status(const ompl::base::State* state) const override;
  bool witness_changed(const ConfigCheck& check) const override;

  /// After a map update: rebuilds the checker's summary of the map and notes the voxels that
  /// turned from free to occupied since construction or the previous refresh(), for the
  /// roadmap's next update. Not concurrent with status() or a solve().
  void refresh(Parallelism parallelism = Parallelism{1});

  /// The oracle SbicPrm asks (ConfigOracle over ArmMapChecker, stages/roadmap_stage.h).
  const ConfigOracle& oracle() const;

 private:
  RobotConfig robot_;
  std::unique_ptr<ArmMapChecker> checker_;
  std::unique_ptr<MapOracle> oracle_;
  std::vector<std::uint8_t> previous_states_;  ///< the map at the last refresh()
};

/// SBIC-PRM behind ompl::base::Planner.
///
/// Space: a 6-dimensional ompl::base::RealVectorStateSpace (joint angles, radians; setup()
/// throws ompl::Exception otherwise, so MoveIt's own joint-model state spaces are not taken);
/// its bounds are SbicPrm's joint limits. SbicPrm samples a window of width 2 pi of a dimension
/// whose bounds are wider (q and q + 2 pi are one pose of a revolute joint; see SbicPrm), and
/// the starts, goals and paths may lie anywhere inside.
///
/// Validity: the SpaceInformation's checker. A ThreeStateValidityChecker gives the three
/// states (an ArmMapValidityChecker its MapOracle); any other checker's valid is free and
/// invalid is occupied (the roadmap then keeps its free nodes and edges across solves: clear()
/// it if a valid state may turn invalid). Edges are SbicPrm's local planner (straight
/// joint-space segments checked at steps of at most "max_step" on every joint), not
/// SpaceInformation::checkMotion().
///
/// solve(ptc): the first solve after setup() or clear() builds the roadmap of
/// "initial_samples" samples (whatever ptc says: the build is not interruptible); a later one
/// updates it (SbicPrm::update(): unknown samples and edges whose witness changed are
/// re-checked). The problem's start states and goal states (the goal must be an
/// ompl::base::GoalSampleableRegion; a region gives one more state each round, and states until
/// one is free at first) become nodes if they are known free and inside the bounds (every solve
/// asks again: one unknown before may be free now), and the shortest roadmap path from a start
/// to a goal (Dijkstra on joint-space L2, SbicPrm::shortest_path()) is the solution. While
/// there is none and ptc is false, each round adds "batch_samples" uniform samples (0: the
/// roadmap does not grow, one query). Returns:
/// - EXACT_SOLUTION: the path is added to the ProblemDefinition (an
///   ompl::geometric::PathGeometric from a start state to a goal state, every state and every
///   segment known free at the local planner's resolution);
/// - TIMEOUT: no path (ptc became true, or batch_samples is 0); nothing is added;
/// - INVALID_START / INVALID_GOAL: no start / no goal state is known free;
/// - UNRECOGNIZED_GOAL_TYPE: the goal cannot be sampled.
/// The roadmap persists across solve() calls until clear(); clearQuery() (and a new problem
/// definition, or a new goal in it) forgets only the goal states drawn; the start states are
/// read from the problem definition at every solve(). Deterministic: the same parameters, problem
/// and checker answers give the same roadmap and paths, at any "threads".
///
/// Parameters (params(), OMPL's ParamSet; the ones that shape the roadmap discard it when
/// changed, the next solve() builds it anew):
/// - initial_samples (int > 0, 1000): samples of the first build;
/// - batch_samples (int >= 0, 500): samples added per round while there is no path;
/// - max_nearest_neighbors (int >= 1, 10): SbicPrmConfig::k_neighbors;
/// - max_step (double >= 0, 0): the local planner's step on every joint, radians; 0 takes the
///   space's longest valid segment length / sqrt(6), so that an edge is checked at least as
///   densely as checkMotion() would check it;
/// - max_edge_length (double > 0, inf): SbicPrmConfig::max_edge_length_rad;
/// - seed (unsigned, 1): seeds the samples (SbicPrmConfig::seed and the batches);
/// - threads (int >= 1, 1): checks run on this many threads (the checker must be thread-safe
///   beyond 1; ArmMapValidityChecker is).
/// Out of range values make setup() (or solve()) throw ompl::Exception naming the parameter.
class SbicPrmPlanner final : public ompl::base::Planner {
 public:
  explicit SbicPrmPlanner(const ompl::base::SpaceInformationPtr& si);
  ~SbicPrmPlanner() override;

  void setup() override;
  ompl::base::PlannerStatus solve(const ompl::base::PlannerTerminationCondition& ptc) override;
  /// Discards the roadmap and the query.
  void clear() override;
  /// Forgets the starts and goals; the roadmap stays.
  void clearQuery() override;
  void setProblemDefinition(const ompl::base::ProblemDefinitionPtr& pdef) override;
  /// The roadmap's nodes (removed ones excluded; starts and goals marked as such; tag: the
  /// smallest node id of the node's connected component) and its free edges, each in both
  /// directions with its joint-space L2 length as weight, as OMPL's PRM reports them.
  /// properties: "roadmap_nodes INTEGER", "free_edges INTEGER", "unknown_samples INTEGER",
  /// "unknown_edges INTEGER".
  void getPlannerData(ompl::base::PlannerData& data) const override;

  /// The roadmap, nullptr before the first solve() after setup() or clear().
  const SbicPrm* roadmap() const { return prm_.get(); }

  void setInitialSamples(int n);
  int getInitialSamples() const { return initial_samples_; }
  void setBatchSamples(int n) { batch_samples_ = n; }
  int getBatchSamples() const { return batch_samples_; }
  void setMaxNearestNeighbors(int k);
  int getMaxNearestNeighbors() const { return k_neighbors_; }
  void setMaxStep(double step_rad);
  double getMaxStep() const { return max_step_rad_; }
  void setMaxEdgeLength(double length_rad);
  double getMaxEdgeLength() const { return max_edge_length_rad_; }
  void setSeed(unsigned long seed);
  unsigned long getSeed() const { return seed_; }
  void setThreads(int threads) { threads_ = threads; }
  int getThreads() const { return threads_; }

 private:
  /// Throws ompl::Exception naming the first parameter out of range.
  void check_parameters() const;
  /// The SbicPrm configuration from the parameters (max_step resolved).
  SbicPrmConfig prm_config() const;
  /// Mirrors the roadmap's nodes as OMPL states (PlannerData refers to them).
  void sync_node_states();
  void free_node_states();

  int initial_samples_ = 1000;
  int batch_samples_ = 500;
  int k_neighbors_ = 10;
  double max_step_rad_ = 0.0;
  double max_edge_length_rad_ = std::numeric_limits<double>::infinity();
  unsigned long seed_ = 1;
  int threads_ = 1;

  std::unique_ptr<SbicPrm> prm_;
  std::uint64_t batches_ = 0;  ///< batches drawn since the build (each its own sample stream)
  std::vector<JointVector> starts_rad_;
  ompl::base::GoalPtr goal_;          ///< the goal goals_rad_ were drawn from
  std::vector<JointVector> goals_rad_;  ///< goal states drawn so far (free or not)
  std::vector<int> start_nodes_;  ///< their node ids at the last solve() (-1: not free)
  std::vector<int> goal_nodes_;
  std::vector<ompl::base::State*> node_states_;  ///< node id -> its state
};

}  // namespace insitu
