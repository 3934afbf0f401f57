#include "pipeline/scan_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <system_error>

#include "kernels/ur_kinematics.h"
#include "pipeline/dag.h"
#include "pipeline/external_executor.h"
#include "pipeline/faults.h"
#include "pipeline/perception.h"
#include "pipeline/planning.h"
#include "pipeline/progress.h"
#include "pipeline/report_html.h"
#include "pipeline/resume.h"
#include "pipeline/scheduler.h"
#include "pipeline/sim/clearance.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/sim/sim_executor.h"
#include "pipeline/trace.h"
#include "schemas/error.h"
#include "schemas/mesh_io.h"
#include "schemas/scene.h"
#include "stages/executor_stages.h"
#include "stages/path_search.h"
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

/// Safety along paths an external executor ran: the commanded path against the true scene, at
/// the same resolution the simulator checks its own motion (contract §4).
class PathSafety {
 public:
  explicit PathSafety(const Scene& scene) : clearance_(scene) {}
  void add(const std::vector<JointVector>& path_rad) {
    for_each_path_step(path_rad, kStepRad, [&](const JointVector& q) {
      const double d = clearance_.min_distance_m(q);
      safety_.min_clearance_m = std::min(safety_.min_clearance_m, d);
      safety_.collisions += d <= 0 ? 1 : 0;
      ++safety_.checked_configurations;
      return true;
    });
  }
  const SimSafety& safety() const { return safety_; }

 private:
  static constexpr double kStepRad = kPi / 180.0;
  TrueClearance clearance_;
  SimSafety safety_;
};

/// The error of `X_used` (the scanner pose a scan was placed at) against the true pose, relative
/// to E_0 (the initial scan's world-to-model map, X_used_0 X_true_0^-1), at the point c_W: see
/// ScanRecord::PoseError.
ScanRecord::PoseError relative_pose_error(const Pose& X_used, const Pose& X_true,
                                          const Pose& E_0, const Eigen::Vector3d& c_W) {
  const Pose relative = X_used * X_true.inverse() * E_0.inverse();
  return {(relative * c_W - c_W).norm(), Eigen::AngleAxisd(relative.linear()).angle()};
}

double compute_ms(const std::map<std::string, double>& stage_ms) {
  double total = 0;
  for (const auto& [name, ms] : stage_ms)
    if (name != "scan" && name != "move") total += ms;
  return total;
}

}  // namespace

RunReport run_scan(const ScanOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const Scene scene = load_scene(options.scene_file);
  if (options.max_scans < 1) throw InputError("--max-scans", "--max-scans", "must be at least 1");
  {
    const std::vector<std::string> planners = view_planner_names();
    if (std::find(planners.begin(), planners.end(), options.planner) == planners.end())
      throw InputError("", "--planner", "no planner named '" + options.planner + "'");
  }
  if (!(options.min_view_fraction >= 0.0 && options.min_view_fraction < 1.0))
    throw InputError("", "--min-view-fraction", "must be in [0, 1)");
  if (!(options.second_tier_fraction >= 0.0 &&
        (options.second_tier_fraction == 0.0 ||
         options.second_tier_fraction < options.min_view_fraction)))
    throw InputError("", "--second-tier-fraction",
                     "must be 0 (off) or in (0, --min-view-fraction)");
  const ScanOptions defaults;
  const bool own_share = options.min_view_fraction != defaults.min_view_fraction;
  const bool own_second = options.second_tier_fraction != defaults.second_tier_fraction;
  if (options.planner != "torabi" && (own_share || own_second))
    throw InputError("", own_share ? "--min-view-fraction" : "--second-tier-fraction",
                     "applies to --planner torabi only (the paper's planner), not '" +
                         options.planner + "'");
  require_object_in_reach(scene);
  const Parallelism parallelism{options.threads};

  std::unique_ptr<SimExecutor> sim;
  std::unique_ptr<ExternalExecutor> external;
  std::optional<World> own_world;
  std::optional<PathSafety> path_safety;
  Executor* executor = nullptr;
  if (options.executor_command.empty()) {
    sim = std::make_unique<SimExecutor>(scene, options.seed);
    executor = sim.get();
  } else {
    external = std::make_unique<ExternalExecutor>(
        options.executor_command, scene.scanner,
        ExternalExecutorConfig{.timeout_s = options.executor_timeout_s});
    executor = external.get();
    if (!scene.objects.empty() || !scene.obstacles.empty()) path_safety.emplace(scene);
  }
  const std::filesystem::path out_dir = prepare_out_dir(options.out_dir);
  const double tolerance_rad = deg_to_rad(options.executor_tolerance_deg);
  RunReport report;
  // --resume: the killed run's dataset, and the arm where its last scan was taken.
  std::optional<Dataset> resumed;
  if (options.resume) {
    remove_stale_temporaries(out_dir);  // model.ply.tmp.PID and the like
    remove_stale_temporaries(out_dir / "dataset");
    resumed = read_dataset_to_resume(out_dir / "dataset", scene);
  }
  const bool replay = resumed && !resumed->scans.empty();
  if (replay) {
    const std::size_t last = resumed->scans.size() - 1;
    const JointVector& q_last = resumed->scans[last].joint_rad;
    if (sim) {
      try {
        sim->place_at(q_last, static_cast<int>(resumed->scans.size()));
      } catch (const std::invalid_argument& e) {
        throw InputError((out_dir / "dataset" / "dataset.json").string(),
                         "/scans/" + std::to_string(last) + "/joint_deg",
                         std::string("the simulated arm cannot stand there: ") + e.what());
      }
    } else if (max_joint_difference_rad(executor->reported_configuration(), q_last) >
               tolerance_rad) {
      report.faults.push_back(
          {"resume_configuration", static_cast<int>(last), "continued",
           "the driver reports a configuration other than that of the last recorded scan; "
           "planning starts from the reported one"});
    }
  }
  std::optional<DatasetWriter> dataset_storage;
  if (resumed)
    dataset_storage.emplace(*resumed);
  else
    dataset_storage.emplace(out_dir / "dataset", scene.scanner, scene.workspace, scene.object_bbox);
  DatasetWriter& dataset = *dataset_storage;
  const int recorded_scans = static_cast<int>(dataset.dataset().scans.size());
  // How far off the reported scanner poses may be, from the robot's joint noise at home (the
  // arm's Jacobian varies little over its views of one object box); recorded so that `process`
  // (and `--resume`) register the same way.
  std::optional<PoseSigma> pose_sigma;
  if (resumed) {
    pose_sigma = resumed->pose_sigma;
  } else if (scene.robot.joint_noise_rad > 0) {
    pose_sigma = scanner_pose_sigma(scene.robot, scene.scanner.X_FS, executor->reported_configuration(),
                                    scene.robot.joint_noise_rad, scene.object_bbox.center());
    dataset.set_pose_sigma(*pose_sigma);
  }

  MoveStage move(*executor);
  ScanStage scan(*executor, recorded_scans);
  RecordStage record(dataset);
  // Move first, then scan and record: a motion that fails (a protective stop) ends the run
  // before a scan is taken where the arm happened to stop.
  const StageGraph move_graph({&move}, {"path"});
  const StageGraph scan_graph({&scan, &record}, {"motion", "scan_origin"});
  BufferStore buffers;
  buffers.emplace<PlannedPath>("path");
  buffers.emplace<MotionResult>("motion");
  buffers.emplace<Scan>("scan");
  buffers.emplace<ScanOrigin>("scan_origin");
  buffers.emplace<RecordedScans>("recorded");
  Scheduler scheduler(parallelism);

  Perception perception(scene.scanner, scene.workspace, scene.object_bbox, &scene.robot,
                        parallelism, pose_sigma, options.refine_poses);
  PlanningConfig planning_config;
  planning_config.seed = options.seed;
  planning_config.planner = options.planner;
  planning_config.nbv.min_fraction = options.min_view_fraction;
  planning_config.fallback_min_fraction = options.second_tier_fraction;
  Planning planning(scene, planning_config, parallelism);
  std::optional<ModelEvaluator> evaluator;
  if (!scene.objects.empty()) {
    const World& world = sim ? sim->world() : own_world.emplace(scene);
    evaluator.emplace(scene, world, EvaluateConfig{}, parallelism);
  }

  report.scene = scene.name;
  report.planner = options.planner;
  report.seed = options.seed;
  if (options.planner == "torabi") {
    report.min_view_fraction = options.min_view_fraction;
    report.second_tier_fraction = options.second_tier_fraction;
  }
  TraceRecorder trace;
  Progress progress("scan", progress_mode(options.quiet, stderr));
  // Where the run stands: the targets given, the coverage after the last scan taken.
  auto progress_state = [&](int iteration, std::string phase, std::size_t targets,
                            std::string detail) {
    ProgressState state;
    state.iteration = iteration;
    state.phase = std::move(phase);
    state.targets = static_cast<int>(targets);
    if (!report.scans.empty()) state.coverage = report.scans.back().coverage;
    state.detail = std::move(detail);
    return state;
  };

  // The robot starts with a small free region around its home configuration (section 4.3):
  // the voxels its own body fills, with the planners' safety margin.
  // A resumed run assumes the region around the configuration of its initial scan.
  RobotState robot{executor->reported_configuration(), -1};
  const JointVector home_rad = replay ? resumed->scans[0].joint_rad : robot.q_rad;
  perception.assume_body_free(
      scene.robot, scene.scanner.X_FS,
      home_region_configs(scene.robot, home_rad, planning_config.home_region_arm_rad,
                          planning_config.home_region_wrist_rad),
      planning_config.margin_m);
  perception.assume_free(base_region_bodies(scene.robot, scene.scanner.X_FS,
                                            planning_config.base_region_upper_arm_m),
                         planning_config.margin_m);

  auto write_outputs = [&] {
    const SimSafety none;  // an external run in a scene without shapes: nothing to measure
    const SimSafety& safety = sim ? sim->safety() : path_safety ? path_safety->safety() : none;
    report.safety.collisions = safety.collisions;
    report.safety.min_clearance_m = safety.min_clearance_m;
    report.checked_configurations = safety.checked_configurations;
    progress.finish();
    const RunResult meshed = perception.mesh();
    if (!report.scans.empty())
      trace.add_run(meshed, trace.last_iteration(), "final", report.scans.back().stage_ms);
    report.wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    write_ply_points(out_dir / "model.ply", perception.model());
    write_ply_mesh(out_dir / "mesh.ply", perception.mesh_result().mesh);
    write_octomap_bt(perception.map(), out_dir / "workspace.bt");
    trace.write(out_dir / "trace.json");
    perception.update_model_poses(&report.scans);
    write_report(out_dir / "report.json", report);
    write_report_html(out_dir / "report.html",
                      {.report = &report, .model = &perception.model(), .map = &perception.map(),
                       .object_bbox = scene.object_bbox, .robot = &scene.robot, .scanner = &scene.scanner,
                       .world = sim ? &sim->world() : own_world ? &*own_world : nullptr,
                       .parallelism = parallelism});
  };

  std::optional<Pose> E_0;  // the initial scan's world-to-model map, where the truth is known
  std::vector<std::optional<Pose>> true_X_WS;  // by scan index, where the truth is known
  // One scan: move along `path` (empty: stay), scan, record, perceive; its report entry.
  // Returns nothing when the motion failed or ended elsewhere than commanded (the fault is in
  // report.faults).
  EmptyScanWatch empty_scans;
  auto acquire = [&](const std::vector<JointVector>& path, ScanKind kind,
                     std::optional<std::size_t> view_flat_index,
                     std::map<std::string, double> planning_ms) -> std::optional<ScanRecord> {
    const int index = static_cast<int>(report.scans.size());
    const char* phase = to_string(kind);
    trace.set_iteration_phase(index, phase);
    buffers.get<PlannedPath>("path").waypoints_rad = path;
    const RunResult moved = scheduler.run(move_graph, buffers);
    if (path_safety) path_safety->add(path);
    const MotionResult& moved_to = buffers.get<MotionResult>("motion");
    if (!moved_to) {
      trace.add_run(moved, index, phase);
      report.faults.push_back({"motion_failed", index, "stopped", moved_to.message});
      return std::nullopt;
    }
    if (!path.empty()) {
      FaultRecord off = check_reached(path.back(), moved_to.reported_rad, tolerance_rad, index);
      if (!off.kind.empty()) {
        trace.add_run(moved, index, phase);
        report.faults.push_back(std::move(off));
        return std::nullopt;
      }
    }
    ScanOrigin& origin = buffers.get<ScanOrigin>("scan_origin");
    origin.kind = phase;
    origin.view_flat_index = view_flat_index;
    origin.path_length_rad = moved_to.path_length_rad;
    const RunResult acquired = scheduler.run(scan_graph, buffers);
    const Scan& taken = buffers.get<Scan>("scan");
    const MotionResult& motion = buffers.get<MotionResult>("motion");
    ScanRecord entry;
    entry.index = taken.index;
    entry.kind = kind;
    entry.joint_rad = taken.joint_rad;
    entry.X_WS = taken.X_WS;
    entry.path_length_rad = motion.path_length_rad;
    entry.stage_ms = std::move(planning_ms);
    trace.add_run(moved, index, phase, entry.stage_ms);
    trace.add_run(acquired, index, phase, entry.stage_ms);
    const PerceptionStep step =
        perception.add(as_recorded(taken, dataset.dataset().range_scale_m));
    for (const RunResult& run : step.runs) trace.add_run(run, index, phase, entry.stage_ms);
    perception.describe(step, &entry);
    // The pose errors against the truth, in the initial scan's frame: not in a resumed run,
    // whose replayed scans have no truth to compare with.
    if (sim && !replay) {
      const Pose X_true = sim->scanner_pose(sim->true_configuration());
      const Pose& X_used = perception.registered_X_WS();
      if (!E_0) E_0 = X_used * X_true.inverse();
      const Eigen::Vector3d c_W = scene.object_bbox.center();
      entry.reported_error = relative_pose_error(taken.X_WS, X_true, *E_0, c_W);
      entry.registration_error = relative_pose_error(X_used, X_true, *E_0, c_W);
      true_X_WS.resize(static_cast<std::size_t>(entry.index) + 1);
      true_X_WS[static_cast<std::size_t>(entry.index)] = X_true;
      // The multi-view refinement (if on) has moved the earlier views too: their final errors.
      const MultiViewRefinement& views = perception.views();
      for (std::size_t k = 0; k < views.size(); ++k) {
        const auto i = static_cast<std::size_t>(views.scan_index(k));
        if (i >= true_X_WS.size() || !true_X_WS[i]) continue;
        ScanRecord& record = i == static_cast<std::size_t>(entry.index) ? entry : report.scans.at(i);
        record.final_error = relative_pose_error(views.pose(k), *true_X_WS[i], *E_0, c_W);
      }
    }
    if (evaluator) entry.coverage = evaluator->evaluate(perception.model()).coverage;
    if (std::optional<FaultRecord> fault = empty_scans.observe(taken.image, entry.index))
      report.faults.push_back(std::move(*fault));
    // The arm moved between the end of the motion and the scan. The scan is kept (recorded
    // and perceived with the pose the arm reported with it), but the arm is not where the
    // planners sent it: stop.
    if (FaultRecord drift = check_reached(motion.reported_rad, taken.joint_rad, tolerance_rad, index,
                                          "with scan " + std::to_string(index) + " than where its motion ended");
        !drift.kind.empty())
      report.faults.push_back(std::move(drift));
    return entry;
  };
  // A fault (an empty scan, an arm that moved during the scan) ended the run at the scan
  // just taken or replayed.
  auto stopped_by_fault = [&] {
    if (report.faults.empty() || report.faults.back().action != "stopped" ||
        report.faults.back().scan != static_cast<int>(report.scans.size()) - 1)
      return false;
    report.termination = Termination::kNoProgress;
    report.termination_detail = report.faults.back().detail;
    return true;
  };

  try {
    if (replay) {
      replay_recorded_scans(*resumed, perception, planning, evaluator ? &*evaluator : nullptr,
                            empty_scans, trace, report);
      report.resumed_scans = recorded_scans;
      // Their compute is that of the re-processing (no planning was redone for them).
      for (const ScanRecord& replayed : report.scans)
        report.compute_ms.push_back(compute_ms(replayed.stage_ms));
      progress.step(progress_state(recorded_scans - 1, "resumed", report.scans.back().targets,
                                   "resumed after " + std::to_string(recorded_scans) + " recorded scan(s)"));
    } else {
      if (options.resume) report.resumed_scans = 0;
      // The initial scan, at the home configuration (an empty path: the arm does not move).
      report.scans.push_back(*acquire({}, ScanKind::kInitial, std::nullopt, {}));
      report.compute_ms.push_back(compute_ms(report.scans.back().stage_ms));
      progress.step(progress_state(0, "initial", report.scans.back().targets,
                                   "the initial scan, at the home configuration"));
    }
    const auto complete_targets = static_cast<std::size_t>(std::max(0, options.complete_targets));
    while (!stopped_by_fault()) {
      const std::size_t targets = planning.active_targets(perception.targets());
      const std::size_t given_up = perception.targets().size() - targets;
      // No target because nothing of the object has been seen is not completion: the
      // planners may still find an exploration view that looks into the box.
      const bool seen = perception.model().size() > 0;
      if (targets <= complete_targets && seen) {
        report.termination = Termination::kComplete;
        report.termination_detail =
            (targets == 0 ? std::string("no target is left to plan for")
                          : std::to_string(targets) + " targets are left to plan for (at most " +
                                std::to_string(complete_targets) + ", --complete-targets)") +
            (given_up == 0 ? std::string()
                           : ", besides " + std::to_string(given_up) +
                                 " that the views aimed at them could not see");
        break;
      }
      if (static_cast<int>(report.scans.size()) >= options.max_scans) {
        report.termination = Termination::kMaxScans;
        report.termination_detail = "took --max-scans " + std::to_string(options.max_scans) +
                                    " scans with " + std::to_string(targets) + " targets left";
        break;
      }
      robot.q_rad = executor->reported_configuration();
      const int iteration = static_cast<int>(report.scans.size());
      progress.status(progress_state(iteration, "planning", targets, ""));
      const PlanStep step = planning.plan(perception.map(), perception.targets(), robot);
      std::map<std::string, double> planning_ms;
      trace.add_run(step.run, iteration, "planning", planning_ms);
      if (const auto it = planning_ms.find("roadmap_update"); it != planning_ms.end()) {
        report.roadmap_ms.push_back(it->second);
        report.roadmap_phases.push_back(step.roadmap_phases);
      }
      if (step.plan.kind == PlanKind::kNone) {
        report.termination = Termination::kNoProgress;
        report.termination_detail =
            seen ? step.plan.detail
                 : "no point of the object box has been seen (it is hidden or out of the "
                   "scanner's reach): " + step.plan.detail;
        if (!report.scans.empty())
          for (const auto& [name, ms] : planning_ms) report.scans.back().stage_ms[name] += ms;
        break;
      }
      const bool modeling = step.plan.kind == PlanKind::kModeling;
      progress.status(progress_state(iteration, modeling ? "modeling" : "exploration", targets,
                                     step.plan.detail));
      std::optional<ScanRecord> taken =
          acquire(step.plan.path_rad, modeling ? ScanKind::kModeling : ScanKind::kExploration,
                  modeling ? std::optional<std::size_t>(step.plan.flat_index) : std::nullopt,
                  std::move(planning_ms));
      if (!taken) {
        // The plan met the true scene (the map was wrong somewhere), or the arm is not where
        // it was sent: stop rather than plan from there.
        report.termination = Termination::kNoProgress;
        report.termination_detail = "the motion to scan " + std::to_string(iteration) +
                                    " failed: " + report.faults.back().detail;
        break;
      }
      ScanRecord& entry = *taken;
      if (modeling) {
        perception.count_attempts(buffers.get<Scan>("scan").X_WS, entry.index);
        const ViewCandidates& views = planning.views();
        if (views.scores.empty())
          entry.view_votes = static_cast<int>(step.plan.votes);
        else
          entry.view_gain = views.scores[static_cast<std::size_t>(step.plan.view)];
        entry.view_targets = static_cast<int>(targets);
        entry.view_tier = step.fallback ? 2 : 1;
        planning.visited(step.plan.flat_index);
      } else {
        entry.exploration_gain = step.plan.gain;
      }
      // The robot now stands on the goal node (within its joint noise).
      robot.node = step.plan.goal_node;
      report.compute_ms.push_back(compute_ms(entry.stage_ms));
      report.scans.push_back(std::move(entry));
      progress.step(progress_state(iteration, to_string(report.scans.back().kind),
                                   report.scans.back().targets, step.plan.detail));
    }
  } catch (const StageError& e) {
    // A driver that failed (inside the move or scan stage): keep what was learnt so far, then
    // report the failure (exit 1). Anything else is not the executor's and goes on up.
    try {
      std::rethrow_if_nested(e);
    } catch (const ExecutorError& cause) {
      report.termination = Termination::kNoProgress;
      report.termination_detail = std::string("the external executor failed: ") + cause.what();
      report.faults.push_back({fault_kind(cause.reason()), static_cast<int>(report.scans.size()),
                               "stopped", cause.what()});
      write_outputs();
    } catch (...) {
    }
    throw;
  }
  write_outputs();
  return report;
}

}  // namespace insitu
