#pragma once
/// @file
/// The collision status of an arm configuration against the workspace map, as in SBIC-PRM
/// (Torabi & Gupta 2012, section 4.1; Yu & Gupta 2004).

#include <cstdint>

namespace insitu {

/// free: the arm's body (with its safety margin) meets only free voxels; in-collision: it meets
/// an occupied voxel; unknown: it meets unknown voxels (or leaves the map) but no occupied one.
enum class ConfigStatus : std::uint8_t { kFree = 0, kUnknown = 1, kCollision = 2 };

/// A status with the voxel that decided it, so a planner can tell when it may have changed.
struct ConfigCheck {
  /// Witness of a body part outside the map: outside reads unknown and never changes.
  static constexpr std::int64_t kOutsideGrid = -2;
  static constexpr std::int64_t kNone = -1;

  ConfigStatus status = ConfigStatus::kFree;
  /// kUnknown: the linear index (VoxelGrid::index) of an unknown voxel the body meets, or
  /// kOutsideGrid; kCollision: the index of an occupied voxel it meets; kFree: kNone.
  std::int64_t witness = kNone;
};

inline const char* to_string(ConfigStatus status) {
  switch (status) {
    case ConfigStatus::kFree: return "free";
    case ConfigStatus::kUnknown: return "unknown";
    case ConfigStatus::kCollision: return "collision";
  }
  return "?";
}

}  // namespace insitu
