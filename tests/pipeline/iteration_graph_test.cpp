// The live loop's iteration (pipeline/scan_loop.h) is one graph: the planners, the executor's
// stages and perception in one program, with the independent stages that the design runs side
// by side really independent (no path between them in the graph), and the others ordered.

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/scan_loop.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/dataset.h"
#include "schemas/scene.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

// An empty folder for the run's dataset.
fs::path fresh(const fs::path& dir) {
  fs::remove_all(dir);
  return dir;
}

// Whether stage `to` is reachable from stage `from` along the graph's edges.
bool reaches(const StageGraph& graph, std::size_t from, std::size_t to) {
  std::vector<char> seen(graph.size(), 0);
  std::vector<std::size_t> stack{from};
  while (!stack.empty()) {
    const std::size_t s = stack.back();
    stack.pop_back();
    if (s == to) return true;
    for (std::size_t next : graph.successors(s))
      if (!seen[next]) {
        seen[next] = 1;
        stack.push_back(next);
      }
  }
  return false;
}

class IterationGraph : public ::testing::Test {
 protected:
  IterationGraph()
      : scene_(load_scene(fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json")),
        executor_(scene_, 1),
        // One directory per test: ctest runs this fixture's tests side by side.
        dir_(fs::temp_directory_path() /
             std::string("insitu_iteration_graph_")
                 .append(::testing::UnitTest::GetInstance()->current_test_info()->name())),
        dataset_(fresh(dir_) / "dataset", scene_.scanner, scene_.workspace, scene_.object_bbox),
        loop_(scene_, executor_, dataset_, ScanLoopConfig{}, Parallelism{2}) {}
  ~IterationGraph() override { fs::remove_all(dir_); }

  std::size_t at(const std::string& name) const {
    const std::optional<std::size_t> i = loop_.graph().find(name);
    EXPECT_TRUE(i.has_value()) << name;
    return i.value_or(0);
  }
  bool independent(const std::string& a, const std::string& b) const {
    const StageGraph& g = loop_.graph();
    return !reaches(g, at(a), at(b)) && !reaches(g, at(b), at(a));
  }
  bool before(const std::string& a, const std::string& b) const {
    return reaches(loop_.graph(), at(a), at(b));
  }

  Scene scene_;
  SimExecutor executor_;
  fs::path dir_;
  DatasetWriter dataset_;
  ScanLoop loop_;
};

TEST_F(IterationGraph, HoldsThePlannersTheExecutorAndPerception) {
  for (const char* name : {"nbv", "view_configs", "roadmap_update", "roadmap_goals", "path_search",
                           "explore", "second_tier", "second_tier_view_configs",
                           "second_tier_roadmap_update", "second_tier_path_search", "next_view",
                           "move", "scan", "record", "ingest", "register", "map_update",
                           "integrate", "targets", "attempts"})
    EXPECT_TRUE(loop_.graph().find(name).has_value()) << name;
  // Fig. 5's order: plan, move, scan, perceive, then the targets' bookkeeping.
  EXPECT_TRUE(before("nbv", "next_view"));
  EXPECT_TRUE(before("roadmap_update", "path_search"));
  EXPECT_TRUE(before("next_view", "move"));
  EXPECT_TRUE(before("move", "scan"));
  EXPECT_TRUE(before("scan", "record"));
  EXPECT_TRUE(before("scan", "ingest"));
  EXPECT_TRUE(before("register", "integrate"));
  EXPECT_TRUE(before("targets", "attempts"));
  // Write after read: the map and the targets the planners used are updated after them.
  EXPECT_TRUE(before("explore", "map_update"));
  EXPECT_TRUE(before("second_tier", "targets"));
  EXPECT_TRUE(before("nbv", "attempts"));
}

TEST_F(IterationGraph, IndependentStagesHaveNoPathBetweenThem) {
  EXPECT_TRUE(independent("nbv", "roadmap_update"));  // the targets' vote, the map's roadmap
  EXPECT_TRUE(independent("view_configs", "roadmap_update"));
  EXPECT_TRUE(independent("record", "ingest"));  // writing the scan, perceiving it
  EXPECT_TRUE(independent("record", "targets"));
  EXPECT_TRUE(independent("map_update", "integrate"));
}

TEST_F(IterationGraph, TheInitialIterationPlansNothing) {
  // The free region the run assumes around home (pipeline/scan_run.cpp), to plan from.
  const PlanningConfig config;
  loop_.perception().assume_body_free(
      scene_.robot, scene_.scanner.X_FS,
      home_region_configs(scene_.robot, scene_.robot.home_rad, config.home_region_arm_rad,
                          config.home_region_wrist_rad),
      config.margin_m);
  loop_.perception().assume_free(
      base_region_bodies(scene_.robot, scene_.scanner.X_FS, config.base_region_upper_arm_m),
      config.margin_m);
  const RunResult run =
      loop_.iterate(/*initial=*/true, RobotState{executor_.reported_configuration(), -1});
  std::set<std::string> ran;
  for (const StageTiming& t : run.timings) ran.insert(t.name);
  const std::set<std::string> skipped(run.skipped.begin(), run.skipped.end());
  for (const char* name : {"next_view", "move", "scan", "record", "ingest", "register",
                           "map_update", "integrate", "targets", "attempts"})
    EXPECT_TRUE(ran.count(name)) << name;
  for (const char* name : {"nbv", "view_configs", "roadmap_update", "roadmap_goals", "path_search",
                           "explore", "second_tier", "second_tier_path_search"})
    EXPECT_TRUE(skipped.count(name)) << name;
  EXPECT_EQ(dataset_.dataset().scans.size(), 1u);
  EXPECT_GT(loop_.perception().model().size(), 0u);

  // The next iteration plans from what the initial scan left.
  const RunResult second =
      loop_.iterate(/*initial=*/false, RobotState{executor_.reported_configuration(), -1});
  EXPECT_TRUE(ran_stage(second, "nbv"));
  EXPECT_TRUE(ran_stage(second, "roadmap_update"));
  EXPECT_NE(loop_.next_view().plan.kind, PlanKind::kNone) << loop_.next_view().plan.detail;
  EXPECT_TRUE(ran_stage(second, "scan"));
  EXPECT_EQ(dataset_.dataset().scans.size(), 2u);
}

}  // namespace
}  // namespace insitu
