#include "stages/executor_stages.h"

#include <stdexcept>

namespace insitu {

void MoveStage::run(BufferStore& buffers) {
  const PlannedPath& path = buffers.get<PlannedPath>("path");
  MotionResult& motion = buffers.get<MotionResult>("motion");
  if (path.waypoints_rad.empty()) {
    motion = MotionResult{};
    motion.reported_rad = executor_->reported_configuration();
    return;
  }
  motion = executor_->move(path.waypoints_rad);
}

void ScanStage::run(BufferStore& buffers) {
  const MotionResult& motion = buffers.get<MotionResult>("motion");
  // Planning from a pose the arm did not reach would corrupt the map: the loop must handle a
  // failed motion before it asks for a scan.
  if (!motion) throw std::runtime_error("no scan after a failed motion: " + motion.message);
  buffers.get<Scan>("scan") = executor_->scan(next_index_++);
}

}  // namespace insitu
