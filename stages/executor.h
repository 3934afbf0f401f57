#pragma once
/// @file
/// Executor: what moves the arm and takes scans. The simulator (pipeline/sim) is the built-in
/// implementation; a real arm's driver plugs in behind the same interface.

#include <string>
#include <vector>

#include "schemas/robot_config.h"
#include "schemas/scan.h"

namespace insitu {

/// A path to execute and when the arm is to be at each waypoint: waypoints_rad as the planners
/// give it (the first entry the current reported configuration, consecutive entries joined by
/// straight lines in joint space), times_s[i] the time from the motion's start at which the arm
/// is at rest on waypoint i (times_s[0] = 0; kernels/joint_trajectory.h). Both the same length.
struct JointTrajectory {
  std::vector<JointVector> waypoints_rad;
  std::vector<double> times_s;
};

/// `waypoints_rad` timed under `limits` (kernels/joint_trajectory.h; the arm's limits at its
/// speed scale, RobotConfig::scaled_rate_limits()).
JointTrajectory time_path(std::vector<JointVector> waypoints_rad, const JointRateLimits& limits);

struct MotionResult {
  enum class Status { kReached, kFailed };
  Status status = Status::kReached;
  JointVector reported_rad{};   ///< where the robot says it ended up
  double path_length_rad = 0;   ///< sum over segments of the joint-space Euclidean length
  double duration_s = 0;        ///< how long the motion took, seconds (to the stop, when kFailed)
  std::string message;          ///< why, when kFailed
  explicit operator bool() const { return status == Status::kReached; }
};

class Executor {
 public:
  virtual ~Executor() = default;
  /// The configuration the robot reports now (with its sensing errors).
  virtual JointVector reported_configuration() = 0;
  /// Moves along `trajectory`: through its waypoints, on its timing where the arm can keep it.
  virtual MotionResult move(const JointTrajectory& trajectory) = 0;
  /// Takes one range image where the arm stands; `index` is the scan's number in the run. The
  /// scan's duration_s says how long it took.
  virtual Scan scan(int index) = 0;
};

}  // namespace insitu
