#pragma once
/// @file
/// MapUpdateStage: integrates each scan into the workspace map W (paper section 3.2), and the
/// map's export as an OctoMap binary tree (contract §4 `workspace.bt`).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/arm_geometry.h"
#include "kernels/parallel.h"
#include "kernels/voxel_raycast.h"
#include "schemas/robot_config.h"
#include "schemas/scan.h"
#include "schemas/scanner_config.h"
#include "schemas/voxel_grid.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct MapUpdateConfig {
  /// What a later scan's passing rays do to voxels an earlier scan left occupied. The default
  /// is the paper's: a passed voxel becomes free (see OccupiedPolicy).
  OccupiedPolicy occupied_policy = OccupiedPolicy::kLatestScanWins;
  /// A return within (capsule radius + body_margin_m) of the robot's body, at the joint angles
  /// reported with the scan, is the robot itself and is never marked occupied; its ray still
  /// frees the voxels before it. Covers the 1 mm range noise, the joint noise of the report
  /// and the gap between the capsules and the body the scanner sees. Metres, >= 0.
  double body_margin_m = 0.02;
  /// Whether there is a robot model to filter out at all: `process` re-plays a dataset, which
  /// records joint angles but not the arm, so it maps every return.
  bool filter_robot_body = true;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// What one update did with the scan's pixels.
struct MapUpdateStats {
  std::size_t hits = 0;          ///< returns marked occupied (inside the grid or not)
  std::size_t beyond_range = 0;  ///< rays freed up to max_range_m
  std::size_t no_return = 0;     ///< pixels that changed nothing (kNoReturn, or not a number)
  std::size_t body_hits = 0;     ///< returns on the robot itself: free space only
};

/// @system
/// name: map_update
/// reads:  "scan" (Scan): the range image in S, its pose X_WS and the reported joint angles;
///         and, when a registration buffer is named, that ScanRegistration (stages/register.h),
///         whose X_WS (the registered scanner pose) is used instead of the scan's reported one.
/// writes: "map" (VoxelGrid): the workspace map, updated in place; the pipeline creates it
///         (VoxelGrid(workspace.box, workspace.resolution_m)) before the first run.
/// @endsystem
///
/// Each pixel's ray d_S (contract §5 pixel_ray_S) runs from the scanner origin X_WS * 0:
/// - a finite range r > 0 (a return, whatever r is) ends at X_WS * (r d_S): the voxels passed
///   become free, the voxel of the end point occupied, the region behind it stays as it was;
/// - kBeyondRange (+inf) frees the voxels up to max_range_m, marking nothing occupied;
/// - kNoReturn (0), negative or NaN changes nothing.
/// Returns on the robot's own body (the arm's capsules at scan.joint_rad, robot.X_WB and the
/// scanner mount) free the voxels before them only. Everything is clipped to the grid.
/// Same scans, same map, at any parallelism.threads.
class MapUpdateStage : public Stage {
 public:
  /// `scanner` gives the field of view, max_range_m and the mount X_FS; `robot` the arm whose
  /// body is filtered out. @throws std::invalid_argument if !config.is_valid().
  MapUpdateStage(const ScannerConfig& scanner, const RobotConfig& robot,
                 MapUpdateConfig config = {}, Parallelism parallelism = {},
                 BufferKey<ScanRegistration> registration_buffer = {});

  std::string name() const override { return stage_name::kMapUpdate; }
  std::vector<std::string> reads() const override {
    if (registration_buffer_.empty()) return buffer_names(buffer::kScan);
    return buffer_names(buffer::kScan, registration_buffer_);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kMap); }
  /// Maps the scan, unless its registration refused it (ScanRegistration::refused).
  void run(BufferStore& buffers) override;
  /// The arm's base moved to another station (world pose; the body filter's).
  void set_robot_base(const Pose& X_WB) { robot_.X_WB = X_WB; }

  /// The update itself, with the robot's body given directly (world frame; may be empty).
  /// @throws std::invalid_argument if the image's range_m does not have width * height entries.
  void update(const Scan& scan, std::span<const Capsule> body_W, VoxelGrid& map);

  /// What the last update() or run() did.
  const MapUpdateStats& last_stats() const { return stats_; }
  const MapUpdateConfig& config() const { return config_; }

 private:
  void prepare_directions(int width, int height);

  ScannerConfig scanner_;
  RobotConfig robot_;
  MapUpdateConfig config_;
  Parallelism parallelism_;
  MapUpdateStats stats_;
  BufferKey<ScanRegistration> registration_buffer_;
  Scan registered_;  // the scan at its registered pose (scratch)
  // Scratch reused from run to run: the separable pixel directions of contract §5 (per column
  // sin/cos alpha, per row sin/cos beta), the scan's rays (one per pixel) and per-task counts.
  int directions_width_ = -1;
  int directions_height_ = -1;
  std::vector<double> sin_alpha_, cos_alpha_, sin_beta_, cos_beta_;
  std::vector<Eigen::Vector3d> end_W_;
  std::vector<std::uint8_t> end_is_hit_;
  std::vector<MapUpdateStats> task_stats_;
};

/// Writes `map` as an OctoMap binary tree (.bt, octomap::OcTree at map.resolution_m(); opens in
/// octovis) atomically: a temporary beside `file`, then a rename. Occupied voxels become
/// occupied leaves, free ones free leaves (OctoMap's clamping log-odds), unknown ones are
/// absent; uniform octants are merged, as OctoMap's prune() would. Voxel (i, j, k) becomes the
/// OctoMap cell holding its centre (OctoMap's cells lie on multiples of the resolution; the map
/// is exact when the workspace min is such a multiple, otherwise shifted by under half a voxel).
/// @throws std::runtime_error if the file cannot be written or the map does not fit in OctoMap's
/// key range (+-32768 voxels about the world origin).
void write_octomap_bt(const VoxelGrid& map, const std::filesystem::path& file);

}  // namespace insitu
