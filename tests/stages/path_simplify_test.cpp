// Path simplification against cases whose answers are known: in free space a zig-zag becomes
// the straight segment between its ends; around a box of occupied (or unknown) configurations
// the result is shorter, keeps its ends, and every configuration along it, sampled ten times
// finer than the simplifier checks, is free (an independent check of the result; its box is
// one check step smaller, the depth by which a segment may clip a corner between two steps).

#include "stages/path_simplify.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

/// Free everywhere but a box of joints 1 and 2 (q0, q1 in [lo, hi]), whose status is `inside`.
class BoxOracle final : public ConfigOracle {
 public:
  BoxOracle(double lo, double hi, ConfigStatus inside) : lo_(lo), hi_(hi), inside_(inside) {}
  ConfigCheck check(const JointVector& q) const override {
    ConfigCheck c;
    if (q[0] >= lo_ && q[0] <= hi_ && q[1] >= lo_ && q[1] <= hi_) {
      c.status = inside_;
      c.witness = 0;
    }
    return c;
  }
  bool witness_changed(const ConfigCheck&) const override { return false; }

 private:
  double lo_, hi_;
  ConfigStatus inside_;
};

double length(const std::vector<JointVector>& p) {
  double total = 0;
  for (std::size_t i = 1; i < p.size(); ++i) {
    double sq = 0;
    for (int j = 0; j < 6; ++j) sq += (p[i][j] - p[i - 1][j]) * (p[i][j] - p[i - 1][j]);
    total += std::sqrt(sq);
  }
  return total;
}

bool densely_free(const std::vector<JointVector>& p, const ConfigOracle& oracle) {
  for (std::size_t i = 1; i < p.size(); ++i) {
    const int n = 1000;
    for (int k = 0; k <= n; ++k) {
      JointVector q;
      for (int j = 0; j < 6; ++j) q[j] = p[i - 1][j] + (p[i][j] - p[i - 1][j]) * k / n;
      if (i == 1 && k == 0) continue;  // the arm's own configuration
      if (oracle.check(q).status != ConfigStatus::kFree) return false;
    }
  }
  return true;
}

RobotConfig ur5e() {
  RobotConfig robot;
  robot_preset("ur5e", &robot);
  return robot;
}

JointVector q(double a, double b, double c = 0) { return {a, b, c, 0.2, -0.1, 0.3}; }

TEST(PathSimplify, AZigZagInFreeSpaceBecomesTheStraightSegment) {
  const BoxOracle oracle(10, 11, ConfigStatus::kCollision);  // nowhere near
  const std::vector<JointVector> zigzag = {q(0, 0), q(0.5, 0.4), q(0.2, 0.9), q(0.9, 1.1), q(1, 1)};
  const SimplifyResult r = simplify_path(zigzag, ur5e(), oracle, deg_to_rad(1.0), 1);
  ASSERT_TRUE(r.simplified);
  ASSERT_EQ(r.path_rad.size(), 2u);
  EXPECT_EQ(r.path_rad.front(), zigzag.front());
  EXPECT_EQ(r.path_rad.back(), zigzag.back());
  EXPECT_NEAR(r.length_after_rad, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(r.length_before_rad, length(zigzag), 1e-12);
}

class AroundABox : public ::testing::TestWithParam<ConfigStatus> {};

TEST_P(AroundABox, ShorterWithTheSameEndsAndFreeAllAlong) {
  // The box [0.3, 0.7]^2 sits on the straight line from (0, 0) to (1, 1); the roadmap's path
  // goes round it with detours.
  const BoxOracle oracle(0.3, 0.7, GetParam());
  const double step = deg_to_rad(1.0);
  const BoxOracle core(0.3 + step, 0.7 - step, GetParam());
  const std::vector<JointVector> around = {q(0, 0),    q(0.1, 0.5), q(0.0, 0.8), q(0.25, 0.95),
                                           q(0.5, 0.8), q(0.6, 1.2), q(0.9, 0.9), q(1, 1)};
  ASSERT_TRUE(densely_free(around, oracle));
  const SimplifyResult r = simplify_path(around, ur5e(), oracle, step, 1);
  ASSERT_TRUE(r.simplified);
  EXPECT_LT(r.length_after_rad, r.length_before_rad);
  EXPECT_GT(r.length_after_rad, std::sqrt(2.0));  // the box is in the way
  EXPECT_EQ(r.path_rad.front(), around.front());
  EXPECT_EQ(r.path_rad.back(), around.back());
  EXPECT_TRUE(densely_free(r.path_rad, core));

  // The same path, the same seed: the same result, bit for bit; another seed may differ but
  // is as valid.
  const SimplifyResult again = simplify_path(around, ur5e(), oracle, step, 1);
  EXPECT_EQ(again.path_rad, r.path_rad);
  const SimplifyResult other = simplify_path(around, ur5e(), oracle, step, 2);
  EXPECT_TRUE(densely_free(other.path_rad, core));
}

INSTANTIATE_TEST_SUITE_P(OccupiedOrUnknown, AroundABox,
                         ::testing::Values(ConfigStatus::kCollision, ConfigStatus::kUnknown));

TEST(PathSimplify, TwoWaypointsHaveNothingToShorten) {
  const BoxOracle oracle(10, 11, ConfigStatus::kCollision);
  const std::vector<JointVector> direct = {q(0, 0), q(1, 1)};
  const SimplifyResult r = simplify_path(direct, ur5e(), oracle, deg_to_rad(1.0), 1);
  EXPECT_FALSE(r.simplified);
  EXPECT_EQ(r.path_rad, direct);
}

}  // namespace
}  // namespace insitu
