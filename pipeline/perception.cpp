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
                       std::optional<PoseSigma> pose_sigma, bool refine_poses)
    : scanner_(scanner),
      refine_poses_(refine_poses),
      ingest_(scanner, object_bbox),
      register_(perception_register_config(pose_sigma)),
      map_update_(scanner, robot ? *robot : RobotConfig{},
                  MapUpdateConfig{.filter_robot_body = robot != nullptr}, parallelism,
                  refine_poses ? "refined" : "registration"),
      integrate_(scanner, object_bbox, IntegrateConfig{}, parallelism,
                 refine_poses ? IntegrateStageBuffers{.registration = "refined", .scan_poses = "scan_poses"}
                              : IntegrateStageBuffers{}),
      refine_(scanner, MultiViewConfig{}, object_bbox, pose_sigma, parallelism),
      targets_(scanner, object_bbox, TargetConfig{}, parallelism,
               TargetStageBuffers{.registration = refine_poses ? "refined" : "registration"}),
      mesh_(MeshConfig{}, MeshStageBuffers{}, parallelism),
      scheduler_(parallelism) {
  buffers_.emplace<Scan>("scan");
  buffers_.emplace<PointSet>("scan_points");
  PointSet& model = buffers_.emplace<PointSet>("model");
  model.enable_normals();
  model.enable_counts();
  buffers_.emplace<ScanRegistration>("registration");
  buffers_.emplace<ScanRegistration>("refined");
  buffers_.emplace<ScanPoses>("scan_poses");
  buffers_.emplace<PointSet>("registered_points");
  buffers_.emplace<VoxelGrid>("map", workspace.box, workspace.resolution_m);
  buffers_.emplace<TargetSet>("targets");
  buffers_.emplace<MeshResult>("mesh");
  std::vector<Stage*> registration{&ingest_, &register_};
  std::set<std::string> update_inputs{"scan", "registration"};
  if (refine_poses) {
    registration.push_back(&refine_);
    update_inputs = {"scan", "refined", "scan_poses"};
  }
  register_graph_ = std::make_unique<StageGraph>(std::move(registration),
                                                 std::set<std::string>{"scan", "model"});
  update_graph_ = std::make_unique<StageGraph>(
      std::vector<Stage*>{&map_update_, &integrate_, &targets_}, std::move(update_inputs));
  mesh_graph_ = std::make_unique<StageGraph>(std::vector<Stage*>{&mesh_},
                                             std::set<std::string>{"model"});
}

PerceptionStep Perception::add(const Scan& scan) {
  buffers_.get<Scan>("scan") = scan;
  PerceptionStep step;
  step.runs.push_back(scheduler_.run(*register_graph_, buffers_));
  step.registration = buffers_.get<ScanRegistration>("registration").result;
  step.runs.push_back(scheduler_.run(*update_graph_, buffers_));
  return step;
}

void Perception::describe(const PerceptionStep& step, ScanRecord* record) const {
  record->registration = to_string(step.registration.status);
  record->model_X_WS = registered_X_WS();
  record->targets = static_cast<int>(targets().size());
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
    changed += free_body_region(&buffers_.get<VoxelGrid>("map"), capsules.data(), margin_m);
  }
  return changed;
}

std::size_t Perception::assume_free(
    const std::vector<std::array<Capsule, kNumArmCapsules>>& bodies, double margin_m) {
  std::size_t changed = 0;
  for (const auto& body : bodies)
    changed += free_body_region(&buffers_.get<VoxelGrid>("map"), body.data(), margin_m);
  return changed;
}

std::size_t Perception::count_attempts(const Pose& X_WS, int scan_index) {
  TargetSet& targets = buffers_.get<TargetSet>("targets");
  const Eigen::Vector3d origin_W = X_WS.translation();
  const Eigen::Vector3d axis_W = X_WS.linear().col(2);
  const double cos_half_fov = std::cos(0.5 * scanner_.fov_rad);
  const double cos_breakdown = std::cos(scanner_.breakdown_angle_rad);
  std::size_t counted = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    if (targets.scan_index()[i] == scan_index) continue;
    const auto c = static_cast<Eigen::Index>(i);
    const Eigen::Vector3d to_target = targets.position_W().col(c).cast<double>() - origin_W;
    const double range = to_target.norm();
    if (!(range >= scanner_.min_range_m && range <= scanner_.max_range_m)) continue;
    const Eigen::Vector3d ray = to_target / range;
    if (ray.dot(axis_W) < cos_half_fov) continue;
    if (-ray.dot(targets.normal_W().col(c).cast<double>()) < cos_breakdown) continue;
    std::uint8_t& attempts = targets.mutable_attempts()[i];
    if (attempts < 255) ++attempts;
    ++counted;
  }
  return counted;
}

RunResult Perception::mesh() { return scheduler_.run(*mesh_graph_, buffers_); }

}  // namespace insitu
