#include "pipeline/sim/sim_executor.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "kernels/joint_trajectory.h"
#include "kernels/ur_kinematics.h"
#include "schemas/error.h"

namespace insitu {
namespace {

bool within_limits(const RobotConfig& robot, const JointVector& q_rad, int* bad_joint) {
  for (int j = 0; j < 6; ++j) {
    const JointLimit& limit = robot.joint_limits[j];
    if (!(q_rad[j] >= limit.lo_rad && q_rad[j] <= limit.hi_rad)) {
      *bad_joint = j;
      return false;
    }
  }
  return true;
}

double joint_distance_rad(const JointVector& a, const JointVector& b) {
  double sum = 0.0;
  for (int j = 0; j < 6; ++j) sum += (a[j] - b[j]) * (a[j] - b[j]);
  return std::sqrt(sum);
}

// A scan's noise key: a SplitMix64 mix of the run seed and the scan index.
std::uint64_t scan_seed(std::uint64_t seed, int index) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (static_cast<std::uint64_t>(index) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

SimExecutor::SimExecutor(const Scene& scene, std::uint64_t seed, SimExecutorConfig config)
    : scene_(scene),
      config_(config),
      seed_(seed),
      world_(scene_),
      scanner_(scene_.scanner, world_),
      clearance_(scene_),
      rng_(seed),
      true_rad_(scene_.robot.home_rad),
      reported_X_WB_(scene_.robot.X_WB) {
  const std::string file = scene_.file.string();
  int bad = -1;
  if (!within_limits(scene_.robot, true_rad_, &bad)) {
    throw InputError(file, "/robot/home_deg/" + std::to_string(bad),
                     "the home configuration is outside joint " + std::to_string(bad + 1) +
                         "'s limits");
  }
  const ClearanceQuery nearest = clearance_.closest(true_rad_);
  if (nearest.distance_m <= 0.0) {
    std::ostringstream msg;
    msg << "the arm at its home configuration collides with "
        << (nearest.shape_is_object ? "/objects/" : "/obstacles/") << nearest.shape_index;
    throw InputError(file, "/robot/home_deg", msg.str());
  }
  safety_.min_clearance_m = nearest.distance_m;
  safety_.checked_configurations = 1;
  come_to_rest();
}

void SimExecutor::come_to_rest() {
  std::normal_distribution<double> noise(0.0, scene_.robot.joint_noise_rad);
  for (int j = 0; j < 6; ++j)
    reported_rad_[j] = true_rad_[j] + (scene_.robot.joint_noise_rad > 0 ? noise(rng_) : 0.0);
}

bool SimExecutor::check(const JointVector& q_rad) {
  const double d = clearance_.min_distance_m(q_rad);
  ++safety_.checked_configurations;
  safety_.min_clearance_m = std::min(safety_.min_clearance_m, d);
  if (d <= 0.0) {
    ++safety_.collisions;
    return false;
  }
  return true;
}

void SimExecutor::place_at(const JointVector& q_rad, int scans_taken) {
  int bad = -1;
  if (!within_limits(scene_.robot, q_rad, &bad))
    throw std::invalid_argument("the configuration is outside joint " + std::to_string(bad + 1) +
                                "'s limits");
  const double d = clearance_.min_distance_m(q_rad);
  if (d <= 0.0) throw std::invalid_argument("the arm there touches the scene");
  ++safety_.checked_configurations;
  safety_.min_clearance_m = std::min(safety_.min_clearance_m, d);
  true_rad_ = q_rad;
  reported_rad_ = q_rad;
  // A stream of its own (scan_seed's indices are >= 0), so resuming never replays the noise of
  // the scans the dataset already holds.
  rng_.seed(scan_seed(seed_, -2 - scans_taken));
}

MotionResult SimExecutor::move(const JointTrajectory& trajectory) {
  const std::vector<JointVector>& path_rad = trajectory.waypoints_rad;
  const JointRateLimits limits = scene_.robot.scaled_rate_limits();
  MotionResult result;
  for (std::size_t i = 0; i < path_rad.size(); ++i) {
    int bad = -1;
    if (!within_limits(scene_.robot, path_rad[i], &bad)) {
      result.status = MotionResult::Status::kFailed;
      result.message = "waypoint " + std::to_string(i) + " is outside joint " +
                       std::to_string(bad + 1) + "'s limits; the arm did not move";
      result.reported_rad = reported_rad_;
      return result;
    }
  }
  // The path's first entry is where the planner believes the arm is (a reported value); the
  // arm itself starts from where it truly is.
  for (std::size_t i = path_rad.empty() ? 0 : 1; i < path_rad.size(); ++i) {
    const JointVector from = true_rad_;
    const JointVector& to = path_rad[i];
    double largest = 0.0;
    for (int j = 0; j < 6; ++j) largest = std::max(largest, std::abs(to[j] - from[j]));
    const int steps = std::max(1, static_cast<int>(std::ceil(largest / config_.check_step_rad)));
    for (int s = 1; s <= steps; ++s) {
      JointVector q;
      const double t = static_cast<double>(s) / steps;
      // The last step ends on the waypoint itself, not on from + (to - from), which rounding
      // may put a bit off it: an arm that reaches a waypoint is at the commanded angles.
      for (int j = 0; j < 6; ++j) q[j] = s == steps ? to[j] : from[j] + t * (to[j] - from[j]);
      if (!check(q)) {
        result.duration_s += segment_time_s(from, true_rad_, limits);
        result.status = MotionResult::Status::kFailed;
        result.message = "protective stop: contact with the scene on segment " +
                         std::to_string(i) + "; the arm stopped before it";
        come_to_rest();
        result.reported_rad = reported_rad_;
        return result;
      }
      result.path_length_rad += joint_distance_rad(q, true_rad_);
      true_rad_ = q;
    }
    result.duration_s += segment_time_s(from, to, limits);
  }
  come_to_rest();
  result.reported_rad = reported_rad_;
  return result;
}

Pose SimExecutor::scanner_pose(const JointVector& q_rad) const {
  return scene_.robot.X_WB * forward_kinematics(scene_.robot, q_rad) * scene_.scanner.X_FS;
}

Scan SimExecutor::scan(int index) {
  Scan scan;
  scan.index = index;
  scanner_.scan(scanner_pose(true_rad_), scan_seed(seed_, index), &scan.image);
  scan.joint_rad = reported_rad_;
  scan.X_WS = reported_X_WB_ * forward_kinematics(scene_.robot, reported_rad_) *
              scene_.scanner.X_FS;
  scan.duration_s = scene_.scanner.scan_time_s;
  return scan;
}

RelocationResult SimExecutor::relocate(const Pose& X_WB) {
  const BaseStations& stations = scene_.robot.stations;
  std::mt19937_64 placement(scan_seed(seed_ ^ 0x5157A71045ull, relocations_++));
  std::uniform_real_distribution<double> offset(-stations.placement_error_m,
                                                stations.placement_error_m);
  std::uniform_real_distribution<double> turn(-stations.placement_error_rad,
                                              stations.placement_error_rad);
  Pose E = Pose::Identity();
  E.translation() = Eigen::Vector3d(offset(placement), offset(placement), 0.0);
  E.linear() = Eigen::AngleAxisd(turn(placement), Eigen::Vector3d::UnitZ()).toRotationMatrix();

  Scene moved = scene_;
  moved.robot.X_WB = X_WB * E;
  TrueClearance there(moved);
  RelocationResult out;
  out.duration_s = stations.relocation_time_s;
  const double d = there.min_distance_m(true_rad_);
  ++safety_.checked_configurations;
  safety_.min_clearance_m = std::min(safety_.min_clearance_m, d);
  if (d <= 0.0) {
    ++safety_.collisions;
    out.reported_rad = reported_rad_;
    out.X_WB = reported_X_WB_;
    out.message = "the arm at that base touches the scene; the cart was not put there";
    return out;
  }
  scene_ = std::move(moved);
  clearance_ = std::move(there);
  reported_X_WB_ = X_WB;
  come_to_rest();
  out.moved = true;
  out.X_WB = X_WB;
  out.reported_rad = reported_rad_;
  return out;
}

}  // namespace insitu
