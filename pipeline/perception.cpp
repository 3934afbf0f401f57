#include "pipeline/perception.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "kernels/arm_geometry.h"
#include "kernels/arm_map_check.h"

namespace insitu {

RegisterConfig perception_register_config(const std::optional<PoseSigma>& pose_sigma) {
  constexpr double kCorrectionSigmas = 3.0;
  RegisterConfig config;
  if (pose_sigma) {
    const double scale = kCorrectionSigmas * std::sqrt(2.0);
    config.max_correction_deg =
        std::min(config.max_correction_deg, rad_to_deg(scale * pose_sigma->rotation_rad));
    config.max_correction_m = std::min(config.max_correction_m, scale * pose_sigma->translation_m);
  }
  return config;
}

Perception::Perception(const ScannerConfig& scanner, const WorkspaceConfig& workspace,
                       const Aabb& object_bbox, const RobotConfig* robot, Parallelism parallelism,
                       std::optional<PoseSigma> pose_sigma, bool refine_poses,
                       bool boundary_targets, BufferStore* buffers)
    : parallelism_(parallelism),
      refine_poses_(refine_poses),
      ingest_(scanner, object_bbox),
      register_(perception_register_config(pose_sigma), RegisterStageBuffers{}, parallelism),
      map_update_(scanner, robot ? *robot : RobotConfig{},
                  MapUpdateConfig{.filter_robot_body = robot != nullptr}, parallelism,
                  refine_poses ? buffer::kRefined : buffer::kRegistration),
      integrate_(scanner, object_bbox, IntegrateConfig{}, parallelism,
                 refine_poses ? IntegrateStageBuffers{.registration = buffer::kRefined,
                                                      .scan_poses = buffer::kScanPoses}
                              : IntegrateStageBuffers{}),
      refine_(scanner, MultiViewConfig{}, object_bbox, pose_sigma, parallelism),
      targets_(scanner, object_bbox, TargetConfig{.boundary_targets = boundary_targets},
               parallelism,
               TargetStageBuffers{.registration = refine_poses ? buffer::kRefined
                                                               : buffer::kRegistration}),
      mesh_(MeshConfig{}, MeshStageBuffers{}, parallelism),
      surface_scans_(refine_poses ? buffer::kRefined : buffer::kRegistration),
      surface_(scanner, object_bbox, TsdfConfig{}, parallelism),
      buffers_(buffers ? buffers : &own_buffers_) {
  buffers_->emplace(buffer::kScan);
  buffers_->emplace(buffer::kScanPoints);
  PointSet& model = buffers_->emplace(buffer::kModel);
  model.enable_normals();
  model.enable_counts();
  buffers_->emplace(buffer::kRegistration);
  buffers_->emplace(buffer::kRefined);
  buffers_->emplace(buffer::kScanPoses);
  buffers_->emplace(buffer::kRegisteredPoints);
  buffers_->emplace(buffer::kMap, workspace.box, workspace.resolution_m);
  buffers_->emplace(buffer::kTargets);
  buffers_->emplace(buffer::kMesh);
  buffers_->emplace(buffer::kSurfaceScans);
  buffers_->emplace(buffer::kSurface);
  const std::vector<std::string> carried = carried_buffers();
  graph_ = std::make_unique<StageGraph>(stages(),
                                        std::set<std::string>(carried.begin(), carried.end()));
  mesh_graph_ = std::make_unique<StageGraph>(final_stages(), final_inputs());
}

std::vector<Stage*> Perception::stages() {
  // In program order: registration reads the model as it was before this scan (integrate,
  // later, waits for it); the map update and the integration both need only the registered
  // pose and run side by side.
  std::vector<Stage*> out{&ingest_, &register_};
  if (refine_poses_) out.push_back(&refine_);
  out.insert(out.end(), {&map_update_, &integrate_, &targets_, &surface_scans_});
  return out;
}

PerceptionStep Perception::add(const Scan& scan) {
  if (!scheduler_) scheduler_ = std::make_unique<Scheduler>(parallelism_);
  buffers_->get(buffer::kScan) = scan;
  PerceptionStep step;
  step.run = scheduler_->run(*graph_, *buffers_);
  step.registration = registration();
  return step;
}

void Perception::describe(ScanRecord* record) const {
  record->registration = to_string(registration().status);
  record->model_X_WS = registered_X_WS();
  record->targets = static_cast<int>(targets().size());
  record->boundary_targets = static_cast<int>(targets().count(TargetKind::kBoundary));
  record->model_points = static_cast<int>(model().size());
}

void Perception::update_model_poses(std::vector<ScanRecord>* records) const {
  const MultiViewRefinement& views = refine_.refinement();
  for (ScanRecord& record : *records)
    if (const Pose* X_WS = views.pose_of_scan(record.index)) record.model_X_WS = *X_WS;
}

std::size_t Perception::assume_body_free(const RobotConfig& robot, const Pose& X_FS,
                                         const std::vector<JointVector>& q_rad,
                                         double margin_m) {
  std::array<Capsule, kNumArmCapsules> capsules;
  std::size_t changed = 0;
  for (const JointVector& q : q_rad) {
    arm_capsules(robot, X_FS, q, capsules.data());
    changed += free_body_region(&buffers_->get(buffer::kMap), capsules.data(), margin_m);
  }
  return changed;
}

std::size_t Perception::assume_free(
    const std::vector<std::array<Capsule, kNumArmCapsules>>& bodies, double margin_m) {
  std::size_t changed = 0;
  for (const auto& body : bodies)
    changed += free_body_region(&buffers_->get(buffer::kMap), body.data(), margin_m);
  return changed;
}

void Perception::update_surface_poses() {
  for (SurfaceScans::Entry& entry : buffers_->get(buffer::kSurfaceScans).scans)
    if (const Pose* X_WS = refine_.refinement().pose_of_scan(entry.scan_index)) entry.X_WS = *X_WS;
}

RunResult Perception::mesh() {
  if (!scheduler_) scheduler_ = std::make_unique<Scheduler>(parallelism_);
  update_surface_poses();
  return scheduler_->run(*mesh_graph_, *buffers_);
}

}  // namespace insitu
