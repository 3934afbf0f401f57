#pragma once
/// @file
/// `insitu scan`: the autonomous loop on the simulated arm and scanner.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "pipeline/report.h"

namespace insitu {

struct ScanOptions {
  std::filesystem::path scene_file;
  std::filesystem::path out_dir;
  std::string planner = "torabi";
  int max_scans = 60;
  /// --complete-targets: the model counts as complete when no more than this many targets are
  /// left to plan for (the paper's "empty, or a small number in practice").
  int complete_targets = 20;
  /// --modeling-stop-scans, --modeling-stop-fraction: this many modeling scans in a row that
  /// each grew the model by less than this share of its size end the run no_progress
  /// (pipeline/stop_rules.h); 0 scans: never. Not given: 4 for the torabi planner, whose
  /// --complete-targets can miss the end (new targets at the edges of a surface already seen),
  /// and 0 for the others, which the comparison runs as their authors did, to max_scans.
  std::optional<int> modeling_stop_scans;
  double modeling_stop_fraction = 0.01;
  /// --min-view-fraction: the paper's 15% rule (NbvConfig::min_fraction): a modeling viewpoint
  /// is worth visiting only if it sees more than this share of the targets planned for.
  double min_view_fraction = 0.15;
  /// --second-tier-fraction: the second tier of that rule (PlanningConfig::
  /// fallback_min_fraction, a share of all the targets); 0 turns it off, leaving the paper's
  /// rule alone. Below min_view_fraction. Both for the torabi planner only (the others have no
  /// such rule). The dataset does not record them: --resume continues with the values given.
  double second_tier_fraction = 0.03;
  std::uint64_t seed = 1;
  int threads = 2;
  /// --serial-stages: the iteration's scheduler runs one stage at a time (ScanLoopConfig).
  bool serial_stages = false;
  bool quiet = false;
  /// --executor: a driver command (run with /bin/sh -c, pipeline/external_executor.h) that
  /// moves the arm and takes the scans; empty: the built-in simulator.
  std::string executor_command;
  double executor_timeout_s = 30.0;  ///< --executor-timeout-s: per request to the driver
  /// --executor-tolerance-deg: a motion whose reported end differs from the commanded one by
  /// more than this on some joint is a fault that stops the run (pipeline/faults.h).
  double executor_tolerance_deg = 1.0;
  /// --resume: continue the run recorded in out_dir/dataset (pipeline/resume.h) instead of
  /// starting afresh; --max-scans counts the recorded scans too.
  bool resume = false;
  /// Re-estimate every scan's pose with all the others after each scan (Perception's
  /// refine_poses; stages/multiview_refine.h). A resumed run must be given the same.
  bool refine_poses = false;
  /// --no-path-simplify: execute the roadmap's paths as they are (the paper's), not shortened
  /// (stages/path_simplify.h).
  bool simplify_paths = true;
  /// --view-order: "travel" (the most votes per second of robot time among the reachable views
  /// that clear the 15% rule) or "paper" (the most votes); stages/path_search.h.
  std::string view_order = "paper";
  /// --exploration: "aimed" (the likely paths to free views the roadmap cannot connect, aimed
  /// wrist views, focused weights, views that did not pay not taken again, and a stop when
  /// exploration stops paying; stages/explore.h, stages/roadmap_stage.h) or "paper" (the
  /// paper's MER over the roadmap's nodes alone, Algorithm 3).
  std::string exploration = "aimed";
  /// --targets: "boundary" (Algorithm 1's targets and those on the model's open boundary,
  /// stages/targets.h step 6) or "paper" (Algorithm 1's alone). The dataset does not record
  /// it: --resume continues with the value given.
  std::string targets = "boundary";
  /// --part-tier: the third tier of the view rule (stages/part_tier.h), for the torabi planner
  /// (the others have none). Off by default: it costs compute (README, "The part tier").
  bool part_tier = false;
  /// --baseline: the paper-faithful loop, what issue 19's robot times are measured against:
  /// the options above as the paper has them (exploration, view_order and targets "paper",
  /// paths not simplified, modeling_stop_scans 0), whatever they were given as. report.json says so
  /// ("baseline": true). It takes the scans main took before them (at 12baea5).
  bool baseline = false;
};

/// Runs the loop and writes DIR/dataset/ and DIR/report.json (contract §4), each atomically.
/// The dataset is extended scan by scan (schemas/dataset.h), so a kill at any instant leaves
/// a valid dataset that `process` rebuilds and `--resume` continues.
/// @throws InputError for a bad scene or option (exit 2); anything else is internal (exit 1).
RunReport run_scan(const ScanOptions& options);

}  // namespace insitu
