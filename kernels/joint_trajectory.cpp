#include "kernels/joint_trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace insitu {
namespace {

/// The path parameter's limits on one segment: s' <= v_s and |s''| <= a_s, from the joints
/// that move (each joint j moves |to_j - from_j| per unit of s). Infinite when nothing moves.
struct ParameterLimits {
  double v_s = std::numeric_limits<double>::infinity();
  double a_s = std::numeric_limits<double>::infinity();
};

ParameterLimits parameter_limits(const JointVector& from, const JointVector& to,
                                 const JointRateLimits& limits) {
  ParameterLimits p;
  for (std::size_t j = 0; j < from.size(); ++j) {
    const double d = std::abs(to[j] - from[j]);
    if (d == 0.0) continue;
    p.v_s = std::min(p.v_s, limits.velocity_rad_s[j] / d);
    p.a_s = std::min(p.a_s, limits.acceleration_rad_s2[j] / d);
  }
  return p;
}

/// The unit-distance profile of parameter limits p: the time spent accelerating (as much
/// decelerating) and the peak speed reached.
struct Profile {
  double ramp_s = 0.0;
  double peak = 0.0;
  double total_s = 0.0;
};

Profile profile(const ParameterLimits& p) {
  Profile out;
  if (!std::isfinite(p.a_s)) return out;  // nothing moves
  // Reaching v_s takes v_s / a_s and covers v_s^2 / (2 a_s) each way; a unit distance too short
  // for both ramps is a triangle with peak sqrt(a_s).
  if (p.v_s * p.v_s / p.a_s >= 1.0) {
    out.peak = std::sqrt(p.a_s);
    out.ramp_s = out.peak / p.a_s;
    out.total_s = 2.0 * out.ramp_s;
  } else {
    out.peak = p.v_s;
    out.ramp_s = p.v_s / p.a_s;
    out.total_s = 1.0 / p.v_s + out.ramp_s;
  }
  return out;
}

}  // namespace

double segment_time_s(const JointVector& from, const JointVector& to,
                      const JointRateLimits& limits) {
  return profile(parameter_limits(from, to, limits)).total_s;
}

std::vector<double> waypoint_times_s(const std::vector<JointVector>& waypoints_rad,
                                     const JointRateLimits& limits) {
  std::vector<double> times;
  times.reserve(waypoints_rad.size());
  double t = 0.0;
  for (std::size_t i = 0; i < waypoints_rad.size(); ++i) {
    if (i > 0) t += segment_time_s(waypoints_rad[i - 1], waypoints_rad[i], limits);
    times.push_back(t);
  }
  return times;
}

SegmentState segment_state(const JointVector& from, const JointVector& to,
                           const JointRateLimits& limits, double t_s) {
  const ParameterLimits p = parameter_limits(from, to, limits);
  const Profile prof = profile(p);
  const double t = std::clamp(t_s, 0.0, prof.total_s);
  double s = 1.0;
  double ds = 0.0;
  if (prof.total_s > 0.0) {
    const double coast_end = prof.total_s - prof.ramp_s;
    if (t < prof.ramp_s) {
      s = 0.5 * p.a_s * t * t;
      ds = p.a_s * t;
    } else if (t <= coast_end) {
      s = 0.5 * p.a_s * prof.ramp_s * prof.ramp_s + prof.peak * (t - prof.ramp_s);
      ds = prof.peak;
    } else {
      const double left = prof.total_s - t;
      s = 1.0 - 0.5 * p.a_s * left * left;
      ds = p.a_s * left;
    }
  }
  SegmentState state;
  for (std::size_t j = 0; j < from.size(); ++j) {
    state.q_rad[j] = from[j] + s * (to[j] - from[j]);
    state.velocity_rad_s[j] = ds * (to[j] - from[j]);
  }
  return state;
}

}  // namespace insitu
