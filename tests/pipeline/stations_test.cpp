// Base stations (pipeline/stations.h): how a station is chosen from what its views would see,
// which configurations a new station's first scans come from, and the count of model points a
// view sees, against a brute force over the same points.

#include "pipeline/stations.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "kernels/ur_kinematics.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

StationJudgement judged(int station, std::uint32_t free_votes, std::uint32_t open_votes,
                        bool home_clear = true) {
  StationJudgement j;
  j.station = station;
  j.views.targets = 1000;
  j.views.best_free_votes = free_votes;
  j.views.best_open_votes = open_votes;
  j.views.home_clear = home_clear;
  return j;
}

TEST(Stations, AFreeViewWinsOverOneInUnknownSpace) {
  // Station 2's view in unknown space sees more, but station 1's free view clears the bar.
  const StationChoice c = choose_station({judged(1, 40, 60), judged(2, 10, 900)}, 30);
  EXPECT_EQ(c.station, 1);
  EXPECT_NE(c.detail.find("a free view there sees 40"), std::string::npos) << c.detail;
  EXPECT_EQ(c.judged.size(), 2u);
}

TEST(Stations, WithoutAFreeViewTheMostInUnknownSpaceWins) {
  const StationChoice c = choose_station({judged(1, 10, 60), judged(2, 20, 900)}, 30);
  EXPECT_EQ(c.station, 2);
  EXPECT_NE(c.detail.find("the arm explores there first"), std::string::npos) << c.detail;
}

TEST(Stations, NoStationBelowTheBarOrWithItsHomeInTheMap) {
  StationChoice c = choose_station({judged(1, 10, 20)}, 30);
  EXPECT_EQ(c.station, 0);
  EXPECT_NE(c.detail.find("at least 30 wanted"), std::string::npos) << c.detail;
  c = choose_station({judged(1, 500, 500, /*home_clear=*/false), judged(2, 31, 31)}, 30);
  EXPECT_EQ(c.station, 2);
  c = choose_station({judged(1, 500, 500, /*home_clear=*/false)}, 30);
  EXPECT_EQ(c.station, 0);
  EXPECT_NE(c.detail.find("home body meets the map"), std::string::npos) << c.detail;
  EXPECT_EQ(choose_station({}, 1).station, 0);
}

TEST(Stations, TiesGoToTheLowerStation) {
  EXPECT_EQ(choose_station({judged(1, 50, 50), judged(2, 50, 50)}, 30).station, 1);
}

/// Brute force: every point, its direction from the eye, against the cone, range and facing.
std::size_t brute_in_view(const PointSet& model, const ScannerConfig& s, const Pose& X_WS) {
  std::size_t seen = 0;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const Eigen::Vector3d p_S = X_WS.inverse() * model.xyz().col(k).cast<double>();
    const Eigen::Vector3d n_S = X_WS.linear().transpose() * model.normals().col(k).cast<double>();
    const double r = p_S.norm();
    const double off_axis = std::acos(std::clamp(p_S.z() / r, -1.0, 1.0));
    const double incidence = std::acos(std::clamp(-n_S.dot(p_S) / r, -1.0, 1.0));
    if (r >= s.min_range_m && r <= s.max_range_m && off_axis <= 0.5 * s.fov_rad &&
        incidence <= s.breakdown_angle_rad)
      ++seen;
  }
  return seen;
}

TEST(Stations, ModelPointsInViewAgreeWithABruteForce) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  PointSet model(3000, /*with_normals=*/true);
  for (std::size_t i = 0; i < model.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    model.mutable_xyz().col(k) = Eigen::Vector3f(u(rng), u(rng), 0.5f * u(rng));
    model.mutable_normals().col(k) = Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized();
  }
  ScannerConfig scanner;
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(1.5, -0.5, 0.3)}) {
    Pose X_WS = Pose::Identity();
    const Eigen::Vector3d z = (-eye).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitY()).normalized();
    X_WS.linear().col(0) = x;
    X_WS.linear().col(1) = z.cross(x);
    X_WS.linear().col(2) = z;
    X_WS.translation() = eye;
    const std::size_t expected = brute_in_view(model, scanner, X_WS);
    EXPECT_GT(expected, 50u);
    EXPECT_EQ(model_points_in_view(model, scanner, X_WS, model.size()), expected);
  }
}

TEST(Stations, FirstScansTurnTheWristTowardTheModel) {
  RobotConfig robot;
  ASSERT_TRUE(robot_preset("ur5e", &robot));
  ScannerConfig scanner;
  // A model patch where the arm at home looks, facing the scanner.
  const Pose X_WS = robot.X_WB * forward_kinematics(robot, robot.home_rad) * scanner.X_FS;
  const Eigen::Vector3d centre = X_WS * Eigen::Vector3d(0, 0, 0.4);
  PointSet model(400, /*with_normals=*/true);
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) {
      const auto k = static_cast<Eigen::Index>(20 * i + j);
      const Eigen::Vector3d p =
          centre + X_WS.linear() * Eigen::Vector3d(0.01 * (i - 10), 0.01 * (j - 10), 0);
      model.mutable_xyz().col(k) = p.cast<float>();
      model.mutable_normals().col(k) = (-X_WS.linear().col(2)).cast<float>();
    }
  const std::vector<JointVector> q =
      station_scan_configs(robot, scanner, model, robot.home_rad, deg_to_rad(90.0), 3);
  ASSERT_FALSE(q.empty());
  EXPECT_LE(q.size(), 3u);
  EXPECT_EQ(q.front(), robot.home_rad);  // the view that sees the patch whole comes first
  std::vector<Eigen::Vector3d> axes;
  for (const JointVector& c : q) {
    for (int j : {0, 1, 2, 5}) EXPECT_EQ(c[j], robot.home_rad[j]);  // the wrist alone turns
    for (int j : {3, 4}) {
      const double turns = (c[j] - robot.home_rad[j]) / deg_to_rad(30.0);
      EXPECT_NEAR(turns, std::round(turns), 1e-9);
      EXPECT_LE(std::abs(turns), 3.0 + 1e-9);
    }
    axes.push_back((robot.X_WB * forward_kinematics(robot, c) * scanner.X_FS).linear().col(2));
  }
  for (std::size_t a = 0; a < axes.size(); ++a)
    for (std::size_t b = a + 1; b < axes.size(); ++b)
      EXPECT_LT(axes[a].dot(axes[b]), std::cos(deg_to_rad(20.0)) + 1e-12);
}

}  // namespace
}  // namespace insitu
