#include "pipeline/stage_table.h"

#include <algorithm>
#include <cstdio>
#include <set>
#include <string_view>

#include "stages/stage_names.h"

namespace insitu {
namespace {

// The rows in the paper's order, with its seconds; the stages of each row are those of
// stages/stage_names.h whose table1_row is the row's label, in that table's order.
struct RowSpec {
  std::string_view stage;
  std::optional<double> paper_s;
};

constexpr RowSpec kRows[] = {
    {"scanning", 25.0},
    {"registration/integration", 62.0},
    {"modeling NBV", 4.0},
    {"target update", 2.0},
    {"exploration NBV", 57.0},
    {"map update", 50.0},
    {"roadmap update", 43.0},
    {"path search", 2.0},
    {"meshing", std::nullopt},
    {"motion and recording", std::nullopt},
};

// Every row a stage names is one of the rows above (a misspelt label would drop its stage into
// "other").
constexpr bool every_stage_row_listed() {
  for (const StageInfo& stage : kStages) {
    if (stage.table1_row.empty()) continue;
    bool found = false;
    for (const RowSpec& row : kRows) found = found || row.stage == stage.table1_row;
    if (!found) return false;
  }
  return true;
}
static_assert(every_stage_row_listed(), "a stage of stages/stage_names.h names no row of Table 1");

std::vector<std::string> stages_of_row(std::string_view row) {
  std::vector<std::string> names;
  for (const StageInfo& stage : kStages)
    if (stage.table1_row == row) names.emplace_back(stage.name);
  return names;
}

constexpr double kPaperCompleteIterationS = 255.0;

}  // namespace

std::vector<Table1Row> table1(const RunReport& report) {
  const double n = static_cast<double>(report.scans.size());
  auto mean_ms = [&](const std::vector<std::string>& names) {
    double total = 0.0;
    for (const ScanRecord& s : report.scans)
      for (const auto& [name, ms] : s.stage_ms)
        if (std::find(names.begin(), names.end(), name) != names.end()) total += ms;
    return n > 0 ? total / n : 0.0;
  };
  std::vector<Table1Row> rows;
  std::set<std::string> listed;
  for (const RowSpec& spec : kRows) {
    std::vector<std::string> names = stages_of_row(spec.stage);
    listed.insert(names.begin(), names.end());
    const double mean = mean_ms(names);
    rows.push_back({std::string(spec.stage), std::move(names), mean, spec.paper_s});
  }
  std::set<std::string> others, all;
  for (const ScanRecord& s : report.scans)
    for (const auto& [name, ms] : s.stage_ms) {
      all.insert(name);
      if (!listed.count(name)) others.insert(name);
    }
  if (!others.empty()) {
    const std::vector<std::string> names(others.begin(), others.end());
    rows.push_back({"other", names, mean_ms(names), std::nullopt});
  }
  rows.push_back({"complete iteration", {"*"},
                  mean_ms(std::vector<std::string>(all.begin(), all.end())),
                  kPaperCompleteIterationS});
  return rows;
}

nlohmann::ordered_json table1_json(const std::vector<Table1Row>& rows) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const Table1Row& r : rows)
    out.push_back({{"stage", r.stage},
                   {"stage_ms_names", r.stage_names},
                   {"mean_ms", r.mean_ms},
                   {"paper_s", r.paper_s ? nlohmann::ordered_json(*r.paper_s) : nullptr}});
  return out;
}

std::string format_table1(const std::vector<Table1Row>& rows, std::size_t iterations) {
  std::size_t width = std::string("stage").size();
  for (const Table1Row& r : rows) width = std::max(width, r.stage.size());
  std::string out = "Table 1 (Torabi & Gupta 2012): mean time per iteration over " +
                    std::to_string(iterations) + (iterations == 1 ? " iteration\n" : " iterations\n");
  char line[512];
  std::snprintf(line, sizeof line, "%-*s  %12s  %7s  %s\n", static_cast<int>(width), "stage",
                "this run", "paper", "stage_ms");
  out += line;
  for (const Table1Row& r : rows) {
    char run[32], paper[32];
    std::snprintf(run, sizeof run, "%.1f ms", r.mean_ms);
    if (r.paper_s)
      std::snprintf(paper, sizeof paper, "%.0f s", *r.paper_s);
    else
      std::snprintf(paper, sizeof paper, "-");
    std::string names;
    for (const std::string& name : r.stage_names) names += (names.empty() ? "" : " + ") + name;
    if (names == "*") names = "all";
    std::snprintf(line, sizeof line, "%-*s  %12s  %7s  %s\n", static_cast<int>(width),
                  r.stage.c_str(), run, paper, names.c_str());
    out += line;
  }
  return out;
}

}  // namespace insitu
