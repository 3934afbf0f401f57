#pragma once
/// @file
/// The paper's Table 1 ("Run times: average processing time per iteration (seconds)", Torabi &
/// Gupta 2012, section 6) for one run: the mean time per iteration of each of its rows, beside
/// the paper's figure.
///
/// Rows and the stage_ms names (contract §4) summed into each, as stages/stage_names.h assigns
/// them (kStages' table1_row); the paper's seconds quoted exactly:
///
///   row                        stage_ms names                 paper
///   scanning                   scan                           25 s
///   registration/integration   ingest, register, integrate    62 s
///   modeling NBV               nbv                             4 s
///   target update              targets                         2 s
///   exploration NBV            explore                        57 s
///   map update                 map_update                     50 s  ("Update octree model")
///   roadmap update             view_configs, roadmap_update   43 s
///   path search                path_search                     2 s
///   meshing                    mesh                           none (the paper does not mesh)
///   motion and recording       move, record                   none (not in Table 1)
///   other                      refine, any name not above     none (only when there is one)
///   complete iteration         every stage                   255 s
///
/// view_configs (IK of the candidate views and each configuration's status against the map)
/// counts as roadmap update: in the paper the views become roadmap nodes, and the cost there is
/// the same collision checking ("Roadmap update times could be significantly improved via more
/// efficient techniques for collision checking"). The paper's rows sum to 245 s, not the 255 s
/// it gives for a complete iteration; both are quoted as printed.
///
/// An iteration is one entry of RunReport::scans (its stage_ms: the planning that chose the
/// scan, the motion, the scan and its perception; the last also holds the final mesh). The mean
/// of a row is the sum over all scans of its stage_ms names divided by the number of scans, so
/// a stage that runs in some iterations only (explore, mesh) is averaged over all of them, as the
/// rows of a complete iteration add up.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/report.h"

namespace insitu {

struct Table1Row {
  std::string stage;                     ///< the row, e.g. "registration/integration"
  std::vector<std::string> stage_names;  ///< stage_ms names summed into it (["*"]: every stage)
  double mean_ms = 0.0;                  ///< per iteration, this run
  std::optional<double> paper_s;         ///< the paper's Table 1, seconds; none: no such row
};

/// The rows above, in that order ("other" only when some stage_ms name is in no row). With no
/// scans every mean is 0.
std::vector<Table1Row> table1(const RunReport& report);

/// report.json's "table1": [{"stage", "stage_ms_names", "mean_ms", "paper_s" (null where
/// none)}] and the number of iterations averaged over is report.json's totals.scans.
nlohmann::ordered_json table1_json(const std::vector<Table1Row>& rows);

/// An aligned text table, one line per row and a heading, each line ending in '\n':
///   Table 1 (Torabi & Gupta 2012): mean time per iteration over 23 iterations
///   stage                      this run     paper  stage_ms
///   scanning                    12.3 ms      25 s  scan
std::string format_table1(const std::vector<Table1Row>& rows, std::size_t iterations);

}  // namespace insitu
