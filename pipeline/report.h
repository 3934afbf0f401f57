#pragma once
/// @file
/// report.json (contract §4): what a run did, scan by scan.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/open_parts.h"
#include "pipeline/stations.h"
#include "stages/register.h"
#include "schemas/pose.h"
#include "schemas/robot_config.h"
#include "stages/planning_buffers.h"

namespace insitu {

enum class ScanKind { kInitial, kModeling, kExploration };
enum class Termination { kComplete, kNoProgress, kMaxScans };

const char* to_string(ScanKind kind);
const char* to_string(Termination termination);

struct ScanRecord {
  int index = 0;
  ScanKind kind = ScanKind::kInitial;
  JointVector joint_rad{};             ///< as reported by the robot
  Pose X_WS = Pose::Identity();        ///< scanner pose as reported by the robot
  /// The scanner pose the model holds this scan's points at: the registered one (the reported
  /// one where registration kept it), and with --refine-poses the pose as refined at the end
  /// of the run.
  Pose model_X_WS = Pose::Identity();
  double path_length_rad = 0.0;        ///< joint-space length of the path to this view
  /// Robot time: how long the motion to this view and the scan took, seconds (kernels/
  /// joint_trajectory.h, the scanner's scan_time_s). Unknown for a dataset that does not say.
  std::optional<double> motion_s, scan_s;
  int targets = 0;                     ///< target patches after this scan
  int boundary_targets = 0;            ///< of those, on the model's open boundary
  int model_points = 0;                ///< object model size after this scan
  std::optional<double> coverage;      ///< where the scene has ground truth
  std::string registration;            ///< RegisterStatus of the scan ("" where not registered)
  /// Where the simulator knows the truth: how far the pose the model used for this scan (the
  /// registered one, or the reported one where registration kept it) is from the true pose,
  /// relative to the initial scan, whose reported pose defines the model's frame. Translation is
  /// measured at the object box's centre, so it is how far this scan's part of the model is
  /// displaced; rotation is the angle of the relative rotation.
  struct PoseError {
    double object_m = 0.0;
    double rotation_rad = 0.0;
  };
  std::optional<PoseError> reported_error;      ///< the robot's reported pose
  /// The pose its points were first integrated with: after registration and the multi-view
  /// refinement of its own step.
  std::optional<PoseError> registration_error;
  /// The pose at the end of the run, after the last multi-view refinement: the one the written
  /// model holds its points at. Only for the scans that took part in the refinement.
  std::optional<PoseError> final_error;
  /// Why this view was chosen: for a modeling scan, the target patches its viewpoint was voted
  /// for by (and the target count at the time) or view_gain; for an exploration scan, its expected gain.
  std::optional<int> view_votes;
  std::optional<int> view_targets;
  /// For a modeling scan: 1 if its viewpoint cleared the paper's 15% rule, 2 if it came from the
  /// second tier (PlanningConfig::fallback_min_fraction).
  std::optional<int> view_tier;
  /// For a modeling scan of a planner that ranks by a score (the volumetric gains), the chosen
  /// view's score instead of view_votes.
  std::optional<double> view_gain;
  std::optional<double> exploration_gain;
  /// For an exploration scan: the same weighted sum over the voxels it listed that its scan
  /// did observe (no longer unknown), measured at the next planning iteration (absent when the
  /// run ended before one).
  std::optional<double> exploration_realised_gain;
  /// Why this view was chosen, in words (the planner's sentence; empty for the initial scan and
  /// for a replayed one).
  std::string why;
  std::map<std::string, double> stage_ms;  ///< contract §4 stage names
  /// The base station the scan was taken from (0: the scene's base; README "Base stations").
  int station = 0;
};

/// One base station the run stood at (report.json "stations"): the scene's base (station 0)
/// and each station it moved to, in order.
struct StationRecord {
  int station = 0;      ///< 0: the scene's robot.base; k: its robot.stations.bases[k - 1]
  int first_scan = 0;   ///< the index of the first scan taken there
  int scans = 0;        ///< scans taken there
  /// Why the run left the station before and picked this one (empty for station 0).
  std::string why;
  /// The stations judged when this one was picked, with what a free view there would see.
  std::vector<StationJudgement> judged;
  Pose X_WB_requested = Pose::Identity();  ///< the scene's pose of it
  Pose X_WB_reported = Pose::Identity();   ///< where the executor said the base stands
  Pose X_WB_estimated = Pose::Identity();  ///< after the first scan's registration
  std::optional<Pose> X_WB_true;           ///< where the simulator put it
  /// The first scan's registration over the placement bound (stations after the first).
  std::optional<StationSearch> registration;
  /// That scan's registration error at the object (ScanRecord::registration_error), where the
  /// simulator knows the truth.
  std::optional<ScanRecord::PoseError> registration_error;
  double return_path_rad = 0;  ///< the arm's way back to its home configuration before
  double return_motion_s = 0;
  double relocation_s = 0;     ///< the cart's move
};

/// Measured against the true scene along every executed path.
struct SafetyReport {
  int collisions = 0;               ///< interpolated configurations in contact
  double min_clearance_m = 0.0;     ///< smallest distance from the arm to the true scene
};

/// A fault of the executor or of its data, and what the run did about it (report.json
/// "faults"). `kind` is one of: "executor_spawn", "executor_exited", "executor_timeout",
/// "executor_malformed", "executor_failure" (ExecutorError's reasons), "motion_failed" (the
/// executor did not reach the planned view), "configuration_mismatch" (the arm reported a
/// configuration other than the one commanded after a motion, or with a scan other than where
/// its motion ended, beyond --executor-tolerance-deg),
/// "empty_scan" (not one pixel with a return or a free ray), "resume_configuration" (a resumed
/// run found the arm elsewhere than the dataset's last scan). `action` is "stopped" (the run
/// ended there, planning nothing more) or "continued" (the run went on from the configuration
/// the arm reported).
struct FaultRecord {
  std::string kind;
  int scan = -1;          ///< the scan it concerns (the one being taken, or the last taken)
  std::string action;     ///< "stopped" or "continued"
  std::string detail;     ///< a sentence
};

struct RunReport {
  std::string scene;
  std::string planner;
  std::uint64_t seed = 0;
  /// `scan`'s --min-view-fraction and --second-tier-fraction (the 15% rule and its second
  /// tier), for the torabi planner; none for the other planners and for `process`.
  std::optional<double> min_view_fraction, second_tier_fraction;
  /// `scan --baseline` (pipeline/scan_run.h): report.json's "baseline": true; absent otherwise.
  bool baseline = false;
  /// Which targets the run planned for: "boundary" (Algorithm 1's and the model's open
  /// boundary's) or "paper" (Algorithm 1's alone); report.json's "targets_rule".
  std::string targets_rule = "boundary";
  /// What the run left open, and why (pipeline/open_parts.h): report.json's "open_parts";
  /// `scan` only.
  std::optional<OpenParts> open_parts;
  /// The base stations stood at, when the scene allows others (robot.stations): report.json's
  /// "stations", and why the run moved no further ("stations_detail").
  std::vector<StationRecord> stations;
  std::string stations_detail;
  Termination termination = Termination::kNoProgress;
  std::string termination_detail;   ///< a sentence saying why the run ended
  std::vector<ScanRecord> scans;
  SafetyReport safety;
  int checked_configurations = 0;   ///< how many configurations the safety figures rest on
  double wall_s = 0.0;
  /// Per-iteration compute, ms: the iteration's wall time but for its scan and move stages (a
  /// replayed scan: the sum of its re-processing stages' times); one entry per iteration, for
  /// the report's compute summary.
  std::vector<double> compute_ms;
  /// The roadmap's wall time, ms, one entry per planning iteration: its stages roadmap_update,
  /// roadmap_goals and (when it ran) second_tier_roadmap_update together. The first is the
  /// roadmap's build, the rest its incremental updates (each with the goal nodes and bridge
  /// samples of its iteration). Summarised in totals.roadmap.
  std::vector<double> roadmap_ms;
  /// The same iterations' split of that time (the first: the build).
  std::vector<RoadmapPhases> roadmap_phases;
  std::vector<FaultRecord> faults;
  /// `scan --resume`: how many scans of the killed run's dataset were re-processed before the
  /// run planned on (the first entries of `scans`); absent from report.json for a fresh run.
  std::optional<int> resumed_scans;
};

/// The run's robot time: the sums of its scans' motion_s and scan_s. Known (`timed`) only when
/// every scan says both (a dataset recorded before robot time does not).
struct RobotTime {
  bool timed = false;
  double motion_s = 0.0, scan_s = 0.0;
};
RobotTime robot_time(const std::vector<ScanRecord>& scans);

nlohmann::ordered_json to_json(const RunReport& report);

/// Writes report.json atomically (schemas/atomic_file.h).
void write_report(const std::filesystem::path& file, const RunReport& report);

}  // namespace insitu
