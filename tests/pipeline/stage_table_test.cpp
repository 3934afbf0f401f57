// Table 1 for a run: the rows' means against hand-computed ones, the paper's figures, and the
// report.json and text forms; the stage names of stages/stage_names.h against the contract's.

#include "pipeline/stage_table.h"

#include <algorithm>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/report.h"
#include "stages/stage_names.h"

namespace insitu {
namespace {

// Three iterations; the means below are worked out by hand from these numbers.
RunReport three_scans() {
  RunReport report;
  report.scans.resize(3);
  report.scans[0].stage_ms = {{"scan", 10}, {"move", 1}, {"record", 2}, {"ingest", 3},
                              {"register", 5}, {"integrate", 7}, {"map_update", 11},
                              {"targets", 13}};
  report.scans[1].stage_ms = {{"nbv", 4}, {"view_configs", 6}, {"roadmap_update", 8},
                              {"path_search", 2}, {"move", 3}, {"scan", 20}, {"register", 9},
                              {"integrate", 1}, {"targets", 2}, {"map_update", 5}};
  report.scans[2].stage_ms = {{"nbv", 1}, {"explore", 30}, {"roadmap_update", 4},
                              {"scan", 12}, {"mesh", 90}, {"foo", 6}};
  for (int i = 0; i < 3; ++i) report.scans[i].index = i;
  return report;
}

struct Expected {
  const char* stage;
  double mean_ms;
  double paper_s;  // < 0: none
};

TEST(StageTableTest, MeansPerIterationBesideThePapersFigures) {
  const std::vector<Expected> expected = {
      {"scanning", (10 + 20 + 12) / 3.0, 25},
      {"registration/integration", (3 + 5 + 7 + 9 + 1) / 3.0, 62},
      {"modeling NBV", (4 + 1) / 3.0, 4},
      {"target update", (13 + 2) / 3.0, 2},
      {"exploration NBV", 30 / 3.0, 57},
      {"map update", (11 + 5) / 3.0, 50},
      {"roadmap update", (6 + 8 + 4) / 3.0, 43},
      {"path search", 2 / 3.0, 2},
      {"meshing", 90 / 3.0, -1},
      {"motion and recording", (1 + 2 + 3) / 3.0, -1},
      {"other", 6 / 3.0, -1},
      {"complete iteration", (52 + 60 + 143) / 3.0, 255},
  };
  const std::vector<Table1Row> rows = table1(three_scans());
  ASSERT_EQ(rows.size(), expected.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    SCOPED_TRACE(expected[i].stage);
    EXPECT_EQ(rows[i].stage, expected[i].stage);
    EXPECT_NEAR(rows[i].mean_ms, expected[i].mean_ms, 1e-12);
    if (expected[i].paper_s < 0)
      EXPECT_FALSE(rows[i].paper_s.has_value());
    else
      EXPECT_EQ(rows[i].paper_s, expected[i].paper_s);
  }
  EXPECT_EQ(rows[10].stage_names, std::vector<std::string>{"foo"});
  EXPECT_EQ(rows[1].stage_names,
            (std::vector<std::string>{"ingest", "register", "integrate", "surface_scans"}));
}

TEST(StageTableTest, NoOtherRowWhenEveryStageIsListedAndZeroWithoutScans) {
  RunReport report = three_scans();
  report.scans[2].stage_ms.erase("foo");
  const std::vector<Table1Row> rows = table1(report);
  ASSERT_EQ(rows.size(), 11u);
  EXPECT_EQ(rows.back().stage, "complete iteration");
  EXPECT_NEAR(rows.back().mean_ms, (52 + 60 + 137) / 3.0, 1e-12);
  for (const Table1Row& r : table1(RunReport{})) EXPECT_EQ(r.mean_ms, 0.0) << r.stage;
}

TEST(StageTableTest, ReportJsonKeepsItsFieldsAndAddsTable1) {
  const auto json = to_json(three_scans());
  for (const char* key : {"scene", "planner", "seed", "termination", "scans", "safety", "totals"})
    EXPECT_TRUE(json.contains(key)) << key;
  const auto& table = json["table1"];
  ASSERT_EQ(table.size(), 12u);
  EXPECT_EQ(table[0]["stage"], "scanning");
  EXPECT_EQ(table[0]["stage_ms_names"], nlohmann::ordered_json::array({"scan"}));
  EXPECT_NEAR(table[0]["mean_ms"].get<double>(), 14.0, 1e-12);
  EXPECT_EQ(table[0]["paper_s"], 25.0);
  EXPECT_TRUE(table[8]["paper_s"].is_null());  // meshing: not in the paper
}

TEST(StageTableTest, TextTableIsAligned) {
  const std::string text = format_table1(table1(three_scans()), 3);
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "Table 1 (Torabi & Gupta 2012): mean time per iteration over 3 iterations");
  std::getline(in, line);
  EXPECT_TRUE(std::regex_match(line, std::regex("stage +this run +paper +stage_ms"))) << line;
  const std::size_t ms_column = line.find("this run") + std::string("this run").size();
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(line.substr(ms_column - 3, 3), " ms") << line;  // the times end in one column
  }
  EXPECT_EQ(rows, 12);
  EXPECT_NE(text.find("scanning                       14.0 ms     25 s  scan\n"), std::string::npos)
      << text;
  EXPECT_NE(text.find("registration/integration        8.3 ms     62 s  ingest + register + integrate + "
                      "surface_scans\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("meshing                        30.0 ms        -  mesh + surface\n"), std::string::npos)
      << text;
  EXPECT_NE(text.find("complete iteration             85.0 ms    255 s  all\n"), std::string::npos)
      << text;
}

// Contract section 4's names, written out here as the contract gives them.
TEST(StageTableTest, StageNamesHoldTheContractsAndComputeIsAllButScanAndMove) {
  for (const char* name : {"scan", "move", "register", "integrate", "map_update", "targets", "nbv",
                           "view_configs", "roadmap_update", "explore", "path_search", "mesh"})
    EXPECT_NE(find_stage(name), nullptr) << name;
  EXPECT_FALSE(is_compute_stage("scan"));
  EXPECT_FALSE(is_compute_stage("move"));
  for (const char* name : {"record", "ingest", "register", "refine", "integrate", "map_update", "targets", "nbv",
                           "view_configs", "roadmap_update", "explore", "path_search", "mesh", "foo"})
    EXPECT_TRUE(is_compute_stage(name)) << name;
  const RunReport report = three_scans();
  EXPECT_DOUBLE_EQ(iteration_compute_ms(report.scans[0].stage_ms), 2 + 3 + 5 + 7 + 11 + 13);
  EXPECT_DOUBLE_EQ(iteration_compute_ms(report.scans[2].stage_ms), 1 + 30 + 4 + 90 + 6);
  // Each stage with a row is in exactly that row of Table 1; refine (no row) is under "other".
  RunReport every_stage;
  every_stage.scans.resize(1);
  for (const StageInfo& stage : kStages) every_stage.scans[0].stage_ms[std::string(stage.name)] = 1;
  const std::vector<Table1Row> rows = table1(every_stage);
  for (const StageInfo& stage : kStages) {
    int in_rows = 0;
    std::string row;
    for (const Table1Row& r : rows)
      if (std::find(r.stage_names.begin(), r.stage_names.end(), stage.name) != r.stage_names.end()) {
        ++in_rows;
        row = r.stage;
      }
    EXPECT_EQ(in_rows, 1) << stage.name;
    EXPECT_EQ(row, stage.table1_row.empty() ? std::string("other") : std::string(stage.table1_row)) << stage.name;
  }
}

}  // namespace
}  // namespace insitu
