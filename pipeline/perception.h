#pragma once
/// @file
/// Perception: what every scan goes through, in `scan` and in `process` alike, so a dataset
/// recorded by `scan` and re-played by `process` gives the same model.
///
/// Per scan, one DAG run (input: scan; the model, map and targets carried from scan to scan):
///   ingest -> register [-> refine] -> (map_update || integrate || surface_scans) -> targets
/// Registration reads the model as it was before this scan; integrate updates it afterwards.
/// And, when asked, mesh (input: model) beside surface (input: the scans that joined the model).

#include <set>
#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "kernels/arm_geometry.h"
#include "kernels/parallel.h"
#include "pipeline/dag.h"
#include "pipeline/report.h"
#include "pipeline/scheduler.h"
#include "schemas/point_set.h"
#include "schemas/pose_sigma.h"
#include "schemas/scan.h"
#include "schemas/scene.h"
#include "schemas/target_set.h"
#include "schemas/voxel_grid.h"
#include "stages/surface.h"
#include "stages/buffer_keys.h"
#include "stages/ingest.h"
#include "stages/integrate.h"
#include "stages/map_update.h"
#include "stages/mesh_reconstruction.h"
#include "stages/multiview_refine.h"
#include "stages/register.h"
#include "stages/stage.h"
#include "stages/targets.h"

namespace insitu {

/// What the perception of one scan did.
struct PerceptionStep {
  RegisterResult registration;
  RunResult run;  ///< the DAG run, for stage_ms and the trace
};

/// The registration config Perception uses: RegisterConfig's defaults, with the largest trusted
/// correction narrowed to kCorrectionSigmas * sqrt(2) * pose_sigma where that is known (sqrt 2:
/// the new scan's pose error and that of the model part it lands on add up). A correction that
/// large is not noise of the joints but a wrong minimum, which on a near-symmetric object (the
/// mug's rotation about its axis) registration can settle in.
RegisterConfig perception_register_config(const std::optional<PoseSigma>& pose_sigma);

class Perception {
 public:
  /// `robot`, when given, keeps the arm's own body out of the map (a recorded dataset has no
  /// robot model: then every return is mapped). `pose_sigma`, when given, is how far off the
  /// reported scanner poses may be: a registration correction beyond
  /// perception_register_config() of it is implausible and the reported pose is kept.
  /// `refine_poses` adds the multi-view refinement (stage "refine", stages/multiview_refine.h)
  /// after registration: every scan's pose is re-estimated with all the others after each
  /// scan, and the model is integrated again when earlier poses move.
  /// `boundary_targets` adds the targets on the model's open boundary to Algorithm 1's
  /// (TargetConfig::boundary_targets, stages/targets.h step 6); false: the paper's targets.
  /// `buffers`, when given, is the store of a larger graph the perception stages are part of
  /// (pipeline/scan_loop.h; it must outlive this); otherwise Perception keeps its own.
  Perception(const ScannerConfig& scanner, const WorkspaceConfig& workspace,
             const Aabb& object_bbox, const RobotConfig* robot, Parallelism parallelism,
             std::optional<PoseSigma> pose_sigma = std::nullopt, bool refine_poses = false,
             bool boundary_targets = true, BufferStore* buffers = nullptr);

  /// The perception stages, in program order (the file comment); they read "scan".
  std::vector<Stage*> stages();
  /// What they read from before a scan (graph inputs): the scan, and the model and targets
  /// carried from scan to scan.
  static std::vector<std::string> carried_buffers() {
    return buffer_names(buffer::kScan, buffer::kModel, buffer::kTargets);
  }

  /// Registers `scan` to the model, then updates the map, the model and the targets: one run of
  /// stages() on this perception's own scheduler.
  PerceptionStep add(const Scan& scan);
  /// Fills a scan's report entry from the last scan perceived: registration status, targets,
  /// model size.
  void describe(ScanRecord* record) const;
  /// Marks the unknown voxels the arm's body meets at each of q_rad (capsules inflated by margin_m) as
  /// free: the paper's small initial free region around the home configuration (section 4.3),
  /// true because the arm stands there. Returns how many voxels changed.
  std::size_t assume_body_free(const RobotConfig& robot, const Pose& X_FS,
                               const std::vector<JointVector>& q_rad, double margin_m);
  /// The same for bodies given as capsule sets (kNumArmCapsules each, ArmCapsule order; a
  /// capsule with radius + margin < 0 is empty).
  std::size_t assume_free(const std::vector<std::array<Capsule, kNumArmCapsules>>& bodies,
                          double margin_m);
  /// The arm's base now stands at X_WB (another station): where the map's body filter puts it.
  void set_robot_base(const Pose& X_WB) { map_update_.set_robot_base(X_WB); }
  /// Meshes the current model (the "mesh" stage) and, beside it, fuses the surface of every
  /// scan that joined the model, at the pose the model holds it at now (the "surface" stage),
  /// on this perception's own scheduler.
  RunResult mesh();
  /// The stages of mesh(), "mesh" (reads model, writes mesh) and "surface" (reads
  /// surface_scans, writes surface), for a larger graph's store; run them after
  /// update_surface_poses().
  std::vector<Stage*> final_stages() { return {&mesh_, &surface_}; }
  /// What final_stages() read (graph inputs).
  static std::set<std::string> final_inputs() {
    return {std::string(buffer::kModel.name), std::string(buffer::kSurfaceScans.name)};
  }
  /// Sets each kept scan's pose for the surface to the one the model holds it at now (the
  /// multi-view refinement moves earlier scans; without it nothing changes).
  void update_surface_poses();

  const PointSet& model() const { return buffers_->get(buffer::kModel); }
  const VoxelGrid& map() const { return buffers_->get(buffer::kMap); }
  const TargetSet& targets() const { return buffers_->get(buffer::kTargets); }
  const MeshResult& mesh_result() const { return buffers_->get(buffer::kMesh); }
  /// The fused surface of the last mesh().
  const FusedSurface& surface() const { return buffers_->get(buffer::kSurface); }
  /// The last scan's registration result.
  const RegisterResult& registration() const {
    return buffers_->get(buffer::kRegistration).result;
  }
  /// The last scan's whole registration (with the station search, for a new station's first).
  const ScanRegistration& scan_registration() const {
    return buffers_->get(buffer::kRegistration);
  }
  /// Sets each record's model_X_WS to the pose its scan's points now have in the model (the
  /// multi-view refinement moves earlier scans; without it nothing changes).
  void update_model_poses(std::vector<ScanRecord>* records) const;
  /// The scanner pose registration settled on for the last scan.
  const Pose& registered_X_WS() const {
    return buffers_->get(refine_poses_ ? buffer::kRefined : buffer::kRegistration).X_WS;
  }
  /// The multi-view refinement's views: the scans that saw the object, with their poses as
  /// refined after the last scan. Empty unless refine_poses.
  const MultiViewRefinement& views() const { return refine_.refinement(); }

 private:
  Parallelism parallelism_;
  bool refine_poses_;
  IngestStage ingest_;
  RegisterStage register_;
  MapUpdateStage map_update_;
  IntegrateStage integrate_;
  RefineStage refine_;
  TargetStage targets_;
  MeshStage mesh_;
  SurfaceScanStage surface_scans_;
  SurfaceStage surface_;
  BufferStore own_buffers_;
  BufferStore* buffers_;
  std::unique_ptr<StageGraph> graph_;
  std::unique_ptr<StageGraph> mesh_graph_;
  std::unique_ptr<Scheduler> scheduler_;  ///< made on first use
};

}  // namespace insitu
