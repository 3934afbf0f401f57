#include "pipeline/scan_run.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <optional>
#include <system_error>

#include "kernels/ur_kinematics.h"
#include "pipeline/external_executor.h"
#include "pipeline/faults.h"
#include "pipeline/progress.h"
#include "pipeline/resume.h"
#include "pipeline/run_outputs.h"
#include "pipeline/scan_loop.h"
#include "pipeline/scheduler.h"
#include "pipeline/stop_rules.h"
#include "pipeline/sim/clearance.h"
#include "pipeline/sim/evaluate.h"
#include "pipeline/sim/sim_executor.h"
#include "pipeline/trace.h"
#include "schemas/error.h"
#include "schemas/scene.h"
#include "stages/path_search.h"
#include "stages/stage_names.h"

namespace insitu {
namespace {

using Clock = std::chrono::steady_clock;

/// Bad options are bad input (exit 2), found before anything is written.
void check_scan_options(const ScanOptions& options, const Scene& scene) {
  if (options.max_scans < 1) throw InputError("--max-scans", "--max-scans", "must be at least 1");
  const std::vector<std::string> planners = view_planner_names();
  if (std::find(planners.begin(), planners.end(), options.planner) == planners.end())
    throw InputError("", "--planner", "no planner named '" + options.planner + "'");
  if (options.modeling_stop_scans && *options.modeling_stop_scans < 0)
    throw InputError("", "--modeling-stop-scans", "must be at least 0 (0: never)");
  if (!(options.modeling_stop_fraction >= 0.0 && options.modeling_stop_fraction < 1.0))
    throw InputError("", "--modeling-stop-fraction", "must be in [0, 1)");
  if (!(options.min_view_fraction >= 0.0 && options.min_view_fraction < 1.0))
    throw InputError("", "--min-view-fraction", "must be in [0, 1)");
  if (!(options.second_tier_fraction >= 0.0 &&
        (options.second_tier_fraction == 0.0 ||
         options.second_tier_fraction < options.min_view_fraction)))
    throw InputError("", "--second-tier-fraction",
                     "must be 0 (off) or in (0, --min-view-fraction)");
  if (options.part_tier && options.planner != "torabi")
    throw InputError("", "--part-tier",
                     "applies to --planner torabi only (the paper's planner), not '" +
                         options.planner + "'");
  const ScanOptions defaults;
  const bool own_share = options.min_view_fraction != defaults.min_view_fraction;
  const bool own_second = options.second_tier_fraction != defaults.second_tier_fraction;
  if (options.planner != "torabi" && (own_share || own_second))
    throw InputError("", own_share ? "--min-view-fraction" : "--second-tier-fraction",
                     "applies to --planner torabi only (the paper's planner), not '" +
                         options.planner + "'");
  require_object_in_reach(scene);
}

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

/// The arm and scanner a run drives: the built-in simulator, or a real arm's driver (whose
/// commanded paths are checked against the scene's shapes, where it has any).
struct RunExecutor {
  RunExecutor(const ScanOptions& options, const Scene& scene) {
    if (options.executor_command.empty()) {
      sim = std::make_unique<SimExecutor>(scene, options.seed);
      executor = sim.get();
      return;
    }
    external = std::make_unique<ExternalExecutor>(
        options.executor_command, scene.scanner,
        ExternalExecutorConfig{.timeout_s = options.executor_timeout_s});
    executor = external.get();
    if (!scene.objects.empty() || !scene.obstacles.empty()) path_safety.emplace(scene);
  }
  SimSafety safety() const {
    return sim ? sim->safety() : path_safety ? path_safety->safety() : SimSafety{};
  }

  std::unique_ptr<SimExecutor> sim;
  std::unique_ptr<ExternalExecutor> external;
  std::optional<PathSafety> path_safety;
  Executor* executor = nullptr;
};

/// The error of `X_used` (the scanner pose a scan was placed at) against the true pose, relative
/// to E_0 (the initial scan's world-to-model map, X_used_0 X_true_0^-1), at the point c_W: see
/// ScanRecord::PoseError.
ScanRecord::PoseError relative_pose_error(const Pose& X_used, const Pose& X_true,
                                          const Pose& E_0, const Eigen::Vector3d& c_W) {
  const Pose relative = X_used * X_true.inverse() * E_0.inverse();
  return {(relative * c_W - c_W).norm(), Eigen::AngleAxisd(relative.linear()).angle()};
}

/// An iteration's compute, ms: the wall time of its run but for the robot's own (the motion
/// and the scan, which nothing runs beside). Its stages overlap where the data allow, so this
/// is less than the sum of their stage_ms.
double compute_wall_ms(const RunResult& run) {
  if (run.timings.empty()) return 0.0;
  double start_ms = run.timings.front().start_ms, end_ms = run.timings.front().end_ms;
  double robot_ms = 0.0;
  for (const StageTiming& t : run.timings) {
    start_ms = std::min(start_ms, t.start_ms);
    end_ms = std::max(end_ms, t.end_ms);
    if (!is_compute_stage(t.name)) robot_ms += t.wall_ms;
  }
  return end_ms - start_ms - robot_ms;
}

/// Where the simulator knows the truth: each scan's pose errors, relative to the initial scan
/// (whose reported pose defines the model's frame), and the model's coverage.
class TruthObserver {
 public:
  TruthObserver(const Scene& scene, const SimExecutor* sim, Parallelism parallelism)
      : scene_(scene), sim_(sim) {
    if (scene.objects.empty()) return;
    const World& world = sim ? sim->world() : own_world_.emplace(scene);
    evaluator_.emplace(scene, world, EvaluateConfig{}, parallelism);
  }
  ModelEvaluator* evaluator() { return evaluator_ ? &*evaluator_ : nullptr; }
  const World* world() const { return sim_ ? &sim_->world() : own_world_ ? &*own_world_ : nullptr; }

  /// After scan `entry` was perceived (reported at `X_reported`); `earlier` are the entries of
  /// the scans before it, whose final errors the multi-view refinement may have changed.
  /// `with_poses`: the live simulator's truth is known (not for replayed scans).
  void observe(const Pose& X_reported, const Perception& perception, bool with_poses,
               ScanRecord* entry, std::vector<ScanRecord>* earlier) {
    if (sim_ && with_poses) {
      const Pose X_true = sim_->scanner_pose(sim_->true_configuration());
      const Pose& X_used = perception.registered_X_WS();
      if (!E_0_) E_0_ = X_used * X_true.inverse();
      const Eigen::Vector3d c_W = scene_.object_bbox.center();
      entry->reported_error = relative_pose_error(X_reported, X_true, *E_0_, c_W);
      entry->registration_error = relative_pose_error(X_used, X_true, *E_0_, c_W);
      true_X_WS_.resize(static_cast<std::size_t>(entry->index) + 1);
      true_X_WS_[static_cast<std::size_t>(entry->index)] = X_true;
      // The multi-view refinement (if on) has moved the earlier views too: their final errors.
      const MultiViewRefinement& views = perception.views();
      for (std::size_t k = 0; k < views.size(); ++k) {
        const auto i = static_cast<std::size_t>(views.scan_index(k));
        if (i >= true_X_WS_.size() || !true_X_WS_[i]) continue;
        ScanRecord& record = i == static_cast<std::size_t>(entry->index) ? *entry : earlier->at(i);
        record.final_error = relative_pose_error(views.pose(k), *true_X_WS_[i], *E_0_, c_W);
      }
    }
    if (evaluator_) entry->coverage = evaluator_->evaluate(perception.model()).coverage;
  }

 private:
  const Scene& scene_;
  const SimExecutor* sim_;
  std::optional<World> own_world_;
  std::optional<ModelEvaluator> evaluator_;
  std::optional<Pose> E_0_;
  std::vector<std::optional<Pose>> true_X_WS_;  // by scan index
};

/// One `scan` run: the loop of Fig. 5 around ScanLoop's iterations, with what the user sees of
/// it (progress, report, trace) and the faults it watches for.
class ScanRun {
 public:
  ScanRun(const ScanOptions& options, const Scene& scene, Clock::time_point started);

  /// The initial scan, or the recorded scans of a resumed run.
  void start();
  /// Decides whether the run goes on; if it does, plans, moves and scans once. False when the
  /// run has ended (report().termination says how).
  bool next();
  /// Writes the outputs (contract §4).
  void finish();
  /// A driver that failed inside the move or scan stage: keeps what was learnt so far. Returns
  /// false for a failure that is not the executor's (nothing is written then).
  bool finish_after(const StageError& error);
  const RunReport& report() const { return report_; }

 private:
  ProgressState progress_state(int iteration, std::string phase, std::size_t targets,
                               std::string detail) const;
  /// The report entry of the scan the last iteration took, or nothing (with the fault recorded)
  /// when its motion failed or ended elsewhere than commanded.
  std::optional<ScanRecord> take_entry(const RunResult& run, ScanKind kind);
  /// A fault (an empty scan, an arm that moved during the scan) ended the run at the scan just
  /// taken or replayed.
  bool stopped_by_fault();
  // report_.open_parts: what the run left open, and why (pipeline/open_parts.h).
  void diagnose_open_parts();
  void end(Termination termination, std::string detail) {
    report_.termination = termination;
    report_.termination_detail = std::move(detail);
  }

  const ScanOptions& options_;
  const Scene& scene_;
  Clock::time_point started_;
  RunExecutor run_executor_;
  Executor& executor_;
  std::filesystem::path out_dir_;
  double tolerance_rad_;
  RunReport report_;
  std::optional<Dataset> resumed_;
  bool replay_ = false;
  std::optional<DatasetWriter> dataset_;
  int recorded_scans_ = 0;
  std::optional<PoseSigma> pose_sigma_;
  PlanningConfig planning_config_;
  std::unique_ptr<ScanLoop> loop_;
  TruthObserver truth_;
  TraceRecorder trace_;
  Progress progress_;
  RobotState robot_;
  EmptyScanWatch empty_scans_;
};

ScanRun::ScanRun(const ScanOptions& options, const Scene& scene, Clock::time_point started)
    : options_(options),
      scene_(scene),
      started_(started),
      run_executor_(options, scene),
      executor_(*run_executor_.executor),
      out_dir_(prepare_out_dir(options.out_dir)),
      tolerance_rad_(deg_to_rad(options.executor_tolerance_deg)),
      truth_(scene, run_executor_.sim.get(), Parallelism{options.threads}),
      progress_("scan", progress_mode(options.quiet, stderr)) {
  // --resume: the killed run's dataset, and the arm where its last scan was taken.
  if (options.resume) {
    remove_stale_temporaries(out_dir_);  // model.ply.tmp.PID and the like
    remove_stale_temporaries(out_dir_ / "dataset");
    resumed_ = read_dataset_to_resume(out_dir_ / "dataset", scene);
  }
  replay_ = resumed_ && !resumed_->scans.empty();
  if (replay_) {
    const std::size_t last = resumed_->scans.size() - 1;
    const JointVector& q_last = resumed_->scans[last].joint_rad;
    if (run_executor_.sim) {
      try {
        run_executor_.sim->place_at(q_last, static_cast<int>(resumed_->scans.size()));
      } catch (const std::invalid_argument& e) {
        throw InputError((out_dir_ / "dataset" / "dataset.json").string(),
                         "/scans/" + std::to_string(last) + "/joint_deg",
                         std::string("the simulated arm cannot stand there: ") + e.what());
      }
    } else if (max_joint_difference_rad(executor_.reported_configuration(), q_last) >
               tolerance_rad_) {
      report_.faults.push_back(
          {"resume_configuration", static_cast<int>(last), "continued",
           "the driver reports a configuration other than that of the last recorded scan; "
           "planning starts from the reported one"});
    }
  }
  if (resumed_)
    dataset_.emplace(*resumed_);
  else
    dataset_.emplace(out_dir_ / "dataset", scene.scanner, scene.workspace, scene.object_bbox);
  recorded_scans_ = static_cast<int>(dataset_->dataset().scans.size());
  // How far off the reported scanner poses may be, from the robot's joint noise at home (the
  // arm's Jacobian varies little over its views of one object box); recorded so that `process`
  // (and `--resume`) register the same way.
  if (resumed_) {
    pose_sigma_ = resumed_->pose_sigma;
  } else if (scene.robot.joint_noise_rad > 0) {
    pose_sigma_ = scanner_pose_sigma(scene.robot, scene.scanner.X_FS,
                                     executor_.reported_configuration(),
                                     scene.robot.joint_noise_rad, scene.object_bbox.center());
    dataset_->set_pose_sigma(*pose_sigma_);
  }
  planning_config_.seed = options.seed;
  planning_config_.planner = options.planner;
  planning_config_.nbv.min_fraction = options.min_view_fraction;
  planning_config_.fallback_min_fraction = options.second_tier_fraction;
  planning_config_.part_tier.enabled = options.part_tier && options.planner == "torabi";
  planning_config_.simplify.enabled = options.simplify_paths;
  if (!view_order_from_name(options.view_order, &planning_config_.path_search.order))
    throw InputError("--view-order", "--view-order", "expected \"travel\" or \"paper\", got \"" +
                                             options.view_order + "\"");
  if (options.exploration == "paper") {
    planning_config_ = with_paper_exploration(planning_config_);
  } else if (options.exploration != "aimed") {
    throw InputError("--exploration", "--exploration",
                     "expected \"aimed\" or \"paper\", got \"" + options.exploration + "\"");
  }
  if (options.targets != "boundary" && options.targets != "paper")
    throw InputError("--targets", "--targets",
                     "expected \"boundary\" or \"paper\", got \"" + options.targets + "\"");
  loop_ = std::make_unique<ScanLoop>(
      scene, executor_, *dataset_,
      ScanLoopConfig{.planning = planning_config_, .first_index = recorded_scans_,
                     .tolerance_rad = tolerance_rad_, .pose_sigma = pose_sigma_,
                     .refine_poses = options.refine_poses,
                     .boundary_targets = options.targets == "boundary",
                     .serial_stages = options.serial_stages},
      Parallelism{options.threads});

  report_.scene = scene.name;
  report_.planner = options.planner;
  report_.baseline = options.baseline;
  report_.targets_rule = options.targets;
  report_.seed = options.seed;
  if (options.planner == "torabi") {
    report_.min_view_fraction = options.min_view_fraction;
    report_.second_tier_fraction = options.second_tier_fraction;
  }
  // The robot starts with a small free region around its home configuration (section 4.3):
  // the voxels its own body fills, with the planners' safety margin. A resumed run assumes the
  // region around the configuration of its initial scan.
  robot_ = RobotState{executor_.reported_configuration(), -1};
  const JointVector home_rad = replay_ ? resumed_->scans[0].joint_rad : robot_.q_rad;
  Perception& perception = loop_->perception();
  perception.assume_body_free(
      scene.robot, scene.scanner.X_FS,
      home_region_configs(scene.robot, home_rad, planning_config_.home_region_arm_rad,
                          planning_config_.home_region_wrist_rad),
      planning_config_.margin_m);
  perception.assume_free(base_region_bodies(scene.robot, scene.scanner.X_FS,
                                            planning_config_.base_region_upper_arm_m),
                         planning_config_.margin_m);
}

ProgressState ScanRun::progress_state(int iteration, std::string phase, std::size_t targets,
                                      std::string detail) const {
  ProgressState state;
  state.iteration = iteration;
  state.phase = std::move(phase);
  state.targets = static_cast<int>(targets);
  if (!report_.scans.empty()) state.coverage = report_.scans.back().coverage;
  state.detail = std::move(detail);
  return state;
}

void ScanRun::start() {
  if (replay_) {
    replay_recorded_scans(*resumed_, *loop_, truth_.evaluator(), empty_scans_, trace_, report_);
    report_.resumed_scans = recorded_scans_;
    // Their compute is that of the re-processing (no planning was redone for them).
    for (const ScanRecord& replayed : report_.scans)
      report_.compute_ms.push_back(iteration_compute_ms(replayed.stage_ms));
    progress_.step(progress_state(recorded_scans_ - 1, "resumed", report_.scans.back().targets,
                                  "resumed after " + std::to_string(recorded_scans_) +
                                      " recorded scan(s)"));
    return;
  }
  if (options_.resume) report_.resumed_scans = 0;
  // The initial scan, at the home configuration (an empty path: the arm does not move).
  const RunResult run = loop_->iterate(/*initial=*/true, robot_);
  report_.scans.push_back(*take_entry(run, ScanKind::kInitial));
  report_.compute_ms.push_back(compute_wall_ms(run));
  progress_.step(progress_state(0, "initial", report_.scans.back().targets,
                                "the initial scan, at the home configuration"));
}

bool ScanRun::next() {
  if (stopped_by_fault()) return false;
  const Perception& perception = loop_->perception();
  const std::size_t targets = loop_->active_targets();
  const std::size_t given_up = perception.targets().size() - targets;
  // No target because nothing of the object has been seen is not completion: the planners may
  // still find an exploration view that looks into the box.
  const bool seen = perception.model().size() > 0;
  const auto complete_targets = static_cast<std::size_t>(std::max(0, options_.complete_targets));
  if (targets <= complete_targets && seen) {
    end(Termination::kComplete,
        (targets == 0 ? std::string("no target is left to plan for")
                      : std::to_string(targets) + " targets are left to plan for (at most " +
                            std::to_string(complete_targets) + ", --complete-targets)") +
            (given_up == 0 ? std::string()
                           : ", besides " + std::to_string(given_up) +
                                 " that the views aimed at them could not see"));
    return false;
  }
  std::string stopped;
  if (modeling_stopped_paying(
          report_.scans,
          ModelingStopRule{options_.modeling_stop_scans.value_or(0),
                           options_.modeling_stop_fraction},
          &stopped)) {
    end(Termination::kNoProgress, stopped);
    return false;
  }
  if (static_cast<int>(report_.scans.size()) >= options_.max_scans) {
    end(Termination::kMaxScans, "took --max-scans " + std::to_string(options_.max_scans) +
                                    " scans with " + std::to_string(targets) + " targets left");
    return false;
  }
  robot_.q_rad = executor_.reported_configuration();
  const int iteration = static_cast<int>(report_.scans.size());
  progress_.status(progress_state(iteration, "planning", targets, ""));
  const RunResult run = loop_->iterate(/*initial=*/false, robot_);
  const NextView& next = loop_->next_view();
  if (next.last_realised_gain && !report_.scans.empty() &&
      report_.scans.back().kind == ScanKind::kExploration)
    report_.scans.back().exploration_realised_gain = next.last_realised_gain;
  if (ran_stage(run, stage_name::kRoadmapUpdate)) {
    double roadmap_ms = 0;
    for (const StageTiming& t : run.timings)
      if (t.name == stage_name::kRoadmapUpdate || t.name == stage_name::kRoadmapGoals ||
          t.name == stage_name::kSecondTierRoadmapUpdate)
        roadmap_ms += t.wall_ms;
    report_.roadmap_ms.push_back(roadmap_ms);
    report_.roadmap_phases.push_back(loop_->roadmap().phases);
  }
  if (next.plan.kind == PlanKind::kNone) {
    end(Termination::kNoProgress,
        seen ? next.plan.detail
             : "no point of the object box has been seen (it is hidden or out of the "
               "scanner's reach): " + next.plan.detail);
    if (!report_.scans.empty())
      trace_.add_run(run, iteration, "planning", report_.scans.back().stage_ms);
    return false;
  }
  const bool modeling = next.plan.kind == PlanKind::kModeling;
  std::optional<ScanRecord> taken =
      take_entry(run, modeling ? ScanKind::kModeling : ScanKind::kExploration);
  if (!taken) {
    // The plan met the true scene (the map was wrong somewhere), or the arm is not where it
    // was sent: stop rather than plan from there.
    end(Termination::kNoProgress, "the motion to scan " + std::to_string(iteration) +
                                      " failed: " + report_.faults.back().detail);
    return false;
  }
  ScanRecord& entry = *taken;
  if (modeling) {
    const ViewCandidates& views = loop_->views();
    if (views.scores.empty())
      entry.view_votes = static_cast<int>(next.plan.votes);
    else
      entry.view_gain = views.scores[static_cast<std::size_t>(next.plan.view)];
    entry.view_targets = static_cast<int>(targets);
    entry.view_tier = next.part_tier ? 3 : next.second_tier ? 2 : 1;
  } else {
    entry.exploration_gain = next.plan.gain;
  }
  entry.why = next.plan.detail;
  // The robot now stands on the goal node (within its joint noise), or, after an aimed
  // exploration view (no goal node), at the end of a wrist motion from via_node.
  robot_.node = next.plan.goal_node;
  robot_.via_node = next.plan.goal_node < 0 ? next.plan.via_node : -1;
  report_.compute_ms.push_back(compute_wall_ms(run));
  report_.scans.push_back(std::move(entry));
  progress_.step(progress_state(iteration, to_string(report_.scans.back().kind),
                                report_.scans.back().targets, next.plan.detail));
  return true;
}

std::optional<ScanRecord> ScanRun::take_entry(const RunResult& run, ScanKind kind) {
  const int index = static_cast<int>(report_.scans.size());
  const char* phase = to_string(kind);
  trace_.set_iteration_phase(index, phase);
  const std::vector<JointVector>& path = loop_->path().waypoints_rad;
  if (run_executor_.path_safety) run_executor_.path_safety->add(path);
  const MotionResult& motion = loop_->motion();
  if (!motion) {
    trace_.add_run(run, index, phase);
    report_.faults.push_back({"motion_failed", index, "stopped", motion.message});
    return std::nullopt;
  }
  if (!path.empty()) {
    FaultRecord off = check_reached(path.back(), motion.reported_rad, tolerance_rad_, index);
    if (!off.kind.empty()) {
      trace_.add_run(run, index, phase);
      report_.faults.push_back(std::move(off));
      return std::nullopt;
    }
  }
  const Scan& taken = loop_->taken();
  ScanRecord entry;
  entry.index = taken.index;
  entry.kind = kind;
  entry.joint_rad = taken.joint_rad;
  entry.X_WS = taken.X_WS;
  entry.path_length_rad = motion.path_length_rad;
  entry.motion_s = motion.duration_s;
  entry.scan_s = taken.duration_s;
  trace_.add_run(run, index, phase, entry.stage_ms);
  const Perception& perception = loop_->perception();
  perception.describe(&entry);
  // The pose errors against the truth: not in a resumed run, whose replayed scans have no
  // truth to compare with.
  truth_.observe(taken.X_WS, perception, !replay_, &entry, &report_.scans);
  if (std::optional<FaultRecord> fault = empty_scans_.observe(taken.image, entry.index))
    report_.faults.push_back(std::move(*fault));
  // The arm moved between the end of the motion and the scan. The scan is kept (recorded and
  // perceived with the pose the arm reported with it), but the arm is not where the planners
  // sent it: stop.
  if (FaultRecord drift = check_reached(motion.reported_rad, taken.joint_rad, tolerance_rad_, index,
                                        "with scan " + std::to_string(index) +
                                            " than where its motion ended");
      !drift.kind.empty())
    report_.faults.push_back(std::move(drift));
  return entry;
}

bool ScanRun::stopped_by_fault() {
  if (report_.faults.empty() || report_.faults.back().action != "stopped" ||
      report_.faults.back().scan != static_cast<int>(report_.scans.size()) - 1)
    return false;
  end(Termination::kNoProgress, report_.faults.back().detail);
  return true;
}

void ScanRun::finish() {
  const SimSafety safety = run_executor_.safety();
  report_.safety.collisions = safety.collisions;
  report_.safety.min_clearance_m = safety.min_clearance_m;
  report_.checked_configurations = safety.checked_configurations;
  diagnose_open_parts();
  progress_.finish();
  const RunResult meshed = loop_->mesh();
  write_run_outputs(out_dir_, loop_->perception(), meshed, started_, trace_, report_,
                    {.object_bbox = scene_.object_bbox, .robot = &scene_.robot,
                     .scanner = &scene_.scanner, .world = truth_.world(),
                     .parallelism = Parallelism{options_.threads}});
}

void ScanRun::diagnose_open_parts() {
  const auto started = Clock::now();
  const Perception& perception = loop_->perception();
  const TargetSet& targets = perception.targets();
  const OpenPartConfig config;
  OpenParts open = group_targets(targets, planning_config_.max_attempts, config);
  // Where the robot stands: the last scan's reported joints (robot_ holds the node).
  RobotState robot = robot_;
  if (!report_.scans.empty()) robot.q_rad = report_.scans.back().joint_rad;
  for (OpenPart& part : open.parts) {
    part.views = loop_->views_of(targets.subset(part.members), robot);
    part.reason = open_reason(part.views, part.members.size(), part.given_up);
  }
  if (ModelEvaluator* evaluator = truth_.evaluator()) {
    const Evaluation e = evaluator->evaluate(perception.model());
    Eigen::Matrix3Xd p_W, normal_W;
    evaluator->uncovered(&p_W, &normal_W);
    tie_uncovered(p_W, normal_W, e.observable_samples, targets, config, &open);
  }
  open.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - started).count();
  report_.open_parts = std::move(open);
}

bool ScanRun::finish_after(const StageError& error) {
  try {
    std::rethrow_if_nested(error);
  } catch (const ExecutorError& cause) {
    end(Termination::kNoProgress, std::string("the external executor failed: ") + cause.what());
    report_.faults.push_back({fault_kind(cause.reason()), static_cast<int>(report_.scans.size()),
                              "stopped", cause.what()});
    finish();
    return true;
  } catch (...) {
  }
  return false;
}

// `options` with the baseline's settings applied when options.baseline, and
// modeling_stop_scans given its planner's value where it was not given.
ScanOptions effective_options(const ScanOptions& options) {
  ScanOptions out = options;
  if (options.baseline) {
    out.exploration = "paper";
    out.view_order = "paper";
    out.simplify_paths = false;
    out.modeling_stop_scans = 0;
    out.targets = "paper";
  }
  if (!out.modeling_stop_scans) out.modeling_stop_scans = out.planner == "torabi" ? 4 : 0;
  return out;
}

}  // namespace

RunReport run_scan(const ScanOptions& given) {
  const ScanOptions options = effective_options(given);
  const auto started = Clock::now();
  const Scene scene = load_scene(options.scene_file);
  check_scan_options(options, scene);
  ScanRun run(options, scene, started);
  try {
    run.start();
    while (run.next()) {
    }
  } catch (const StageError& e) {
    // A driver that failed (inside the move or scan stage): keep what was learnt so far, then
    // report the failure (exit 1). Anything else is not the executor's and goes on up.
    run.finish_after(e);
    throw;
  }
  run.finish();
  return run.report();
}

}  // namespace insitu
