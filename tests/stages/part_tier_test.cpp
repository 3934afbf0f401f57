// PartTierStage's contract, with stand-in stages in place of the NBV, view configurations,
// roadmap goals and path search (each tested on its own): when it runs, which targets each
// part's stages see, in which order, what it plans, and what it leaves behind.

#include "stages/part_tier.h"

#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/link_groups.h"
#include "schemas/target_set.h"
#include "stages/planning_buffers.h"
#include "stages/second_tier.h"

namespace insitu {
namespace {

// A stage that calls `body` when run.
class Fake final : public Stage {
 public:
  Fake(std::string name, std::function<void(BufferStore&)> body)
      : name_(std::move(name)), body_(std::move(body)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override { return {"map"}; }
  std::vector<std::string> writes() const override { return {}; }
  void run(BufferStore& buffers) override { body_(buffers); }

 private:
  std::string name_;
  std::function<void(BufferStore&)> body_;
};

// Rows of `n` targets 1 cm apart along +y from `start`, facing `normal`.
void add_row(TargetSet* t, const Eigen::Vector3d& start, const Eigen::Vector3d& normal, int n) {
  for (int i = 0; i < n; ++i) {
    const std::size_t k = t->size();
    t->resize(k + 1);
    t->mutable_position_W().col(static_cast<Eigen::Index>(k)) =
        (start + Eigen::Vector3d(0, 0.01 * i, 0)).cast<float>();
    t->mutable_normal_W().col(static_cast<Eigen::Index>(k)) = normal.cast<float>();
  }
}

struct Rig {
  BufferStore buffers;
  std::vector<std::size_t> nbv_saw;  // the active target count at each NBV run
  std::size_t reachable_size = 0;    // the path search plans for a part of this size
  Fake nbv{"nbv",
           [this](BufferStore& b) { nbv_saw.push_back(b.get(buffer::kActiveTargets).size()); }};
  Fake configs{"view_configs", [](BufferStore&) {}};
  Fake goals{"roadmap_goals", [](BufferStore&) {}};
  Fake search{"path_search", [this](BufferStore& b) {
                Plan& plan = b.get(buffer::kPlan);
                plan = Plan{};
                if (b.get(buffer::kActiveTargets).size() == reachable_size) {
                  plan.kind = PlanKind::kModeling;
                  plan.detail = "modeling viewpoint 1";
                } else {
                  plan.detail = "nothing for this part";
                }
              }};

  Rig() {
    TargetSet& t = buffers.emplace(buffer::kActiveTargets);
    add_row(&t, {0.5, 0.0, 0.1}, {1, 0, 0}, 30);   // a +x side: 30
    add_row(&t, {0.5, 0.0, 0.1}, {0, 0, -1}, 20);  // the same place facing down: 20
    add_row(&t, {0.9, 0.0, 0.3}, {0, 1, 0}, 12);   // +y, elsewhere: 12
    add_row(&t, {0.2, 0.0, 0.6}, {0, 1, 0}, 4);    // too small: 4
    buffers.emplace(buffer::kPlan).detail = "no modeling view configuration ...";
    buffers.emplace(buffer::kExploration);
    buffers.emplace(buffer::kPartTier);
  }
  PartTierStage stage(PartTierConfig config = {.enabled = true}) {
    return PartTierStage(nbv, configs, goals, search, config);
  }
};

TEST(PartTier, TriesThePartsLargestFirstAndPlansTheFirstReachable) {
  Rig rig;
  rig.reachable_size = 12;
  PartTierStage stage = rig.stage();
  EXPECT_EQ(stage.name(), "part_tier");
  stage.run(rig.buffers);
  EXPECT_EQ(rig.nbv_saw, (std::vector<std::size_t>{30, 20, 12}));
  const PartTier& tier = rig.buffers.get(buffer::kPartTier);
  EXPECT_TRUE(tier.active);
  EXPECT_EQ(tier.part_targets, 12u);
  EXPECT_EQ(tier.parts_tried, 3u);
  EXPECT_EQ(tier.first_detail, "no modeling view configuration ...");
  EXPECT_EQ(rig.buffers.get(buffer::kPlan).kind, PlanKind::kModeling);
  // The targets planned for are all of them again.
  EXPECT_EQ(rig.buffers.get(buffer::kActiveTargets).size(), 66u);
}

TEST(PartTier, NothingReachableLeavesThePlanAsItWas) {
  Rig rig;
  rig.reachable_size = 4;  // only the part below min_targets would be reachable
  PartTierStage stage = rig.stage();
  stage.run(rig.buffers);
  EXPECT_EQ(rig.nbv_saw, (std::vector<std::size_t>{30, 20, 12}));
  EXPECT_FALSE(rig.buffers.get(buffer::kPartTier).active);
  EXPECT_EQ(rig.buffers.get(buffer::kPlan).kind, PlanKind::kNone);
  EXPECT_EQ(rig.buffers.get(buffer::kPlan).detail, "no modeling view configuration ...");
  EXPECT_EQ(rig.buffers.get(buffer::kActiveTargets).size(), 66u);
}

TEST(PartTier, RunsOnlyWhenNothingIsPlannedAndWhenEnabled) {
  {
    Rig rig;
    rig.reachable_size = 30;
    rig.buffers.get(buffer::kExploration).kind = PlanKind::kExploration;
    PartTierStage stage = rig.stage();
    stage.run(rig.buffers);
    EXPECT_TRUE(rig.nbv_saw.empty());
    EXPECT_FALSE(rig.buffers.get(buffer::kPartTier).active);
  }
  {
    Rig rig;
    rig.reachable_size = 30;
    PartTierStage stage = rig.stage(PartTierConfig{});
    stage.run(rig.buffers);
    EXPECT_TRUE(rig.nbv_saw.empty());
  }
  {
    Rig rig;
    rig.reachable_size = 12;
    PartTierStage stage = rig.stage(PartTierConfig{.enabled = true, .max_parts = 2});
    stage.run(rig.buffers);
    EXPECT_EQ(rig.nbv_saw, (std::vector<std::size_t>{30, 20}));
    EXPECT_FALSE(rig.buffers.get(buffer::kPartTier).active);
  }
}

}  // namespace
}  // namespace insitu
