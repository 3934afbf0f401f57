#pragma once
/// @file
/// Scan: one range image with the configuration and scanner pose the robot reported for it.

#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/robot_config.h"

namespace insitu {

struct Scan {
  int index = 0;                  ///< 0 for the initial scan, then one more each scan
  RangeImage image;               ///< in the scanner frame S
  Pose X_WS = Pose::Identity();   ///< scanner pose in the world, as the robot reported it
  JointVector joint_rad{};        ///< joint angles as the robot reported them
  double duration_s = 0.0;        ///< how long taking it took, seconds (the arm stood still)
};

}  // namespace insitu
