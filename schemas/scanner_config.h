#pragma once
/// @file
/// The range scanner's parameters (scene file "scanner", dataset.json "scanner").

#include "schemas/pose.h"

namespace insitu {

/// Defaults are those of contract §2 and of schemas/scene.schema.json (a test checks they agree).
struct ScannerConfig {
  int width = 256;                          ///< pixels per row
  int height = 256;                         ///< rows
  double fov_rad = deg_to_rad(45.0);        ///< apex angle of the field-of-view cone / square
  double min_range_m = 0.05;                ///< nearer returns are no-returns
  double max_range_m = 3.0;                 ///< farther: beyond range (free up to it)
  double noise_sigma_m = 0.001;             ///< Gaussian range noise
  double breakdown_angle_rad = deg_to_rad(70.0);  ///< max incidence angle to the surface normal
  Pose X_FS = Pose::Identity();             ///< scanner frame S in the robot flange frame F ("mount")
  /// How long one range image takes, seconds: the arm stands still meanwhile (scene only; a
  /// dataset records each scan's own time instead).
  double scan_time_s = 1.0;
};

}  // namespace insitu
