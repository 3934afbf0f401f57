// The time parameterisation against closed forms worked out by hand, and against an independent
// forward simulation of the path parameter (bang-coast-bang with braking, 10 us steps), which
// finds the fastest rest-to-rest motion without knowing the trapezoid's formulas.

#include "kernels/joint_trajectory.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace insitu {
namespace {

JointRateLimits uniform(double v, double a) {
  JointRateLimits l;
  l.velocity_rad_s.fill(v);
  l.acceleration_rad_s2.fill(a);
  return l;
}

TEST(JointTrajectory, ClosedFormsOfOneJoint) {
  const JointRateLimits l = uniform(1.0, 1.0);
  const JointVector zero{};
  JointVector to{};
  // 4 rad at 1 rad/s, 1 rad/s^2: 1 s up (0.5 rad), 3 s coasting (3 rad), 1 s down: 5 s.
  to[0] = 4.0;
  EXPECT_NEAR(segment_time_s(zero, to, l), 5.0, 1e-12);
  // 1 rad: exactly reaches 1 rad/s at the midpoint: a triangle of 2 s.
  to[0] = -1.0;
  EXPECT_NEAR(segment_time_s(zero, to, l), 2.0, 1e-12);
  // 0.25 rad: a triangle, 0.125 rad each way at 1 rad/s^2: 2 * 0.5 s.
  to[0] = 0.25;
  EXPECT_NEAR(segment_time_s(zero, to, l), 1.0, 1e-12);
  EXPECT_EQ(segment_time_s(zero, zero, l), 0.0);
}

TEST(JointTrajectory, TheJointsLimitsCombineAndAllJointsArriveTogether) {
  JointRateLimits l = uniform(2.0, 10.0);
  l.velocity_rad_s[1] = 0.5;  // joint 2 is slow
  const JointVector from{};
  const JointVector to{3.0, 1.0, 0, 0, 0, 0};
  // Joint 2 sets the speed (0.5 rad/s over its 1 rad: s' <= 0.5) and joint 1 the acceleration
  // (10 rad/s^2 over its 3 rad: s'' <= 10/3): 1 / 0.5 + 0.5 / (10 / 3) = 2.15 s, longer than
  // either joint alone would take (3 / 2 + 2 / 10 = 1.7 s; 1 / 0.5 + 0.5 / 10 = 2.05 s).
  const double T = segment_time_s(from, to, l);
  EXPECT_NEAR(T, 2.15, 1e-12);
  // Both arrive together: halfway in time, both are halfway.
  const SegmentState mid = segment_state(from, to, l, T / 2);
  EXPECT_NEAR(mid.q_rad[0] / 3.0, mid.q_rad[1] / 1.0, 1e-12);
  EXPECT_NEAR(mid.q_rad[1], 0.5, 1e-12);
  EXPECT_NEAR(mid.velocity_rad_s[1], 0.5, 1e-12);
  EXPECT_NEAR(mid.velocity_rad_s[0], 1.5, 1e-12);
}

TEST(JointTrajectory, SpeedScaleDividesEveryDuration) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur10e", &robot));
  const JointVector from{0.1, -1.0, 2.0, 0.3, -0.2, 1.0};
  const JointVector to{1.5, -0.4, 0.5, 0.0, 0.9, -2.0};
  robot.speed_scale = 1.0;
  const double full_s = segment_time_s(from, to, robot.scaled_rate_limits());
  for (double scale : {0.5, 0.2}) {
    robot.speed_scale = scale;
    EXPECT_NEAR(segment_time_s(from, to, robot.scaled_rate_limits()), full_s / scale, 1e-9);
  }
}

/// The independent reference: the path parameter driven forward in steps of dt at full
/// acceleration until the distance left is what braking at full deceleration needs, never
/// above the speed limit. Returns the time to cover the unit distance.
double simulated_time_s(double v_s, double a_s, double dt) {
  double s = 0.0, ds = 0.0, t = 0.0;
  while (s < 1.0 - 1e-9) {
    const double braking = ds * ds / (2.0 * a_s);
    double acc = a_s;
    if (1.0 - s <= braking + 1e-12) acc = -ds * ds / (2.0 * (1.0 - s));
    else if (ds >= v_s) acc = 0.0;
    const double next = std::min(v_s, ds + acc * dt);
    s += 0.5 * (ds + std::max(0.0, next)) * dt;
    ds = std::max(0.0, next);
    t += dt;
    if (ds <= 0.0 && s < 1.0 - 1e-9 && acc < 0.0) break;
  }
  return t;
}

TEST(JointTrajectory, MatchesAForwardSimulationAndKeepsEveryLimit) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-3.0, 3.0), rate(0.5, 4.0);
  for (int trial = 0; trial < 40; ++trial) {
    JointRateLimits l;
    JointVector from{}, to{};
    for (int j = 0; j < 6; ++j) {
      l.velocity_rad_s[j] = rate(rng);
      l.acceleration_rad_s2[j] = 2.0 * rate(rng);
      from[j] = angle(rng);
      to[j] = angle(rng) * (trial % 3 == 0 ? 0.05 : 1.0);  // some segments too short to coast
    }
    double v_s = 1e300, a_s = 1e300;
    for (int j = 0; j < 6; ++j) {
      const double d = std::abs(to[j] - from[j]);
      v_s = std::min(v_s, l.velocity_rad_s[j] / d);
      a_s = std::min(a_s, l.acceleration_rad_s2[j] / d);
    }
    const double T = segment_time_s(from, to, l);
    EXPECT_NEAR(T, simulated_time_s(v_s, a_s, 1e-5), 2e-3 * T + 1e-4) << "trial " << trial;

    // Sampled finely: within the velocity and acceleration limits, starting and ending at rest
    // on the waypoints.
    const int n = 2000;
    JointVector prev_v{};
    for (int k = 0; k <= n; ++k) {
      const SegmentState s = segment_state(from, to, l, T * k / n);
      for (int j = 0; j < 6; ++j) {
        EXPECT_LE(std::abs(s.velocity_rad_s[j]), l.velocity_rad_s[j] * (1 + 1e-9));
        if (k > 0) {
          const double acc = (s.velocity_rad_s[j] - prev_v[j]) / (T / n);
          EXPECT_LE(std::abs(acc), l.acceleration_rad_s2[j] * (1 + 1e-6));
        }
      }
      prev_v = s.velocity_rad_s;
    }
    const SegmentState end = segment_state(from, to, l, T);
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(end.q_rad[j], to[j], 1e-9);
      EXPECT_NEAR(end.velocity_rad_s[j], 0.0, 1e-9);
      EXPECT_NEAR(segment_state(from, to, l, 0.0).q_rad[j], from[j], 1e-12);
    }
  }
}

TEST(JointTrajectory, WaypointTimesAreTheRunningSumOfTheSegments) {
  const JointRateLimits l = uniform(1.0, 1.0);
  std::vector<JointVector> path(3);
  path[1][0] = 4.0;  // 5 s
  path[2] = path[1];
  path[2][3] = 1.0;  // 2 s
  const std::vector<double> t = waypoint_times_s(path, l);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0], 0.0);
  EXPECT_NEAR(t[1], 5.0, 1e-12);
  EXPECT_NEAR(t[2], 7.0, 1e-12);
  EXPECT_TRUE(waypoint_times_s({}, l).empty());
}

}  // namespace
}  // namespace insitu
