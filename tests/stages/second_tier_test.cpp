// SecondTierStage and NextViewStage: when the second tier of the 15% rule applies and with which
// share, and how the iteration's branches join, against cases worked out by hand with a planner
// that records what it is asked.

#include "stages/second_tier.h"

#include <optional>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "schemas/dataset.h"
#include "stages/buffer_keys.h"
#include "stages/next_view.h"

namespace insitu {
namespace {

using ::testing::ElementsAre;

class RecordingPlanner final : public ViewPlanner {
 public:
  explicit RecordingPlanner(bool has_share) : has_share_(has_share) {
    ScannerConfig scanner;
    space_ = ViewSpace::for_object(Aabb{Eigen::Vector3d(0.4, -0.1, 0), Eigen::Vector3d(0.6, 0.1, 0.2)},
                                   scanner);
  }
  void rank(const TargetSet&, const VoxelGrid&, std::span<const std::size_t>,
            ViewCandidates* out) override {
    out->views.clear();
  }
  const ViewSpace& space() const override { return space_; }
  bool reselect(double min_fraction, std::size_t max_count, ViewCandidates* out) override {
    asked.push_back(min_fraction);
    asked_count = max_count;
    if (!has_share_) return false;
    out->views.assign(3, Viewpoint{});
    return true;
  }
  std::vector<double> asked;
  std::size_t asked_count = 0;

 private:
  bool has_share_;
  ViewSpace space_;
};

struct Rig {
  explicit Rig(bool has_share = true, SecondTierConfig config = {}) {
    auto owned = std::make_unique<RecordingPlanner>(has_share);
    planner = owned.get();
    nbv.emplace(std::move(owned), buffer::kActiveTargets);
    stage.emplace(*nbv, config);
    buffers.emplace(buffer::kPlan);
    buffers.emplace(buffer::kExploration).detail = "no exploration view gains enough";
    buffers.emplace(buffer::kTargets, 1000);
    buffers.emplace(buffer::kActiveTargets, 500);
    buffers.emplace(buffer::kViews);
    buffers.emplace(buffer::kSecondTier);
  }
  const SecondTier& run() {
    stage->run(buffers);
    return buffers.get(buffer::kSecondTier);
  }
  RecordingPlanner* planner = nullptr;
  std::optional<ViewPlannerStage> nbv;
  std::optional<SecondTierStage> stage;
  BufferStore buffers;
};

TEST(SecondTier, RunsOnlyWhenTheFirstTierFoundNothing) {
  Rig rig;
  rig.buffers.get(buffer::kPlan).kind = PlanKind::kModeling;
  EXPECT_FALSE(rig.run().active);
  rig.buffers.get(buffer::kPlan).kind = PlanKind::kNone;
  rig.buffers.get(buffer::kExploration).kind = PlanKind::kExploration;
  EXPECT_FALSE(rig.run().active);
  EXPECT_TRUE(rig.planner->asked.empty());

  rig.buffers.get(buffer::kExploration).kind = PlanKind::kNone;
  const SecondTier& tier = rig.run();
  EXPECT_TRUE(tier.active);
  // 3% of all 1000 targets is 30, which is 6% of the 500 active ones: below 15%.
  ASSERT_THAT(rig.planner->asked, ElementsAre(::testing::DoubleNear(0.06, 1e-12)));
  EXPECT_EQ(rig.planner->asked_count, SecondTierConfig{}.max_candidates);
  EXPECT_EQ(tier.first_detail, "no exploration view gains enough");
  EXPECT_EQ(tier.all_targets, 1000u);
  EXPECT_EQ(rig.buffers.get(buffer::kViews).views.size(), 3u);  // reselected in place
}

TEST(SecondTier, NotWhenItsBarIsNoLowerThanTheFirstTiersOrOff) {
  Rig rig;
  rig.buffers.get(buffer::kActiveTargets).resize(150);  // 30 of 150: 20%, above 15%
  EXPECT_FALSE(rig.run().active);
  rig.buffers.get(buffer::kActiveTargets).resize(0);  // nothing active: share 1
  EXPECT_FALSE(rig.run().active);
  EXPECT_TRUE(rig.planner->asked.empty());
  EXPECT_DOUBLE_EQ(rig.stage->share_of_active(1000, 0), 1.0);
  EXPECT_DOUBLE_EQ(rig.stage->share_of_active(1000, 250), 0.12);

  Rig off(true, SecondTierConfig{.min_fraction = 0.0});
  EXPECT_FALSE(off.run().active);
  EXPECT_TRUE(off.planner->asked.empty());

  Rig no_share(false);  // a planner without a share (the volumetric ones)
  EXPECT_FALSE(no_share.run().active);
  EXPECT_EQ(no_share.planner->asked.size(), 1u);
}

struct JoinRig {
  JoinRig() {
    buffers.emplace(buffer::kIteration).initial = false;
    buffers.emplace(buffer::kPlan);
    buffers.emplace(buffer::kExploration);
    buffers.emplace(buffer::kSecondTier);
    buffers.emplace(buffer::kPath);
    buffers.emplace(buffer::kScanOrigin);
    buffers.emplace(buffer::kNextView);
  }
  NextViewStage stage;
  BufferStore buffers;
};

TEST(NextView, TheInitialScanStaysWhereTheArmIs) {
  JoinRig rig;
  rig.buffers.get(buffer::kIteration).initial = true;
  rig.buffers.get(buffer::kPlan).kind = PlanKind::kModeling;  // stale: not this iteration's
  rig.buffers.get(buffer::kPath).waypoints_rad.resize(3);
  rig.stage.run(rig.buffers);
  EXPECT_TRUE(rig.buffers.get(buffer::kNextView).initial);
  EXPECT_TRUE(rig.buffers.get(buffer::kPath).waypoints_rad.empty());
  EXPECT_FALSE(rig.buffers.get(buffer::kPath).stop);
  EXPECT_EQ(rig.buffers.get(buffer::kScanOrigin).kind, "initial");
  EXPECT_FALSE(rig.buffers.get(buffer::kScanOrigin).view_flat_index);
}

TEST(NextView, ModelingBeforeExplorationBeforeNothing) {
  JoinRig rig;
  Plan& modeling = rig.buffers.get(buffer::kPlan);
  Plan& exploration = rig.buffers.get(buffer::kExploration);
  modeling.kind = PlanKind::kModeling;
  modeling.path_rad.resize(4);
  modeling.flat_index = 1234;
  exploration.kind = PlanKind::kExploration;
  rig.stage.run(rig.buffers);
  EXPECT_EQ(rig.buffers.get(buffer::kNextView).plan.kind, PlanKind::kModeling);
  EXPECT_EQ(rig.buffers.get(buffer::kPath).waypoints_rad.size(), 4u);
  EXPECT_EQ(rig.buffers.get(buffer::kScanOrigin).kind, "modeling");
  EXPECT_EQ(rig.buffers.get(buffer::kScanOrigin).view_flat_index, 1234u);

  modeling.kind = PlanKind::kNone;
  exploration.path_rad.resize(2);
  rig.stage.run(rig.buffers);
  EXPECT_EQ(rig.buffers.get(buffer::kNextView).plan.kind, PlanKind::kExploration);
  EXPECT_EQ(rig.buffers.get(buffer::kPath).waypoints_rad.size(), 2u);
  EXPECT_EQ(rig.buffers.get(buffer::kScanOrigin).kind, "exploration");
  EXPECT_FALSE(rig.buffers.get(buffer::kScanOrigin).view_flat_index);

  exploration.kind = PlanKind::kNone;
  exploration.path_rad.clear();
  exploration.detail = "no reachable exploration view";
  rig.stage.run(rig.buffers);
  EXPECT_EQ(rig.buffers.get(buffer::kNextView).plan.kind, PlanKind::kNone);
  EXPECT_TRUE(rig.buffers.get(buffer::kPath).stop);
  EXPECT_EQ(rig.buffers.get(buffer::kNextView).plan.detail, "no reachable exploration view");
}

TEST(NextView, SaysWhyNeitherTierFoundAView) {
  JoinRig rig;
  rig.buffers.get(buffer::kPlan).detail = "no second-tier view is reachable";
  SecondTier& tier = rig.buffers.get(buffer::kSecondTier);
  tier.active = true;
  tier.first_detail = "no reachable exploration view";
  tier.all_targets = 1000;
  tier.min_fraction = 0.03;
  rig.stage.run(rig.buffers);
  const NextView& next = rig.buffers.get(buffer::kNextView);
  EXPECT_TRUE(next.second_tier);
  EXPECT_EQ(next.plan.detail,
            "no reachable exploration view; nor with the viewpoints that see more than 3.0% of "
            "all the 1000 targets: no second-tier view is reachable");
}

}  // namespace
}  // namespace insitu
