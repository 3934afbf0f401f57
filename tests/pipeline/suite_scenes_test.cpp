// The generated scene suite (datasets/suite/, scripts/make_suite.py) in the C++ loader: every
// scene loads, its object box is in the arm's reach, the arm at home is clear of the true scene,
// and the free region the planners assume around the home is truly free, as for the bundled
// scenes (bundled_scenes_test.cpp). No scan is run: this is the cheap check that the suite is
// usable input; how the planner does on it is measured by `insitu compare datasets/suite`.

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "kernels/free_region.h"
#include "pipeline/compare.h"
#include "pipeline/planning.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/scene.h"
#include "stages/view_planner.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> suite_scene_names() {
  std::vector<std::string> names;
  for (const fs::path& file : scene_files({fs::path(INSITU_DATASETS_DIR) / "suite"}))
    names.push_back(file.stem().string());
  return names;
}

TEST(SuiteScenes, AtLeastTwelve) { EXPECT_GE(suite_scene_names().size(), 12u); }

class SuiteScene : public ::testing::TestWithParam<std::string> {
 protected:
  Scene load() const {
    return load_scene(fs::path(INSITU_DATASETS_DIR) / "suite" / (GetParam() + ".json"));
  }
};

TEST_P(SuiteScene, LoadsInReachWithTheHomeFree) {
  const Scene scene = load();
  EXPECT_NO_THROW(require_object_in_reach(scene));
  const SimExecutor executor(scene, /*seed=*/1);  // throws for a home in collision
  EXPECT_GT(executor.safety().min_clearance_m, 0.0);
}

// The planners take the arm's body over a joint box around home for free space before the first
// scan (kernels/free_region.h). The whole grid of home_region_configs() takes seconds a mesh
// scene, so by default only the configurations at the centre and both ends of every joint's
// range are checked (3^6 of them); INSITU_SUITE_FULL_REGION=1 checks them all.
// scripts/make_suite.py samples the same box with a larger margin when it draws the scenes.
TEST_P(SuiteScene, AssumedInitialFreeRegionIsTrulyFree) {
  const Scene scene = load();
  const SimExecutor executor(scene, /*seed=*/1);
  const PlanningConfig config;
  const auto home = home_region_configs(scene.robot, scene.robot.home_rad,
                                        config.home_region_arm_rad, config.home_region_wrist_rad);
  ASSERT_GT(home.size(), 1000u);
  const char* full = std::getenv("INSITU_SUITE_FULL_REGION");
  const bool all = full != nullptr && std::string(full) == "1";
  const double half_rad[6] = {config.home_region_arm_rad,   config.home_region_arm_rad,
                              config.home_region_arm_rad,   config.home_region_wrist_rad,
                              config.home_region_wrist_rad, config.home_region_arm_rad};
  auto at_centre_or_end = [&](const JointVector& q) {
    for (int j = 0; j < 6; ++j) {
      const double t = (q[j] - scene.robot.home_rad[j]) / half_rad[j];
      if (std::abs(t - std::round(t)) > 1e-9) return false;
    }
    return true;
  };
  double nearest_m = std::numeric_limits<double>::infinity();
  std::size_t checked = 0;
  for (const JointVector& q : home) {
    if (!all && !at_centre_or_end(q)) continue;
    nearest_m = std::min(nearest_m, executor.clearance().min_distance_m(q));
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  EXPECT_GT(nearest_m, config.margin_m) << "the swept home region touches the true scene";
}

INSTANTIATE_TEST_SUITE_P(Suite, SuiteScene, ::testing::ValuesIn(suite_scene_names()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string name = "s" + info.param;  // a test name starts with a letter
                           std::replace(name.begin(), name.end(), '-', '_');
                           return name;
                         });

}  // namespace
}  // namespace insitu
