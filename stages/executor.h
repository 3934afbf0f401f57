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

/// What a relocation of the arm's base did (Executor::relocate()).
struct RelocationResult {
  bool moved = false;            ///< false: the base stands where it stood
  Pose X_WB = Pose::Identity();  ///< where the executor believes the base now stands (world)
  JointVector reported_rad{};    ///< the configuration the arm reports after it
  double duration_s = 0;         ///< how long it took, seconds (0 when not known)
  std::string message;           ///< why not, when !moved; may be empty otherwise
  explicit operator bool() const { return moved; }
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
  /// Moves the arm's base to `X_WB` (the world pose of a base station), the arm keeping its
  /// present configuration (the caller brings it to its home first): on a real cell an
  /// operator pushes the cart there, so the base lands near X_WB, not on it. Scans taken after
  /// it report their scanner poses through the base pose returned. An executor that cannot
  /// move its base (the default) returns !moved with a message saying so.
  virtual RelocationResult relocate(const Pose& X_WB) {
    RelocationResult out;
    out.reported_rad = reported_configuration();
    out.message = "this executor cannot move the arm's base";
    return out;
  }
};

}  // namespace insitu
