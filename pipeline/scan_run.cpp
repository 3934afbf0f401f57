#include "pipeline/scan_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <system_error>
#include <utility>

#include "kernels/ur_kinematics.h"
#include "pipeline/external_executor.h"
#include "pipeline/faults.h"
#include "pipeline/progress.h"
#include "pipeline/resume.h"
#include "pipeline/run_outputs.h"
#include "pipeline/scan_loop.h"
#include "pipeline/scan_run_parts.h"
#include "pipeline/stations.h"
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

/// The scans a new station may take before the run gives up placing it.
constexpr std::size_t kStationScans = 3;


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
  /// When no view from this station makes progress while targets remain (`why`): moves the
  /// base to the best station not used yet, if one would see enough of them, and takes its
  /// first scan (README "Base stations"). False when the run stays (stations_detail says
  /// why) or the move failed (the run has ended then). `roadmap_current`: the roadmap was
  /// updated since the last scan (planning just ran); `at_home`: the arm stands at its home
  /// configuration already (after a station whose first scans were refused).
  bool move_to_next_station(const std::string& why, bool roadmap_current, bool at_home = false);
  /// Moves the arm along `path_rad` outside the iteration's graph (the way home, the wrist's
  /// turns at a new station), timed like every motion and checked like the planned ones.
  MotionResult move_directly(const std::vector<JointVector>& path_rad) {
    if (run_executor_.path_safety) run_executor_.path_safety->add(path_rad);
    return executor_.move(time_path(path_rad, scene_.robot.scaled_rate_limits()));
  }
  /// The scene with the arm's base at X_WB.
  Scene scene_at(const Pose& X_WB) const {
    Scene s = scene_;
    s.robot.X_WB = X_WB;
    return s;
  }
  /// The free region assumed around the base at scene.robot.X_WB and the arm's home there.
  void assume_free_at(const Scene& scene, const JointVector& home_rad);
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
  /// Base stations: which of robot.stations.bases were used, the home configuration of the
  /// station the arm stands at, and the index of its first scan.
  std::vector<bool> station_used_;
  JointVector station_home_rad_{};
  int station_first_scan_ = 0;
  int station_ = 0;  // the station the arm stands at (0: the scene's base)
  // Robot time of the wrist's turn home after a refused station, for the next one's scan.
  double carried_motion_s_ = 0.0, carried_path_rad_ = 0.0;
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
  assume_free_at(scene, home_rad);
  station_home_rad_ = home_rad;
  station_used_.assign(scene.robot.stations.X_WB.size(), false);
  if (!scene.robot.stations.X_WB.empty()) {
    StationRecord first;
    first.X_WB_requested = first.X_WB_reported = first.X_WB_estimated = scene.robot.X_WB;
    if (run_executor_.sim) first.X_WB_true = scene.robot.X_WB;
    report_.stations.push_back(std::move(first));
  }
}

void ScanRun::assume_free_at(const Scene& scene, const JointVector& home_rad) {
  Perception& perception = loop_->perception();
  perception.assume_body_free(
      scene.robot, scene.scanner.X_FS,
      home_region_configs(scene.robot, home_rad, planning_config_.home_region_arm_rad,
                          planning_config_.home_region_wrist_rad),
      home_region_margin(planning_config_.margin_m, scene.workspace.resolution_m,
                         planning_config_.home_region_dense_cell_m));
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
  // The rule looks at this station's scans alone: those before were taken from another base.
  const std::vector<ScanRecord> here(report_.scans.begin() + station_first_scan_,
                                     report_.scans.end());
  if (modeling_stopped_paying(
          here,
          ModelingStopRule{options_.modeling_stop_scans.value_or(0),
                           options_.modeling_stop_fraction},
          &stopped)) {
    if (static_cast<int>(report_.scans.size()) < options_.max_scans &&
        move_to_next_station(stopped, /*roadmap_current=*/false))
      return true;
    if (report_.termination_detail.empty()) end(Termination::kNoProgress, stopped);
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
    if (!report_.scans.empty())
      trace_.add_run(run, iteration, "planning", report_.scans.back().stage_ms);
    if (seen && move_to_next_station(next.plan.detail, /*roadmap_current=*/true)) return true;
    if (!report_.termination_detail.empty()) return false;  // the move to a station failed
    end(Termination::kNoProgress,
        seen ? next.plan.detail
             : "no point of the object box has been seen (it is hidden or out of the "
               "scanner's reach): " + next.plan.detail);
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
  entry.station = station_;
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

bool ScanRun::move_to_next_station(const std::string& why, bool roadmap_current, bool at_home) {
  const BaseStations& stations = scene_.robot.stations;
  if (stations.X_WB.empty()) return false;
  const std::size_t all_targets = loop_->perception().targets().size();
  // A station is worth the move when a free view there would clear the second tier's bar (a
  // share of all the targets, as the view rule's own fallback asks), and at least one target.
  const auto min_votes = static_cast<std::uint32_t>(std::max<double>(
      1.0, std::ceil(planning_config_.fallback_min_fraction * static_cast<double>(all_targets))));
  std::vector<StationJudgement> judged;
  for (std::size_t i = 0; i < stations.X_WB.size(); ++i)
    if (!station_used_[i])
      judged.push_back({static_cast<int>(i) + 1,
                        loop_->views_from(scene_at(stations.X_WB[i]), station_home_rad_)});
  StationChoice choice = choose_station(std::move(judged), min_votes);
  if (choice.station == 0) {
    report_.stations_detail = choice.detail;
    return false;
  }
  StationRecord record;
  record.station = choice.station;
  record.why = why + "; " + choice.detail;
  record.judged = std::move(choice.judged);
  record.X_WB_requested = stations.X_WB[static_cast<std::size_t>(choice.station - 1)];
  const int index = static_cast<int>(report_.scans.size());

  // The arm back to its home configuration (the cart is moved with the arm folded there).
  const std::vector<JointVector> home_path =
      at_home ? std::vector<JointVector>{}
              : loop_->path_to(station_home_rad_, robot_, /*refresh_roadmap=*/!roadmap_current);
  if (home_path.empty() && !at_home) {
    report_.stations_detail = "station " + std::to_string(choice.station) +
                              " was chosen, but the roadmap holds no path back to the home "
                              "configuration to move the base from";
    return false;
  }
  const MotionResult back = at_home ? MotionResult{} : move_directly(home_path);
  record.return_path_rad = back.path_length_rad;
  record.return_motion_s = back.duration_s;
  if (!back) {
    report_.faults.push_back({"motion_failed", index, "stopped", back.message});
    end(Termination::kNoProgress, "the motion home before the move to station " +
                                      std::to_string(choice.station) + " failed: " + back.message);
    return false;
  }
  const RelocationResult moved = executor_.relocate(record.X_WB_requested);
  record.relocation_s = moved.duration_s;
  if (!moved) {
    report_.stations_detail = "station " + std::to_string(choice.station) +
                              " was chosen, but the base was not moved: " + moved.message;
    robot_ = RobotState{executor_.reported_configuration(), -1};
    return false;
  }
  station_used_[static_cast<std::size_t>(choice.station - 1)] = true;
  record.X_WB_reported = moved.X_WB;
  if (run_executor_.sim) record.X_WB_true = run_executor_.sim->true_base();

  // The station's first scans, registered over the placement bound: from the wrist turns
  // around home whose views see most of the model, until one is placed (pipeline/stations.h).
  const Scene reported = scene_at(moved.X_WB);
  loop_->move_base(reported);
  station_ = choice.station;
  robot_ = RobotState{moved.reported_rad, -1};
  const JointVector home_rad = robot_.q_rad;
  const std::vector<JointVector> views = station_scan_configs(
      reported.robot, scene_.scanner, loop_->perception().model(), home_rad,
      planning_config_.home_region_wrist_rad, kStationScans);
  double before_s = back.duration_s + moved.duration_s + std::exchange(carried_motion_s_, 0.0);
  double before_rad = back.path_length_rad + std::exchange(carried_path_rad_, 0.0);
  const ScanRegistration* registration = nullptr;
  for (const JointVector& q : views) {
    if (max_joint_difference_rad(q, robot_.q_rad) > 0.0) {
      // A turn of the wrist inside the region assumed free around home.
      const MotionResult m = move_directly({robot_.q_rad, q});
      before_s += m.duration_s;
      before_rad += m.path_length_rad;
      if (!m) {
        report_.faults.push_back({"motion_failed", index, "stopped", m.message});
        end(Termination::kNoProgress, "a wrist turn at station " +
                                          std::to_string(choice.station) + " failed: " +
                                          m.message);
        return false;
      }
      robot_ = RobotState{m.reported_rad, -1};
    }
    loop_->set_station(Pose::Identity(),
                       BasePlacement{.station = choice.station,
                                     .X_WB = moved.X_WB,
                                     .error_m = stations.placement_error_m,
                                     .error_rad = stations.placement_error_rad});
    const RunResult run = loop_->iterate(/*initial=*/true, robot_);
    std::optional<ScanRecord> taken = take_entry(run, ScanKind::kInitial);
    if (!taken) {
      end(Termination::kNoProgress, "a first scan at station " +
                                        std::to_string(choice.station) + " failed: " +
                                        report_.faults.back().detail);
      return false;
    }
    taken->motion_s = taken->motion_s.value_or(0.0) + before_s;
    taken->path_length_rad += before_rad;
    before_s = before_rad = 0.0;
    registration = &loop_->perception().scan_registration();
    record.registration = registration->station;
    record.registration_error = taken->registration_error;
    record.first_scan = taken->index;
    taken->why = "a first scan at station " + std::to_string(choice.station) +
                 (registration->refused() ? " (not placed: not integrated)" : "");
    report_.compute_ms.push_back(compute_wall_ms(run));
    report_.scans.push_back(std::move(*taken));
    if (!registration->refused()) break;
  }
  if (!registration || registration->refused()) {
    const std::string refused =
        "the first scans at station " + std::to_string(choice.station) +
        " could not be placed in the model, so they were not integrated: " +
        (registration && registration->station ? registration->station->detail : std::string());
    report_.stations.push_back(std::move(record));
    // The base here is not known well enough to plan from: the wrist turns back to home (inside
    // the region assumed free around it) and the cart goes on to the next station worth it,
    // whose pose is the floor's, not this one's. Without one the run ends, its model untouched.
    if (max_joint_difference_rad(robot_.q_rad, home_rad) > 0.0) {
      const MotionResult m = move_directly({robot_.q_rad, home_rad});
      if (!m) {
        report_.faults.push_back({"motion_failed", index, "stopped", m.message});
        end(Termination::kNoProgress, refused + "; and the wrist's turn home failed: " + m.message);
        return false;
      }
      robot_ = RobotState{m.reported_rad, -1};
      // Robot time: it counts with the next station's first scan.
      carried_motion_s_ += m.duration_s;
      carried_path_rad_ += m.path_length_rad;
    }
    station_home_rad_ = robot_.q_rad;
    if (static_cast<int>(report_.scans.size()) < options_.max_scans &&
        move_to_next_station(refused, /*roadmap_current=*/false, /*at_home=*/true))
      return true;
    if (report_.termination_detail.empty())
      end(Termination::kNoProgress,
          refused + "; the run stops there" +
              (report_.stations_detail.empty() ? std::string()
                                               : " (" + report_.stations_detail + ")"));
    return false;
  }
  // The base as registration found it: the planners, the map's body filter and every later
  // scan's reported pose go through it, and the free region is assumed around it.
  const Pose& X_correction = registration->result.X_correction_W;
  record.X_WB_estimated = X_correction * moved.X_WB;
  const Scene estimated = scene_at(record.X_WB_estimated);
  loop_->move_base(estimated);
  loop_->set_station(X_correction, std::nullopt);
  assume_free_at(estimated, home_rad);
  // Where the arm stands now is where the next move of the base starts from.
  station_home_rad_ = robot_.q_rad;
  station_first_scan_ = record.first_scan;
  report_.stations.push_back(std::move(record));
  progress_.step(progress_state(index, "station", report_.scans.back().targets,
                                report_.scans.back().why));
  return true;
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
  for (StationRecord& station : report_.stations)
    station.scans = static_cast<int>(std::count_if(
        report_.scans.begin(), report_.scans.end(),
        [&](const ScanRecord& s) { return s.station == station.station; }));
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
