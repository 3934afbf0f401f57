#include "kernels/icp.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

constexpr double kRelativeTolerance = 1e-9;  // summation order only

struct Cloud {
  std::vector<float> xyz, normals;
  std::size_t size() const { return xyz.size() / 3; }
};

// Points on the unit-ish wavy surface z = 0.05 sin(5x) cos(3y), with its exact normals.
Cloud wavy(std::size_t n, std::mt19937_64& rng, float noise_m) {
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  std::normal_distribution<float> g(0.0f, noise_m);
  Cloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = u(rng), y = u(rng);
    const float z = 0.05f * std::sin(5 * x) * std::cos(3 * y);
    const Eigen::Vector3f nrm = Eigen::Vector3f(-0.25f * std::cos(5 * x) * std::cos(3 * y),
                                                0.15f * std::sin(5 * x) * std::sin(3 * y), 1.0f)
                                    .normalized();
    c.xyz.insert(c.xyz.end(), {x, y, z + g(rng)});
    c.normals.insert(c.normals.end(), {nrm.x(), nrm.y(), nrm.z()});
  }
  return c;
}

void expect_same(const PointToPlaneSystem& a, const PointToPlaneSystem& b) {
  EXPECT_EQ(a.inliers, b.inliers);
  const double scale = std::max(1.0, b.JtWJ.cwiseAbs().maxCoeff());
  EXPECT_LE((a.JtWJ - b.JtWJ).cwiseAbs().maxCoeff(), kRelativeTolerance * scale);
  EXPECT_LE((a.JtWr - b.JtWr).cwiseAbs().maxCoeff(), kRelativeTolerance * std::max(1.0, b.JtWr.cwiseAbs().maxCoeff()));
  EXPECT_NEAR(a.sum_w, b.sum_w, kRelativeTolerance * std::max(1.0, b.sum_w));
  EXPECT_NEAR(a.sum_r2_m2, b.sum_r2_m2, kRelativeTolerance * std::max(1e-6, b.sum_r2_m2));
  EXPECT_NEAR(a.sum_w_r2_m2, b.sum_w_r2_m2, kRelativeTolerance * std::max(1e-6, b.sum_w_r2_m2));
}

TEST(PointToPlaneSystem, MatchesTheBruteForceReference) {
  std::mt19937_64 rng(11);
  const Cloud target = wavy(5000, rng, 0.0f);
  const Cloud source = wavy(1500, rng, 0.001f);
  KdTree tree;
  tree.build(target.size(), target.xyz.data());
  const Pose X = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.01, -0.02, 0.005), Eigen::Vector3d(1, -2, 1.5));
  const Eigen::Vector3d center(0.05, 0.0, 0.0);
  for (bool with_normals : {false, true}) {
    for (double huber : {0.0, 0.002}) {
      CorrespondenceGate gate;
      gate.max_distance_m = 0.03f;
      gate.min_normal_cos = with_normals ? 0.9f : -2.0f;
      gate.huber_scale_m = huber;
      const float* ns = with_normals ? source.normals.data() : nullptr;
      PointToPlaneSystem fast, slow;
      std::vector<std::uint32_t> fast_matches(source.size()), slow_matches(source.size());
      point_to_plane_system(tree, target.xyz.data(), target.normals.data(), source.size(),
                            source.xyz.data(), ns, X, center, gate, &fast, fast_matches.data());
      point_to_plane_system_reference(target.size(), target.xyz.data(), target.normals.data(),
                                      source.size(), source.xyz.data(), ns, X, center, gate,
                                      &slow, slow_matches.data());
      ASSERT_GT(slow.inliers, 500u);
      EXPECT_EQ(fast_matches, slow_matches);
      expect_same(fast, slow);
      EXPECT_EQ(fast.JtWJ, fast.JtWJ.transpose());
    }
  }
}

TEST(PointToPlaneSystem, HintsChangeNothing) {
  std::mt19937_64 rng(12);
  const Cloud target = wavy(8000, rng, 0.0f);
  const Cloud source = wavy(3000, rng, 0.001f);
  KdTree tree;
  tree.build(target.size(), target.xyz.data());
  CorrespondenceGate gate;
  gate.max_distance_m = 0.05f;
  const Eigen::Vector3d center = Eigen::Vector3d::Zero();
  // Matches at one pose become the hints at a nearby one, as between ICP iterations.
  const Pose X0 = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.02, 0.0, 0.01), Eigen::Vector3d(0, 2, 0));
  const Pose X1 = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.015, 0.003, 0.008), Eigen::Vector3d(0.5, 1.5, -0.3));
  PointToPlaneSystem sys0, plain, hinted;
  std::vector<std::uint32_t> hints(source.size()), plain_matches(source.size());
  point_to_plane_system(tree, target.xyz.data(), target.normals.data(), source.size(),
                        source.xyz.data(), nullptr, X0, center, gate, &sys0, hints.data());
  point_to_plane_system(tree, target.xyz.data(), target.normals.data(), source.size(),
                        source.xyz.data(), nullptr, X1, center, gate, &plain, plain_matches.data());
  // In place, as the registration uses it.
  point_to_plane_system(tree, target.xyz.data(), target.normals.data(), source.size(),
                        source.xyz.data(), nullptr, X1, center, gate, &hinted, hints.data(),
                        hints.data());
  EXPECT_EQ(hints, plain_matches);
  EXPECT_EQ(hinted.inliers, plain.inliers);
  EXPECT_EQ(hinted.JtWJ, plain.JtWJ);  // same matches, same chunks: bit for bit
  EXPECT_EQ(hinted.JtWr, plain.JtWr);
}

TEST(PointToPlaneSystem, GaussNewtonStepRecoversASmallMotionOfAWellConstrainedShape) {
  // Target: three orthogonal planes (a box corner), exact normals; the source is the target
  // moved by a small known motion. One GN step on exact correspondences recovers it to first
  // order; a few steps to within micrometres.
  Cloud target;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<float> u(0.0f, 0.3f);
  for (int i = 0; i < 3000; ++i) {
    const int face = i % 3;
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    p[face] = 0.0f;
    Eigen::Vector3f nrm = Eigen::Vector3f::Zero();
    nrm[face] = 1.0f;
    target.xyz.insert(target.xyz.end(), {p.x(), p.y(), p.z()});
    target.normals.insert(target.normals.end(), {nrm.x(), nrm.y(), nrm.z()});
  }
  KdTree tree;
  tree.build(target.size(), target.xyz.data());
  const Pose X_true = pose_from_xyz_rpy_deg(Eigen::Vector3d(0.003, -0.002, 0.004), Eigen::Vector3d(0.4, -0.3, 0.5));
  // Source = X_true^-1 applied to the target: X_true maps it back.
  std::vector<float> source(target.xyz.size());
  const Pose inv = X_true.inverse();
  for (std::size_t i = 0; i < target.size(); ++i) {
    const Eigen::Vector3d p = inv * Eigen::Vector3d(target.xyz[3 * i], target.xyz[3 * i + 1], target.xyz[3 * i + 2]);
    for (int a = 0; a < 3; ++a) source[3 * i + a] = static_cast<float>(p[a]);
  }
  Pose X = Pose::Identity();
  const Eigen::Vector3d center(0.1, 0.1, 0.1);
  CorrespondenceGate gate;
  gate.max_distance_m = 0.02f;
  for (int it = 0; it < 15; ++it) {
    PointToPlaneSystem sys;
    point_to_plane_system(tree, target.xyz.data(), target.normals.data(), target.size(),
                          source.data(), nullptr, X, X * center, gate, &sys, nullptr);
    const Eigen::Matrix<double, 6, 1> delta = sys.JtWJ.ldlt().solve(-sys.JtWr);
    X = pose_from_update(delta, X * center) * X;
  }
  const Eigen::Vector3d c(0.1, 0.1, 0.1);
  EXPECT_LT((X * c - X_true * c).norm(), 2e-5);
  EXPECT_LT(Eigen::AngleAxisd(X.linear().transpose() * X_true.linear()).angle(), deg_to_rad(0.005));
}

TEST(PoseFromUpdate, RotatesAboutTheCentre) {
  Eigen::Matrix<double, 6, 1> delta;
  delta << 0, 0, kPi / 2, 0.1, 0, 0;
  const Eigen::Vector3d c(1, 0, 0);
  const Pose X = pose_from_update(delta, c);
  EXPECT_TRUE((X * c).isApprox(c + Eigen::Vector3d(0.1, 0, 0)));
  EXPECT_TRUE((X * Eigen::Vector3d(2, 0, 0)).isApprox(Eigen::Vector3d(1.1, 1, 0)));
}

}  // namespace
}  // namespace insitu
