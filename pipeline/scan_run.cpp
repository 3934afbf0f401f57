#include "pipeline/scan_run.h"

#include <chrono>
#include <system_error>

#include "pipeline/dag.h"
#include "pipeline/perception.h"
#include "pipeline/scheduler.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/sim/sim_executor.h"
#include "pipeline/trace.h"
#include "schemas/error.h"
#include "schemas/mesh_io.h"
#include "schemas/scene.h"
#include "stages/executor_stages.h"
#include "stages/record_stage.h"

namespace insitu {
namespace {

std::filesystem::path prepare_out_dir(const std::filesystem::path& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir))
    throw InputError(out_dir.string(), "--out",
                     "cannot create the output folder" + (ec ? ": " + ec.message() : std::string()));
  return out_dir;
}

}  // namespace

RunReport run_scan(const ScanOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const Scene scene = load_scene(options.scene_file);
  SimExecutor executor(scene, options.seed);
  const std::filesystem::path out_dir = prepare_out_dir(options.out_dir);
  DatasetWriter dataset(out_dir / "dataset", scene.scanner, scene.workspace, scene.object_bbox);

  MoveStage move(executor);
  ScanStage scan(executor);
  RecordStage record(dataset);
  const StageGraph graph({&move, &scan, &record}, {"path"});
  BufferStore buffers;
  buffers.emplace<PlannedPath>("path");
  buffers.emplace<MotionResult>("motion");
  buffers.emplace<Scan>("scan");
  buffers.emplace<RecordedScans>("recorded");
  Scheduler scheduler(Parallelism{options.threads});

  RunReport report;
  report.scene = scene.name;
  report.planner = options.planner;
  report.seed = options.seed;

  // The initial scan, at the home configuration (an empty path: the arm does not move).
  TraceRecorder trace;
  const RunResult initial = scheduler.run(graph, buffers);
  const Scan& taken = buffers.get<Scan>("scan");
  ScanRecord record_entry;
  record_entry.index = taken.index;
  record_entry.kind = ScanKind::kInitial;
  record_entry.joint_rad = taken.joint_rad;
  record_entry.X_WS = taken.X_WS;
  record_entry.path_length_rad = buffers.get<MotionResult>("motion").path_length_rad;
  trace.add_run(initial, 0, "initial", record_entry.stage_ms);

  // Perception of the scan: the same code `process` runs on the recorded dataset.
  Perception perception(scene.scanner, scene.workspace, scene.object_bbox, &scene.robot,
                        Parallelism{options.threads});
  const PerceptionStep step = perception.add(as_recorded(taken, dataset.dataset().range_scale_m));
  for (const RunResult& run : step.runs) trace.add_run(run, 0, "initial", record_entry.stage_ms);
  trace.add_run(perception.mesh(), 0, "initial", record_entry.stage_ms);
  perception.describe(step, &record_entry);
  if (!scene.objects.empty()) {
    ModelEvaluator evaluator(scene, executor.world(), EvaluateConfig{}, Parallelism{options.threads});
    record_entry.coverage = evaluator.evaluate(perception.model()).coverage;
  }
  report.scans.push_back(record_entry);

  report.termination = Termination::kNoProgress;
  report.termination_detail =
      "only the initial scan is taken: the view planners and the motion planner that continue "
      "the loop are not built yet";
  report.safety.collisions = executor.safety().collisions;
  report.safety.min_clearance_m = executor.safety().min_clearance_m;
  report.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  write_ply_points(out_dir / "model.ply", perception.model());
  write_ply_mesh(out_dir / "mesh.ply", perception.mesh_result().mesh);
  write_octomap_bt(perception.map(), out_dir / "workspace.bt");
  trace.write(out_dir / "trace.json");
  write_report(out_dir / "report.json", report);
  return report;
}

}  // namespace insitu
