#pragma once
/// @file
/// The current pose estimates of earlier scans, by scan index.

#include <vector>

#include <Eigen/Geometry>

#include "schemas/pose.h"

namespace insitu {

/// Scanner poses X_WS of scans, by Scan::index: the multi-view refinement's estimates
/// (stages/multiview_refine.h), which can move after the scan was integrated.
struct ScanPoses {
  std::vector<int> scan_index;  ///< ascending
  std::vector<Pose> X_WS;       ///< X_WS[k] is scan scan_index[k]'s pose

  /// The pose of that scan, or null if it has none here.
  const Pose* find(int index) const {
    for (std::size_t k = 0; k < scan_index.size(); ++k)
      if (scan_index[k] == index) return &X_WS[k];
    return nullptr;
  }
};

/// How far the change of a pose from `from` to `to` moves points `radius_m` from `c_W`, at most:
/// the rotation angle times the radius plus the displacement of c_W.
inline double pose_change_m(const Pose& from, const Pose& to, const Eigen::Vector3d& c_W,
                            double radius_m) {
  const Pose delta = to * from.inverse();
  return Eigen::AngleAxisd(delta.linear()).angle() * radius_m + (delta * c_W - c_W).norm();
}

}  // namespace insitu
