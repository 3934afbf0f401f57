#pragma once
/// @file
/// The stages' names, declared once: report.json's stage_ms keys and trace.json's slice names
/// (contract section 4; renaming one breaks every reader of those files), with the row of the
/// paper's Table 1 each stage's time is summed into (pipeline/stage_table.h) and whether it
/// counts as an iteration's compute.
///
/// kStages lists them in the order of an iteration (the executor's, then perception's, then the
/// planners'), the order report.html stacks them in. A name that is not in the list (a stage
/// added without an entry here) counts as compute, as the contract says of every stage but
/// `scan` and `move`, and falls under Table 1's "other" row.

#include <cstddef>
#include <iterator>
#include <map>
#include <string>
#include <string_view>

namespace insitu {

namespace stage_name {
inline constexpr char kScan[] = "scan";                   ///< taking the range image
inline constexpr char kMove[] = "move";                   ///< executing the path
inline constexpr char kRecord[] = "record";               ///< appending the scan to the dataset
inline constexpr char kIngest[] = "ingest";               ///< the range image as points
inline constexpr char kRegister[] = "register";           ///< the scan against the model
inline constexpr char kRefine[] = "refine";               ///< multi-view refinement (--refine-poses)
inline constexpr char kMapUpdate[] = "map_update";        ///< the workspace map
inline constexpr char kIntegrate[] = "integrate";         ///< new points into the model
inline constexpr char kTargets[] = "targets";             ///< the target patches
inline constexpr char kNbv[] = "nbv";                     ///< the modeling next-best view
inline constexpr char kViewConfigs[] = "view_configs";    ///< IK and status of candidate views
inline constexpr char kRoadmapUpdate[] = "roadmap_update";  ///< SBIC-PRM against the map
inline constexpr char kRoadmapGoals[] = "roadmap_goals";    ///< the robot and view configs as nodes
inline constexpr char kPathSearch[] = "path_search";
inline constexpr char kExplore[] = "explore";             ///< the exploration view
inline constexpr char kSecondTier[] = "second_tier";      ///< the 15% rule's second tier
inline constexpr char kSecondTierViewConfigs[] = "second_tier_view_configs";
inline constexpr char kSecondTierRoadmapUpdate[] = "second_tier_roadmap_update";
inline constexpr char kSecondTierPathSearch[] = "second_tier_path_search";
inline constexpr char kPartTier[] = "part_tier";  ///< the view rule's part tier
inline constexpr char kNextView[] = "next_view";          ///< the join of the planners' branches
inline constexpr char kSimplify[] = "simplify";           ///< shortening the chosen path
inline constexpr char kAttempts[] = "attempts";           ///< the targets' attempts after a view
inline constexpr char kSurfaceScans[] = "surface_scans";  ///< keeping the scan for the surface
inline constexpr char kMesh[] = "mesh";                   ///< the final mesh
inline constexpr char kSurface[] = "surface";             ///< the final fused surface
}  // namespace stage_name

struct StageInfo {
  std::string_view name;
  /// The row of the paper's Table 1 (pipeline/stage_table.h) the stage's time is summed into;
  /// empty: no row of its own (it is counted under "other").
  std::string_view table1_row;
  bool compute;  ///< part of an iteration's compute (report.json's totals.compute)
};

inline constexpr StageInfo kStages[] = {
    // name                        Table 1 row                  compute
    {stage_name::kScan,            "scanning",                  false},
    {stage_name::kMove,            "motion and recording",      false},
    {stage_name::kRecord,          "motion and recording",      true},
    {stage_name::kIngest,          "registration/integration",  true},
    {stage_name::kRegister,        "registration/integration",  true},
    {stage_name::kRefine,          "",                          true},
    {stage_name::kMapUpdate,       "map update",                true},
    {stage_name::kIntegrate,       "registration/integration",  true},
    {stage_name::kSurfaceScans,    "registration/integration",  true},
    {stage_name::kTargets,         "target update",             true},
    {stage_name::kAttempts,        "target update",             true},
    {stage_name::kNbv,             "modeling NBV",              true},
    {stage_name::kViewConfigs,     "roadmap update",            true},
    {stage_name::kRoadmapUpdate,   "roadmap update",            true},
    {stage_name::kRoadmapGoals,    "roadmap update",            true},
    {stage_name::kPathSearch,      "path search",               true},
    {stage_name::kExplore,         "exploration NBV",           true},
    {stage_name::kSecondTier,      "modeling NBV",              true},
    {stage_name::kSecondTierViewConfigs,   "roadmap update",    true},
    {stage_name::kSecondTierRoadmapUpdate, "roadmap update",    true},
    {stage_name::kSecondTierPathSearch,    "path search",       true},
    {stage_name::kPartTier,                "modeling NBV",      true},
    {stage_name::kNextView,        "path search",               true},
    {stage_name::kSimplify,        "path search",               true},
    {stage_name::kMesh,            "meshing",                   true},
    {stage_name::kSurface,         "meshing",                   true},
};
inline constexpr std::size_t kNumStages = std::size(kStages);

/// The entry of `name` in kStages, or nullptr.
constexpr const StageInfo* find_stage(std::string_view name) {
  for (const StageInfo& s : kStages)
    if (s.name == name) return &s;
  return nullptr;
}

/// The position of `name` in kStages; kNumStages for a name that is not there.
constexpr std::size_t stage_order(std::string_view name) {
  const StageInfo* s = find_stage(name);
  return s ? static_cast<std::size_t>(s - kStages) : kNumStages;
}

/// Whether a stage's time is compute: every stage but `scan` and `move` (contract section 4).
constexpr bool is_compute_stage(std::string_view name) {
  const StageInfo* s = find_stage(name);
  return !s || s->compute;
}

/// An iteration's compute, ms: the sum of its compute stages' times (report.json's stage_ms).
inline double iteration_compute_ms(const std::map<std::string, double>& stage_ms) {
  double total = 0;
  for (const auto& [name, ms] : stage_ms)
    if (is_compute_stage(name)) total += ms;
  return total;
}

}  // namespace insitu
