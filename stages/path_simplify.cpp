#include "stages/path_simplify.h"

#include <cmath>
#include <cstring>
#include <memory>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>

#include "stages/path_search.h"
#include "stages/sbic_prm_planner.h"

namespace insitu {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

JointVector joints_of(const ob::State* s) {
  const double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
  JointVector q;
  for (int j = 0; j < 6; ++j) q[j] = v[j];
  return q;
}

/// The roadmap's oracle as OMPL's validity checker: free is valid; unknown and occupied not.
class OracleValidity final : public ThreeStateValidityChecker {
 public:
  OracleValidity(const ob::SpaceInformationPtr& si, const ConfigOracle& oracle)
      : ThreeStateValidityChecker(si), oracle_(&oracle) {}
  ConfigCheck status(const ob::State* state) const override {
    return oracle_->check(joints_of(state));
  }

 private:
  const ConfigOracle* oracle_;
};

/// A motion is valid as path_is_free() says: every step of at most max_step_rad on every joint
/// after s1 (s1 itself is the caller's) is free.
class StepMotionValidator final : public ob::MotionValidator {
 public:
  StepMotionValidator(const ob::SpaceInformationPtr& si, const ConfigOracle& oracle,
                      double max_step_rad)
      : ob::MotionValidator(si), oracle_(&oracle), max_step_rad_(max_step_rad) {}
  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    const bool ok = for_each_path_step({joints_of(s1), joints_of(s2)}, max_step_rad_,
                                       [&](const JointVector& q) { return is_free(q); });
    ok ? ++valid_ : ++invalid_;
    return ok;
  }
  bool checkMotion(const ob::State* s1, const ob::State* s2,
                   std::pair<ob::State*, double>& last_valid) const override {
    const JointVector a = joints_of(s1), b = joints_of(s2);
    double longest = 0;
    for (int j = 0; j < 6; ++j) longest = std::max(longest, std::abs(b[j] - a[j]));
    const int steps = std::max(1, static_cast<int>(std::ceil(longest / max_step_rad_)));
    int good = 0;
    for_each_path_step({a, b}, max_step_rad_, [&](const JointVector& q) {
      if (!is_free(q)) return false;
      ++good;
      return true;
    });
    const bool ok = good == steps;
    if (!ok) {
      last_valid.second = static_cast<double>(good) / steps;
      if (last_valid.first != nullptr)
        si_->getStateSpace()->interpolate(s1, s2, last_valid.second, last_valid.first);
    }
    ok ? ++valid_ : ++invalid_;
    return ok;
  }

 private:
  bool is_free(const JointVector& q) const {
    return oracle_->check(q).status == ConfigStatus::kFree;
  }
  const ConfigOracle* oracle_;
  double max_step_rad_;
};

/// PathSimplifier with its random choices from our seed (its RNG is protected and seeded from
/// OMPL's process-wide seed generator; ompl::RNG::setLocalSeed restarts it).
class SeededPathSimplifier final : public og::PathSimplifier {
 public:
  SeededPathSimplifier(const ob::SpaceInformationPtr& si, std::uint32_t seed)
      : og::PathSimplifier(si) {
    rng_.setLocalSeed(seed);
  }
};

double length_rad(const std::vector<JointVector>& path) {
  double total = 0;
  for (std::size_t i = 1; i < path.size(); ++i) {
    double sq = 0;
    for (int j = 0; j < 6; ++j) sq += (path[i][j] - path[i - 1][j]) * (path[i][j] - path[i - 1][j]);
    total += std::sqrt(sq);
  }
  return total;
}

/// FNV-1a over the seed and the path's numbers: the same path always gets the same seed.
std::uint32_t path_seed(const std::vector<JointVector>& path, std::uint64_t seed) {
  std::uint64_t h = 1469598103934665603ull;
  const auto mix = [&](const void* data, std::size_t n) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ bytes[i]) * 1099511628211ull;
  };
  mix(&seed, sizeof seed);
  for (const JointVector& q : path) mix(q.data(), sizeof(double) * q.size());
  return static_cast<std::uint32_t>(h ^ (h >> 32));
}

}  // namespace

SimplifyResult simplify_path(const std::vector<JointVector>& path_rad, const RobotConfig& robot,
                             const ConfigOracle& oracle, double max_step_rad, std::uint64_t seed) {
  SimplifyResult result;
  result.path_rad = path_rad;
  result.length_before_rad = result.length_after_rad = length_rad(path_rad);
  if (path_rad.size() < 3) return result;

  // Bounds: the joint limits, widened to hold the path (its start is a reported configuration,
  // which joint noise may put a hair beyond a limit).
  auto space = std::make_shared<ob::RealVectorStateSpace>(6);
  ob::RealVectorBounds bounds(6);
  for (int j = 0; j < 6; ++j) {
    double lo = robot.joint_limits[j].lo_rad, hi = robot.joint_limits[j].hi_rad;
    for (const JointVector& q : path_rad) {
      lo = std::min(lo, q[j]);
      hi = std::max(hi, q[j]);
    }
    bounds.setLow(j, lo);
    bounds.setHigh(j, hi);
  }
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(std::make_shared<OracleValidity>(si, oracle));
  si->setMotionValidator(std::make_shared<StepMotionValidator>(si, oracle, max_step_rad));
  si->setup();

  og::PathGeometric path(si);
  for (const JointVector& q : path_rad) {
    ob::State* s = si->allocState();
    double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
    for (int j = 0; j < 6; ++j) v[j] = q[j];
    path.append(s);
    si->freeState(s);
  }
  SeededPathSimplifier simplifier(si, path_seed(path_rad, seed));
  // Every pair of waypoints may be tried (range ratio 1); then shortcuts between points along
  // the segments, as many tries as OMPL's default for reduceVertices' result, twice.
  simplifier.reduceVertices(path, 0, 0, 1.0);
  const unsigned tries = 2 * static_cast<unsigned>(path.getStateCount()) + 8;
  simplifier.shortcutPath(path, tries, tries, 0.5, 0.005);
  simplifier.collapseCloseVertices(path);

  std::vector<JointVector> out;
  for (std::size_t i = 0; i < path.getStateCount(); ++i) out.push_back(joints_of(path.getState(i)));
  // The ends are the input's, bit for bit (the simplifier keeps them; make it a contract).
  if (out.size() < 2 || out.front() != path_rad.front() || out.back() != path_rad.back())
    return result;
  const double after = length_rad(out);
  // The whole result against the map, step by step from the arm's configuration on, before it
  // replaces the input.
  if (!(after < result.length_before_rad) ||
      !for_each_path_step(out, max_step_rad, [&](const JointVector& q) {
        return oracle.check(q).status == ConfigStatus::kFree;
      }))
    return result;
  result.path_rad = std::move(out);
  result.length_after_rad = after;
  result.simplified = true;
  return result;
}

bool PathSimplifyStage::should_run(const BufferStore& buffers) const {
  const PlannedPath& path = buffers.get(buffer::kPath);
  return config_.enabled && !path.stop && path.waypoints_rad.size() >= 3 &&
         buffers.get(buffer::kRoadmap).oracle != nullptr;
}

void PathSimplifyStage::run(BufferStore& buffers) {
  PlannedPath& path = buffers.get(buffer::kPath);
  const Roadmap& roadmap = buffers.get(buffer::kRoadmap);
  SimplifyResult r = simplify_path(path.waypoints_rad, robot_, *roadmap.oracle,
                                   roadmap.prm->config().max_step_rad, config_.seed);
  path.waypoints_rad = std::move(r.path_rad);
}

}  // namespace insitu
