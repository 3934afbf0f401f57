#include "pipeline/perception.h"

namespace insitu {

Perception::Perception(const ScannerConfig& scanner, const WorkspaceConfig& workspace,
                       const Aabb& object_bbox, const RobotConfig* robot, Parallelism parallelism)
    : ingest_(scanner, object_bbox),
      register_(),
      map_update_(scanner, robot ? *robot : RobotConfig{},
                  MapUpdateConfig{.filter_robot_body = robot != nullptr}, parallelism,
                  "registration"),
      integrate_(scanner, object_bbox, IntegrateConfig{}, parallelism),
      targets_(scanner, object_bbox, TargetConfig{}, parallelism),
      mesh_(MeshConfig{}, MeshStageBuffers{}, parallelism),
      scheduler_(parallelism) {
  buffers_.emplace<Scan>("scan");
  buffers_.emplace<PointSet>("scan_points");
  PointSet& model = buffers_.emplace<PointSet>("model");
  model.enable_normals();
  model.enable_counts();
  buffers_.emplace<ScanRegistration>("registration");
  buffers_.emplace<PointSet>("registered_points");
  buffers_.emplace<VoxelGrid>("map", workspace.box, workspace.resolution_m);
  buffers_.emplace<TargetSet>("targets");
  buffers_.emplace<MeshResult>("mesh");
  register_graph_ = std::make_unique<StageGraph>(std::vector<Stage*>{&ingest_, &register_},
                                                 std::set<std::string>{"scan", "model"});
  update_graph_ = std::make_unique<StageGraph>(
      std::vector<Stage*>{&map_update_, &integrate_, &targets_},
      std::set<std::string>{"scan", "registration"});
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
  record->targets = static_cast<int>(targets().size());
  record->model_points = static_cast<int>(model().size());
}

RunResult Perception::mesh() { return scheduler_.run(*mesh_graph_, buffers_); }

}  // namespace insitu
