#pragma once
/// @file
/// Executor: what moves the arm and takes scans. The simulator (pipeline/sim) is the built-in
/// implementation; a real arm's driver plugs in behind the same interface.

#include <string>
#include <vector>

#include "schemas/robot_config.h"
#include "schemas/scan.h"

namespace insitu {

struct MotionResult {
  enum class Status { kReached, kFailed };
  Status status = Status::kReached;
  JointVector reported_rad{};   ///< where the robot says it ended up
  double path_length_rad = 0;   ///< sum over segments of the joint-space Euclidean length
  std::string message;          ///< why, when kFailed
  explicit operator bool() const { return status == Status::kReached; }
};

class Executor {
 public:
  virtual ~Executor() = default;
  /// The configuration the robot reports now (with its sensing errors).
  virtual JointVector reported_configuration() = 0;
  /// Moves through `path_rad`, a list of configurations whose first entry is the current one;
  /// consecutive entries are joined by straight lines in joint space.
  virtual MotionResult move(const std::vector<JointVector>& path_rad) = 0;
  /// Takes one range image where the arm stands; `index` is the scan's number in the run.
  virtual Scan scan(int index) = 0;
};

}  // namespace insitu
