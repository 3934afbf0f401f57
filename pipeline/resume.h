#pragma once
/// @file
/// `insitu scan SCENE --out DIR --resume`: continuing a run that was killed, from the dataset it
/// left in DIR/dataset (which holds every scan whose recording completed, schemas/dataset.h).
///
/// The continuation restores what the loop knew after the last recorded scan:
///  - perception: the recorded scans are re-processed exactly as the live loop perceived them
///    (as `process` does), giving the same map, model and targets;
///  - the planner: target attempts (after each modeling scan) and the visited viewpoints, from
///    each scan's recorded "kind" and "view_flat_index";
///  - the robot: the simulator is placed at the last recorded configuration (place_at); an
///    external driver reports its own in hello, and that is what the planner starts from.
/// The roadmap is rebuilt from the restored map, and the simulator's noise streams are keyed by
/// the number of recorded scans, so the continuation is deterministic given the dataset (it is
/// not, scan for scan, the run that would have followed without the kill).

#include <filesystem>
#include <optional>

#include "pipeline/faults.h"
#include "pipeline/scan_loop.h"
#include "pipeline/report.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/trace.h"
#include "schemas/dataset.h"
#include "schemas/scene.h"

namespace insitu {

/// Reads `dataset_dir` (DIR/dataset) for a resume. Returns nothing when it holds no
/// dataset.json (the run was killed before it wrote one: start afresh). Otherwise the dataset
/// must have been recorded with `scene`'s scanner, workspace and object box, and its first scan
/// (if any) must be the initial one.
/// @throws InputError(DIR/dataset/dataset.json, json_pointer, message) as read_dataset(), or
///         e.g. "/scanner: recorded with a scanner other than the scene's (scene.json)".
std::optional<Dataset> read_dataset_to_resume(const std::filesystem::path& dataset_dir,
                                              const Scene& scene);

/// Removes the temporaries ("NAME.tmp.PID", schemas/atomic_file.h) that a kill during a write
/// left in `dir` and in `dir`/scans (nothing else: only names ending ".tmp." and digits).
/// Returns how many.
std::size_t remove_stale_temporaries(const std::filesystem::path& dir);

/// How a recorded scan was taken: its "kind", or for a dataset without kinds, kInitial for
/// scan 0 and kExploration after it (no attempts counted, no viewpoint marked visited).
ScanKind recorded_kind(const DatasetScan& scan, std::size_t index);

/// Re-processes every scan of `dataset` through the loop's perception and attempts stages
/// (ScanLoop::replay) as the live loop did, which restores the visited viewpoints and the
/// targets' attempts, and appends one report entry per scan (with coverage when `evaluator` is
/// given) and the faults `empty` finds to `report`. The report entries carry what the dataset
/// records (kind, joints, pose, path length) and what perception gives; view_votes and
/// exploration_gain are not recorded and stay absent.
/// Returns true when the empty-scan rule stopped the run at the last recorded scan (the killed
/// run ended there, or would have).
/// @throws InputError for an unreadable PNG (as read_scan()).
bool replay_recorded_scans(const Dataset& dataset, ScanLoop& loop, ModelEvaluator* evaluator,
                           EmptyScanWatch& empty, TraceRecorder& trace, RunReport& report);

}  // namespace insitu
