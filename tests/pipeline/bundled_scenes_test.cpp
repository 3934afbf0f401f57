// The bundled scenes do what datasets/README.md says: they load, the arm starts collision-free,
// the home scan sees the object, the object box holds the object, and the arm can reach some but
// not all of the viewpoints around the object.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "kernels/ur_kinematics.h"
#include "kernels/view_configs.h"
#include "schemas/view_tensor.h"
#include "kernels/arm_geometry.h"
#include "pipeline/planning.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

class BundledScene : public ::testing::TestWithParam<std::string> {
 protected:
  Scene load() const {
    return load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/" + GetParam() + ".json");
  }
};

TEST_P(BundledScene, HomeIsFreeAndTheHomeScanSeesTheObject) {
  const Scene scene = load();
  SimExecutor executor(scene, /*seed=*/1);
  EXPECT_GT(executor.safety().min_clearance_m, 0.0);
  const Scan scan = executor.scan(0);

  // Which pixels land on the object, by casting the true rays ourselves.
  const Pose X_WS = executor.scanner_pose(executor.true_configuration());
  int on_object = 0;
  for (int row = 0; row < scan.image.height; row += 2) {
    for (int col = 0; col < scan.image.width; col += 2) {
      Hit hit;
      if (executor.world().cast(X_WS.translation(), X_WS.linear() * pixel_ray_S(scene.scanner, row, col),
                                scene.scanner.max_range_m, &hit) &&
          hit.set == ShapeSet::kObject)
        ++on_object;
    }
  }
  const int sampled = (scan.image.width / 2) * (scan.image.height / 2);
  EXPECT_GT(on_object, sampled / 50) << "the home view hardly sees the object";
  EXPECT_LT(on_object, sampled) << "the home view sees nothing but the object";
}

// The planners assume, as the paper does, a small free region around the home configuration
// (pipeline/planning.h): in the bundled scenes it must be truly free, with the safety margin.
TEST_P(BundledScene, AssumedInitialFreeRegionIsTrulyFree) {
  const Scene scene = load();
  SimExecutor executor(scene, /*seed=*/1);
  const PlanningConfig config;
  const auto home = home_region_configs(scene.robot, scene.robot.home_rad, config.home_region_arm_rad,
                                        config.home_region_wrist_rad);
  ASSERT_GT(home.size(), 1000u);
  double nearest_m = std::numeric_limits<double>::infinity();
  for (const JointVector& q : home) nearest_m = std::min(nearest_m, executor.clearance().min_distance_m(q));
  EXPECT_GT(nearest_m, config.margin_m) << "the swept home region touches the true scene";

  // The base region: points along each capsule's axis, at least radius + margin from every
  // true surface (the shoulder column, which rests on the floor, is not in it).
  const auto bodies = base_region_bodies(scene.robot, scene.scanner.X_FS, config.base_region_upper_arm_m);
  ASSERT_FALSE(bodies.empty());
  double worst_m = std::numeric_limits<double>::infinity();
  for (const auto& body : bodies) {
    for (int c = kCapsuleShoulderHousing; c < kNumArmCapsules; ++c) {
      const Capsule& capsule = body[c];
      if (capsule.radius_m + config.margin_m < 0) continue;
      for (int i = 0; i <= 20; ++i) {
        const Eigen::Vector3d p = capsule.a_W + (capsule.b_W - capsule.a_W) * (i / 20.0);
        for (ShapeSet set : {ShapeSet::kObject, ShapeSet::kObstacle})
          worst_m = std::min(worst_m, executor.world().distance_to_surface_m(p, set, 10.0) -
                                          capsule.radius_m);
      }
    }
  }
  EXPECT_GT(worst_m, config.margin_m) << "the base region touches the true scene";
}

TEST_P(BundledScene, ObjectBoxHoldsTheObject) {
  const Scene scene = load();
  SimExecutor executor(scene, 1);
  const Aabb object = executor.world().bounds(ShapeSet::kObject);
  // The box may leave out the object's bottom few millimetres where it rests on its support.
  const double kSupportMarginM = 0.006;
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(scene.object_bbox.min[a], object.min[a] + (a == 2 ? kSupportMarginM : 0.0)) << a;
    EXPECT_GE(scene.object_bbox.max[a], object.max[a]) << a;
  }
  EXPECT_TRUE(scene.workspace.box.contains(scene.object_bbox));
}

// Viewpoints on a sphere around the object box, looking at its centre: the scanner poses of the
// paper's viewpoint space (any roll). Some must have an IK solution, and some must not.
TEST_P(BundledScene, SomeButNotAllViewpointsAreReachable) {
  const Scene scene = load();
  const Eigen::Vector3d centre = scene.object_bbox.center();
  const double radius_m = 0.5 * scene.object_bbox.size().norm() + 0.25;
  int reachable = 0, total = 0;
  for (int i = 0; i < 16; ++i) {
    for (int j = 1; j < 8; ++j) {
      const double azimuth = 2 * kPi * i / 16, polar = kPi * j / 8;
      const Eigen::Vector3d dir(std::sin(polar) * std::cos(azimuth), std::sin(polar) * std::sin(azimuth),
                                std::cos(polar));
      const Eigen::Vector3d p_W = centre + radius_m * dir;
      const Eigen::Vector3d z_S = -dir;
      bool any = false;
      for (int roll = 0; roll < 8 && !any; ++roll) {
        Eigen::Vector3d x_S = z_S.unitOrthogonal();
        x_S = Eigen::AngleAxisd(2 * kPi * roll / 8, z_S) * x_S;
        Pose X_WS = Pose::Identity();
        X_WS.linear().col(0) = x_S;
        X_WS.linear().col(1) = z_S.cross(x_S);
        X_WS.linear().col(2) = z_S;
        X_WS.translation() = p_W;
        const Pose X_BF = scene.robot.X_WB.inverse() * X_WS * scene.scanner.X_FS.inverse();
        any = static_cast<bool>(inverse_kinematics(scene.robot, X_BF));
      }
      reachable += any;
      ++total;
    }
  }
  EXPECT_GT(reachable, total / 10) << reachable << " of " << total;
  EXPECT_LT(reachable, total) << reachable << " of " << total;
}


// The paper's chair is scanned from under its seat (Torabi & Gupta 2012, section 6.2): the
// default viewpoint space must hold viewpoints there, and some of them must have a view
// configuration that is free of the true scene with the planners' safety margin.
TEST(BundledChair, SomeViewpointUnderTheSeatHasAFreeConfiguration) {
  const Scene scene = load_scene(std::string(INSITU_DATASETS_DIR) + "/scenes/chair.json");
  SimExecutor executor(scene, /*seed=*/1);
  const PlanningConfig config;
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  // Under the seat: inside the front and back legs and the side rails, below the seat board.
  const Eigen::Vector3d lo(0.61, -0.19, 0.03), hi(0.99, 0.19, 0.40);
  int positions = 0, free_viewpoints = 0;
  std::vector<JointVector> configs(64);
  for (int s = 0; s < space.sphere_count(); ++s)
    for (int ip = 0; ip < kViewBins; ++ip)
      for (int jp = 0; jp < kViewBins; ++jp) {
        const Eigen::Vector3d p = space.position_W(s, ip, jp);
        if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
        ++positions;
        for (int io = 0; io < kViewBins; io += 2)
          for (int jo = 0; jo < kViewBins; jo += 2) {
            const Eigen::Vector3d axis = ViewSpace::axis_W(io, jo);
            if (axis.z() < 0.2) continue;  // looking up, at the seat's underside
            const std::size_t n = view_configurations(scene.robot, scene.scanner.X_FS, p, axis, 8,
                                                      configs.size(), configs.data(), nullptr);
            bool any = false;
            for (std::size_t k = 0; k < std::min(n, configs.size()) && !any; ++k) {
              const double d = executor.clearance().min_distance_m(configs[k]);
              any = d > config.margin_m;
            }
            free_viewpoints += any;
            if (any) break;
          }
      }
  EXPECT_GT(positions, 0);
  EXPECT_GT(free_viewpoints, 0);
}

// `scan` refuses an object box the arm cannot look at (view_positions_in_reach() == 0, exit 2).
// The bundled boxes are in reach from many view positions; the same box moved 3 m further out
// along x is in reach from none, as the arm's length bounds: the scanner's origin lies within
// sum(|a|) + sum(|d|) of the base frame's origin plus the mount's offset, and every view
// position of the moved box is farther than that.
TEST_P(BundledScene, ObjectBoxIsInTheArmsReach) {
  Scene scene = load();
  EXPECT_GT(view_positions_in_reach(scene, 4096), 100u);

  double reach = scene.scanner.X_FS.translation().norm();
  for (const DhRow& row : scene.robot.dh) reach += std::abs(row.a_m) + std::abs(row.d_m);
  scene.object_bbox.min.x() += 3.0;
  scene.object_bbox.max.x() += 3.0;
  const ViewSpace space = ViewSpace::for_object(scene.object_bbox, scene.scanner);
  const Eigen::Vector3d base = scene.robot.X_WB.translation();
  for (std::size_t p = 0; p < space.position_count(); ++p)
    ASSERT_GT((space.positions_W().col(static_cast<Eigen::Index>(p)) - base).norm(), reach) << p;
  EXPECT_EQ(view_positions_in_reach(scene, 4096), 0u);
}

INSTANTIATE_TEST_SUITE_P(Scenes, BundledScene, ::testing::Values("chair", "table", "mug"));

}  // namespace
}  // namespace insitu
