#pragma once
/// @file
/// The buffers of an iteration, declared once: each one's name (what stages declare in reads()
/// and writes(), and what pipeline/dag.h orders them by) and its type (what BufferStore hands
/// out for it). A stage names a buffer only through these keys; one whose name is configurable
/// takes a BufferKey (the *StageBuffers structs, ViewPlannerStage's targets).
///
/// The types are declared forward here: a key needs only its type's name, and some of the
/// headers that define them (stages/register.h, stages/mesh_reconstruction.h, ...) include this
/// one for their default keys. Who reads what is in each stage's header and in the README's
/// table of stages.

#include "stages/stage.h"

namespace insitu {

class PointSet;
class TargetSet;
class VoxelGrid;
struct IterationInput;
struct MeshResult;
struct MotionResult;
struct NextView;
struct Plan;
struct PlannedPath;
struct RecordedScans;
struct Roadmap;
struct RobotState;
struct Scan;
struct ScanOrigin;
struct ScanPoses;
struct ScanRegistration;
struct SecondTier;
struct PartTier;
struct ViewCandidates;
struct ViewConfigSet;
struct VisitedViews;

namespace buffer {

// The loop's inputs to an iteration (pipeline/scan_loop.h sets them before each run).
/// Whether this is the initial iteration (no planning, no motion). Set by the loop.
inline constexpr BufferKey<IterationInput> kIteration{"iteration"};
/// The robot's reported joint angles and its roadmap node. Set by the loop.
inline constexpr BufferKey<RobotState> kRobotState{"robot_state"};

// The planners (pipeline/planning.h).
/// The modeling NBV's ranked viewpoints. Written by nbv; second_tier ranks them again.
inline constexpr BufferKey<ViewCandidates> kViews{"views"};
/// IK solutions of the candidate views and their status against the map. Written by
/// view_configs and second_tier_view_configs.
inline constexpr BufferKey<ViewConfigSet> kViewConfigs{"view_configs"};
/// The SBIC-PRM roadmap, kept across iterations. Written by roadmap_update, roadmap_goals and
/// second_tier_roadmap_update.
inline constexpr BufferKey<Roadmap> kRoadmap{"roadmap"};
/// The modeling plan: the best candidate view the robot can reach and the path to it.
/// Written by path_search, second_tier_path_search and part_tier.
inline constexpr BufferKey<Plan> kPlan{"plan"};
/// The exploration plan. Written by explore.
inline constexpr BufferKey<Plan> kExploration{"exploration"};
/// Whether the second tier applies in this iteration. Written by second_tier.
inline constexpr BufferKey<SecondTier> kSecondTier{"second_tier"};
/// Whether the part tier planned the view. Written by part_tier.
inline constexpr BufferKey<PartTier> kPartTier{"part_tier"};
/// The iteration's choice among the plans. Written by next_view.
inline constexpr BufferKey<NextView> kNextView{"next_view"};
/// The path the arm is to execute (or stop). Written by next_view; simplify shortens it.
inline constexpr BufferKey<PlannedPath> kPath{"path"};
/// Why the next scan is taken (initial, modeling view, exploration). Written by next_view, and
/// by the loop when it replays recorded scans.
inline constexpr BufferKey<ScanOrigin> kScanOrigin{"scan_origin"};

// The executor and the dataset (stages/executor_stages.h, stages/record_stage.h).
/// How the motion went. Written by move.
inline constexpr BufferKey<MotionResult> kMotion{"motion"};
/// The scan as the executor gave it. Written by scan, and by the loop when it replays.
inline constexpr BufferKey<Scan> kTaken{"taken"};
/// How many scans the dataset holds. Written by record.
inline constexpr BufferKey<RecordedScans> kRecorded{"recorded"};

// Perception (pipeline/perception.h).
/// The scan as recorded in the dataset, what perception works on. Written by scan, or set by
/// Perception::add and by the loop when it replays.
inline constexpr BufferKey<Scan> kScan{"scan"};
/// The scan's object points in W through the reported X_WS. Written by ingest.
inline constexpr BufferKey<PointSet> kScanPoints{"scan_points"};
/// The scan registered to the model: result and X_WS. Written by register.
inline constexpr BufferKey<ScanRegistration> kRegistration{"registration"};
/// scan_points moved by the registration's correction. Written by register.
inline constexpr BufferKey<PointSet> kRegisteredPoints{"registered_points"};
/// The registration with the multi-view refined X_WS (--refine-poses). Written by refine.
inline constexpr BufferKey<ScanRegistration> kRefined{"refined"};
/// Every view's refined pose (--refine-poses). Written by refine.
inline constexpr BufferKey<ScanPoses> kScanPoses{"scan_poses"};
/// The workspace's occupancy map, kept across scans. Written by map_update.
inline constexpr BufferKey<VoxelGrid> kMap{"map"};
/// The object model in W, with normals and counts, kept across scans. Written by integrate.
inline constexpr BufferKey<PointSet> kModel{"model"};
/// The target patches, kept across scans. Written by targets; attempts counts their attempts.
inline constexpr BufferKey<TargetSet> kTargets{"targets"};
/// The targets the NBV still aims at (fewer attempts than the limit). Written by attempts.
inline constexpr BufferKey<TargetSet> kActiveTargets{"active_targets"};
/// The viewpoints already scanned from. Written by attempts.
inline constexpr BufferKey<VisitedViews> kVisitedViews{"visited_views"};
/// The mesh of the model (after the last iteration). Written by mesh.
inline constexpr BufferKey<MeshResult> kMesh{"mesh"};

}  // namespace buffer
}  // namespace insitu
