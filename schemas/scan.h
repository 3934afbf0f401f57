#pragma once
/// @file
/// Scan: one range image with the configuration and scanner pose the robot reported for it.

#include <optional>

#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/robot_config.h"

namespace insitu {

/// Carried by the first scan after the arm's base was moved to another station
/// (Executor::relocate()): its reported pose went through X_WB, the base as reported, which is
/// off from the true base by where the cart landed, within the bound below, besides the arm's
/// own error. Registration searches that bound (stages/station_registration.h).
struct BasePlacement {
  int station = 1;                ///< 1, 2, ...: the scene's robot.stations.bases entry + 1
  Pose X_WB = Pose::Identity();   ///< the base as reported
  double error_m = 0.0;           ///< per axis, x and y of that base frame
  double error_rad = 0.0;         ///< about its z axis
};

struct Scan {
  int index = 0;                  ///< 0 for the initial scan, then one more each scan
  RangeImage image;               ///< in the scanner frame S
  Pose X_WS = Pose::Identity();   ///< scanner pose in the world, as the robot reported it
  JointVector joint_rad{};        ///< joint angles as the robot reported them
  double duration_s = 0.0;        ///< how long taking it took, seconds (the arm stood still)
  std::optional<BasePlacement> placement;  ///< the first scan at a new base station only
};

}  // namespace insitu
