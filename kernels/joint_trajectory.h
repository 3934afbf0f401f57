#pragma once
/// @file
/// Time parameterisation of a joint-space path: how long the arm takes to follow it under its
/// joint velocity and acceleration limits.
///
/// A path is a list of configurations joined by straight lines in joint space (the Executor's
/// contract, stages/executor.h). The arm comes to rest at every waypoint (a UR `movej` to each
/// waypoint without a blend radius), and moves along each segment on the time-optimal
/// rest-to-rest profile: every joint follows the same path parameter s(t) in [0, 1], which
/// accelerates at the largest rate any joint allows, coasts at the largest speed any joint
/// allows, and decelerates symmetrically (a trapezoid; a triangle when the segment is too short
/// to reach that speed). On a straight segment the limits on s are constants, so this profile
/// is the fastest one that keeps every joint within its limits. The limits (JointRateLimits,
/// schemas/robot_config.h) are the arm's at its speed scale, RobotConfig::scaled_rate_limits().

#include <vector>

#include "schemas/robot_config.h"

namespace insitu {

/// The rest-to-rest time of the straight segment from `from` to `to`, seconds (0 when they are
/// equal).
double segment_time_s(const JointVector& from, const JointVector& to,
                      const JointRateLimits& limits);

/// The time at which the arm is at each waypoint, seconds from the start: times[0] = 0, then
/// the running sum of segment_time_s(). Empty for an empty path.
std::vector<double> waypoint_times_s(const std::vector<JointVector>& waypoints_rad,
                                     const JointRateLimits& limits);

/// Where the arm is, and how fast each joint moves, `t_s` seconds into the segment from `from`
/// to `to` (clamped to [0, segment_time_s()]).
struct SegmentState {
  JointVector q_rad{};
  JointVector velocity_rad_s{};
};
SegmentState segment_state(const JointVector& from, const JointVector& to,
                           const JointRateLimits& limits, double t_s);

}  // namespace insitu
