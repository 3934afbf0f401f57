#pragma once
/// @file
/// The current pose estimates of earlier scans, by scan index.

#include <vector>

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

}  // namespace insitu
