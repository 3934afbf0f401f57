#include "pipeline/process_run.h"

#include <algorithm>
#include <chrono>
#include <system_error>

#include "pipeline/perception.h"
#include "pipeline/progress.h"
#include "pipeline/resume.h"
#include "pipeline/run_outputs.h"
#include "pipeline/trace.h"
#include "schemas/dataset.h"
#include "schemas/error.h"

namespace insitu {

RunReport run_process(const ProcessOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const Dataset dataset = read_dataset(options.dataset_dir);
  std::vector<Scan> scans;
  scans.reserve(dataset.scans.size());
  for (std::size_t i = 0; i < dataset.scans.size(); ++i) scans.push_back(read_scan(dataset, i));

  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec || !std::filesystem::is_directory(options.out_dir))
    throw InputError(options.out_dir.string(), "--out", "cannot create the output folder");

  Perception perception(dataset.scanner, dataset.workspace, dataset.object_bbox, nullptr,
                        Parallelism{options.threads}, dataset.pose_sigma, options.refine_poses,
                        options.targets != "paper");
  TraceRecorder trace;
  Progress progress("process", progress_mode(options.quiet, stderr));
  RunReport report;
  report.scene = options.dataset_dir.filename().string();
  if (report.scene.empty()) report.scene = options.dataset_dir.parent_path().filename().string();
  report.planner = "process";
  report.targets_rule = options.targets;
  for (const Scan& scan : scans) {
    const PerceptionStep step = perception.add(scan);
    ScanRecord record;
    record.index = scan.index;
    // A dataset recorded by `scan` says how each scan was taken; an older one does not.
    const DatasetScan& entry = dataset.scans[static_cast<std::size_t>(scan.index)];
    record.kind = !entry.origin.kind.empty() ? recorded_kind(entry, static_cast<std::size_t>(scan.index))
                  : scan.index == 0          ? ScanKind::kInitial
                                             : ScanKind::kModeling;
    record.path_length_rad = entry.origin.path_length_rad.value_or(0.0);
    record.motion_s = entry.origin.motion_s;
    record.scan_s = entry.origin.scan_s;
    record.joint_rad = scan.joint_rad;
    record.X_WS = scan.X_WS;
    perception.describe(&record);
    trace.add_run(step.run, scan.index, to_string(record.kind), record.stage_ms);
    ProgressState state;
    state.iteration = scan.index;
    state.iterations = static_cast<int>(scans.size());
    state.phase = to_string(record.kind);
    state.targets = record.targets;
    state.detail = std::to_string(record.model_points) + " model points, registration " +
                   (record.registration.empty() ? "none" : record.registration);
    progress.step(std::move(state));
    report.scans.push_back(std::move(record));
  }
  // The mesh is made once, after the last scan, and its time counted in that scan's entry.
  progress.finish();
  const RunResult meshed = perception.mesh();
  report.termination = Termination::kMaxScans;
  report.termination_detail = "every scan of the dataset was processed";
  write_run_outputs(options.out_dir, perception, meshed, started, trace, report,
                    {.object_bbox = dataset.object_bbox, .parallelism = Parallelism{options.threads}});
  return report;
}

}  // namespace insitu
