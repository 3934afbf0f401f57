// AttemptsStage: which targets a modeling view counts an attempt for (an analytic scanner at the
// origin looking along +z), the visited viewpoints, and the active targets, against cases worked
// out by hand.

#include "stages/attempts.h"

#include <cmath>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "schemas/dataset.h"
#include "schemas/point_set.h"
#include "schemas/scan.h"
#include "stages/buffer_keys.h"
#include "stages/planning_buffers.h"

namespace insitu {
namespace {

using ::testing::ElementsAre;

struct Placed {
  Eigen::Vector3f position_W;
  Eigen::Vector3f normal_W;
  int scan_index = 0;
  std::uint8_t attempts = 0;
};

TargetSet make_targets(const std::vector<Placed>& placed) {
  TargetSet t(placed.size());
  for (std::size_t i = 0; i < placed.size(); ++i) {
    const auto c = static_cast<Eigen::Index>(i);
    t.mutable_position_W().col(c) = placed[i].position_W;
    t.mutable_normal_W().col(c) = placed[i].normal_W.normalized();
    t.mutable_scan_index()[i] = placed[i].scan_index;
    t.mutable_attempts()[i] = placed[i].attempts;
  }
  return t;
}

// A normal at `deg` degrees from the direction back to a scanner on the -z side.
Eigen::Vector3f tilted(double deg) {
  const double a = deg * kPi / 180.0;
  return Eigen::Vector3f(static_cast<float>(std::sin(a)), 0.0f, static_cast<float>(-std::cos(a)));
}

ScannerConfig scanner() {
  ScannerConfig s;
  s.fov_rad = deg_to_rad(45.0);
  s.min_range_m = 0.05;
  s.max_range_m = 3.0;
  s.breakdown_angle_rad = deg_to_rad(70.0);
  return s;
}

std::vector<Placed> cases() {
  return {
      {{0, 0, 1}, tilted(0), 0, 0},                      // 0: on the axis, facing: counted
      {{0, 0, 1}, tilted(0), 5, 0},                      // 1: made by scan 5 itself
      {{1, 0, 1}, tilted(0), 0, 0},                      // 2: 45 deg off the axis, half-fov 22.5
      {{0.3f, 0, 1}, tilted(0), 0, 0},                   // 3: 16.7 deg off the axis: counted
      {{0, 0, 4}, tilted(0), 0, 0},                      // 4: beyond max range
      {{0, 0, 0.01f}, tilted(0), 0, 0},                  // 5: nearer than min range
      {{0, 0, 1}, Eigen::Vector3f(0, 0, 1), 0, 0},       // 6: facing away
      {{0, 0, 1}, tilted(60), 0, 0},                     // 7: 60 deg incidence: counted
      {{0, 0, 1}, tilted(80), 0, 0},                     // 8: beyond the breakdown angle
      {{0, 0, 1}, tilted(0), 0, 255},                    // 9: counted, stays at 255
  };
}

TEST(CountAttempts, TheTargetsAViewCouldSee) {
  TargetSet targets = make_targets(cases());
  const std::size_t counted = count_attempts(scanner(), Pose::Identity(), 5, &targets);
  EXPECT_EQ(counted, 4u);
  EXPECT_THAT(targets.attempts(), ElementsAre(1, 0, 0, 1, 0, 0, 0, 1, 0, 255));

  // The same targets seen from a scanner turned and moved: the geometry moves with it.
  Pose X_WS = Pose::Identity();
  X_WS.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X_WS.translation() = Eigen::Vector3d(0.4, -1.0, 2.0);
  std::vector<Placed> moved = cases();
  for (Placed& p : moved) {
    p.position_W = (X_WS * p.position_W.cast<double>()).cast<float>();
    p.normal_W = (X_WS.linear() * p.normal_W.cast<double>()).cast<float>();
  }
  TargetSet moved_targets = make_targets(moved);
  EXPECT_EQ(count_attempts(scanner(), X_WS, 5, &moved_targets), 4u);
  EXPECT_EQ(moved_targets.attempts(), targets.attempts());
}

TEST(ActiveTargets, KeepsThoseWithFewerAttemptsInOrder) {
  std::vector<Placed> placed = cases();
  for (std::size_t i = 0; i < placed.size(); ++i) placed[i].attempts = static_cast<std::uint8_t>(i % 3);
  const TargetSet active = active_targets(make_targets(placed), 2);
  ASSERT_EQ(active.size(), 7u);  // attempts 0,1,2,0,1,2,0,1,2,0: the three 2s go
  EXPECT_THAT(active.attempts(), ElementsAre(0, 1, 0, 1, 0, 1, 0));
  EXPECT_EQ(active.position_W().col(2), placed[3].position_W);
}

// The box's faces, counted and placed by hand: a 0.3 x 0.1 x 0.02 m box at 0.1 m spacing has
// sides of 3, 2 (at least 2) and 2 (at least 2) points: 2 x (2*2 + 2*3 + 3*2) = 32 targets, each
// on its face, with the face's outward normal, inside the face's rectangle.
TEST(BoxFaceTargets, OnEveryFaceFacingOut) {
  Aabb box;
  box.min = {1.0, -0.05, 0.2};
  box.max = {1.3, 0.05, 0.22};
  const TargetSet t = box_face_targets(box, 0.1);
  ASSERT_EQ(t.size(), 32u);
  int per_normal[6] = {0, 0, 0, 0, 0, 0};
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Eigen::Vector3d p = t.position_W().col(static_cast<Eigen::Index>(i)).cast<double>();
    const Eigen::Vector3d n = t.normal_W().col(static_cast<Eigen::Index>(i)).cast<double>();
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (std::abs(n[a]) == 1.0) axis = a;
    ASSERT_GE(axis, 0) << "normal " << n.transpose();
    EXPECT_NEAR(n.norm(), 1.0, 1e-12);
    // On the face the normal points out of, strictly inside its rectangle.
    EXPECT_NEAR(p[axis], n[axis] > 0 ? box.max[axis] : box.min[axis], 1e-6);
    for (int a = 0; a < 3; ++a)
      if (a != axis) {
        EXPECT_GT(p[a], box.min[a]);
        EXPECT_LT(p[a], box.max[a]);
      }
    ++per_normal[2 * axis + (n[axis] > 0)];
    EXPECT_EQ(t.scan_index()[i], -1);
    EXPECT_EQ(t.attempts()[i], 0);
  }
  // +-x faces: 2 (y) x 2 (z); +-y: 2 (z) x 3 (x); +-z: 3 (x) x 2 (y).
  EXPECT_THAT(per_normal, ElementsAre(4, 4, 6, 6, 6, 6));
  // Sides are capped at 16 points.
  EXPECT_EQ(box_face_targets(box, 0.001).size(), 2u * (16 * 16 + 16 * 16 + 16 * 16));
}

class AttemptsStageTest : public ::testing::Test {
 protected:
  AttemptsStageTest() {
    Scan& scan = buffers_.emplace(buffer::kTaken);
    scan.index = 5;
    scan.X_WS = Pose::Identity();
    buffers_.emplace(buffer::kScanOrigin);
    buffers_.emplace(buffer::kTargets) = make_targets(cases());
    buffers_.emplace(buffer::kVisitedViews).flat_indices = {3, 9};
    buffers_.emplace(buffer::kActiveTargets);
    buffers_.emplace(buffer::kModel).resize(1);  // something of the object has been seen
  }
  BufferStore buffers_;
  AttemptsStage stage_{scanner(), AttemptsConfig{.max_attempts = 1, .view_space_size = 100}};
};

TEST_F(AttemptsStageTest, AModelingScanCountsAndIsVisited) {
  ScanOrigin& origin = buffers_.get(buffer::kScanOrigin);
  origin.kind = "modeling";
  origin.view_flat_index = 7;
  stage_.run(buffers_);
  EXPECT_THAT(buffers_.get(buffer::kTargets).attempts(),
              ElementsAre(1, 0, 0, 1, 0, 0, 0, 1, 0, 255));
  EXPECT_THAT(buffers_.get(buffer::kVisitedViews).flat_indices, ElementsAre(3, 7, 9));
  // max_attempts 1: the four counted ones are given up.
  EXPECT_EQ(buffers_.get(buffer::kActiveTargets).size(), 6u);

  // A viewpoint index outside the view space is not this space's: not marked.
  origin.view_flat_index = 100;
  stage_.run(buffers_);
  EXPECT_THAT(buffers_.get(buffer::kVisitedViews).flat_indices, ElementsAre(3, 7, 9));
}

TEST_F(AttemptsStageTest, OtherScansCountNothingButGatherTheActiveTargets) {
  for (const char* kind : {"initial", "exploration", ""}) {
    buffers_.get(buffer::kScanOrigin).kind = kind;
    stage_.run(buffers_);
    EXPECT_THAT(buffers_.get(buffer::kTargets).attempts(),
                ElementsAre(0, 0, 0, 0, 0, 0, 0, 0, 0, 255));
    EXPECT_THAT(buffers_.get(buffer::kVisitedViews).flat_indices, ElementsAre(3, 9));
    EXPECT_EQ(buffers_.get(buffer::kActiveTargets).size(), 9u);
  }
}

// Nothing of the object seen (an empty model): the active targets are the box's faces, even
// with target patches left over.
TEST_F(AttemptsStageTest, AnEmptyModelPlansForTheBoxFaces) {
  buffers_.get(buffer::kModel).resize(0);
  stage_.run(buffers_);
  const TargetSet& active = buffers_.get(buffer::kActiveTargets);
  EXPECT_EQ(active.size(), box_face_targets(Aabb{}, 0.05).size());
}

}  // namespace
}  // namespace insitu
