#include "stages/executor_stages.h"

#include <cmath>
#include <stdexcept>
#include <utility>

#include "kernels/joint_trajectory.h"
#include "schemas/dataset.h"

namespace insitu {

void MoveStage::run(BufferStore& buffers) {
  const PlannedPath& path = buffers.get(buffer::kPath);
  MotionResult& motion = buffers.get(buffer::kMotion);
  if (path.waypoints_rad.empty()) {
    motion = MotionResult{};
    motion.reported_rad = executor_->reported_configuration();
    return;
  }
  motion = executor_->move(time_path(path.waypoints_rad, limits_));
}

JointTrajectory time_path(std::vector<JointVector> waypoints_rad, const JointRateLimits& limits) {
  JointTrajectory out;
  out.times_s = waypoint_times_s(waypoints_rad, limits);
  out.waypoints_rad = std::move(waypoints_rad);
  return out;
}

bool within_tolerance(const JointVector& expected_rad, const JointVector& reported_rad,
                      double tolerance_rad) {
  for (std::size_t j = 0; j < expected_rad.size(); ++j)
    if (!(std::abs(expected_rad[j] - reported_rad[j]) <= tolerance_rad)) return false;
  return true;
}

bool ScanStage::should_run(const BufferStore& buffers) const {
  const MotionResult& motion = buffers.get(buffer::kMotion);
  const PlannedPath& path = buffers.get(buffer::kPath);
  return motion && (path.waypoints_rad.empty() ||
                    within_tolerance(path.waypoints_rad.back(), motion.reported_rad, tolerance_rad_));
}

void ScanStage::run(BufferStore& buffers) {
  const MotionResult& motion = buffers.get(buffer::kMotion);
  // Planning from a pose the arm did not reach would corrupt the map: the loop must handle a
  // failed motion before it asks for a scan.
  if (!motion) throw std::runtime_error("no scan after a failed motion: " + motion.message);
  Scan& taken = buffers.get(buffer::kTaken);
  taken = executor_->scan(next_index_++);
  if (moved_) taken.X_WS = X_correction_W_ * taken.X_WS;
  taken.placement = std::exchange(placement_, std::nullopt);
  buffers.get(buffer::kScan) = as_recorded(taken, range_scale_m_);
}

}  // namespace insitu
