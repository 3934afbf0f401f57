#pragma once
/// @file
/// IntegrateStage: merges the points of a registered scan that lie inside the object's bounding
/// box into the object model (the point cloud S of the paper's section 3.1), without duplicates,
/// with normals and a per-point count of the scans that saw it.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "schemas/point_set.h"
#include "schemas/pose.h"
#include "schemas/scan.h"
#include "schemas/scan_poses.h"
#include "schemas/scanner_config.h"
#include "stages/buffer_keys.h"
#include "stages/spatial_hash.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct IntegrateConfig {
  /// Edge of the voxel hash's cells and the least distance between two model points, metres:
  /// a point of a new scan is a duplicate if its cell already holds a model point or a model
  /// point lies closer than this. > 0.
  double spacing_m = 0.002;
  /// Per-point normals: PCA over the returns of the (2 w + 1)^2 pixels around the point's pixel
  /// (w = normal_window_px, >= 1) that lie within normal_radius_m (> 0) of it, oriented towards
  /// the scanner. A point with fewer than min_normal_neighbours (>= 3) such returns, itself
  /// included, has no reliable normal and is not integrated.
  int normal_window_px = 2;
  double normal_radius_m = 0.01;
  int min_normal_neighbours = 5;
  /// With a scan_poses buffer: when an earlier scan's pose there has moved since its points
  /// were integrated by more than this (its rotation times the object box's half-diagonal plus
  /// the displacement of the box's centre, metres), the model is integrated again. > 0.
  double reintegrate_threshold_m = 5e-5;

  /// True if every field is in range; otherwise false with a message naming the field.
  bool is_valid(std::string* error) const;
};

/// The buffers IntegrateStage reads and writes (names configurable for the pipeline's wiring).
struct IntegrateStageBuffers {
  BufferKey<Scan> scan = buffer::kScan;  ///< read: the range image
  /// ScanRegistration (read, stages/register.h): its X_WS (the registered scanner pose) is used.
  /// Empty: no such buffer, scan.X_WS is taken as registered.
  BufferKey<ScanRegistration> registration = buffer::kRegistration;
  BufferKey<PointSet> model = buffer::kModel;  ///< read and written in place, world frame
  /// ScanPoses (read, schemas/scan_poses.h): the current poses of earlier scans. Empty: none,
  /// the model is never integrated again.
  BufferKey<ScanPoses> scan_poses = {};
};

/// What one integration did with the scan's pixels.
struct IntegrateStats {
  std::size_t returns = 0;         ///< pixels with a return
  std::size_t inside_bbox = 0;     ///< of those, inside object_bbox
  std::size_t without_normal = 0;  ///< of those, dropped for want of a reliable normal
  std::size_t added = 0;           ///< new model points
  std::size_t duplicates = 0;      ///< points that fell on existing model points
  std::size_t model_points = 0;    ///< model size afterwards
};

/// @system
/// name: integrate
/// reads:  buffers.scan (Scan), buffers.registration (ScanRegistration, unless the name is
///         empty), buffers.scan_poses (ScanPoses, if named), buffers.model (PointSet)
/// writes: buffers.model (PointSet, in place): xyz (world frame, metres), normals (unit,
///         outward: towards the scanners that saw them), scan_count (scans that saw the point)
/// @endsystem
///
/// Each return of the scan becomes p_W = X_WS * (r * pixel_ray_S(row, col)), with X_WS the
/// registered pose. Those inside object_bbox (closed box) that have a normal are merged into the
/// model in pixel order (row-major): a point is a duplicate if its spacing_m cell already holds a
/// model point, or a model point lies closer than spacing_m (the 27 cells around it are
/// searched); then each of those model points (its cell's, and every one closer than spacing_m)
/// has its scan_count incremented -- once per scan, however many of the scan's points fall on it
/// -- and the new point is dropped. Otherwise the point is appended with its normal and
/// scan_count 1, and later points of the same scan see it. So at most one model point lies in a
/// cell and no two lie closer than spacing_m. Existing points keep their position and normal
/// (first seen wins).
///
/// With a scan_poses buffer the stage keeps every scan that had a return inside the box (its
/// image and the pose it was integrated at). Before a new scan, if one of them has a pose in
/// scan_poses that moved by more than reintegrate_threshold_m, the model is cleared and all of
/// them are integrated again, in the order they came, each at its pose there (or the one it had,
/// if it has none): the model is then what integrating every scan at its current pose gives.
///
/// The stage keeps a hash of the model's cells between runs; if the model's size is not what the
/// stage left it at (another writer, or a new model), it re-indexes the model first.
/// Points and normals are computed in parallel per row, the merge runs serially in pixel order:
/// the same scans give the same model at any parallelism.threads. A scan whose registration
/// refused it (ScanRegistration::refused) is not integrated.
class IntegrateStage : public Stage {
 public:
  /// `scanner` gives the ray model (fov, width, height); `object_bbox` the world box (metres)
  /// that holds the object. @throws std::invalid_argument if !config.is_valid() (the message
  /// names the field).
  IntegrateStage(const ScannerConfig& scanner, const Aabb& object_bbox, IntegrateConfig config = {},
                 Parallelism parallelism = {}, IntegrateStageBuffers buffers = {});

  std::string name() const override { return stage_name::kIntegrate; }
  std::vector<std::string> reads() const override;
  std::vector<std::string> writes() const override;
  void run(BufferStore& buffers) override;

  /// The integration itself, with the registered pose given directly. Enables the model's
  /// normals and scan_count columns if absent.
  /// @throws std::invalid_argument if the image is not scanner.width x scanner.height.
  void integrate(const RangeImage& image, const Pose& X_WS, PointSet& model);

  const IntegrateStats& last_stats() const { return stats_; }
  /// True if the last run() integrated the earlier scans again.
  bool reintegrated() const { return reintegrated_; }
  const IntegrateConfig& config() const { return config_; }

 private:
  void reindex(const PointSet& model);
  // Integrates the kept scans again at their poses in `poses` if one of them has moved.
  void reintegrate_if_moved(const ScanPoses& poses, PointSet& model);

  struct Integrated {  // a kept scan: its image and the pose it was integrated at
    int scan_index = 0;
    RangeImage image;
    Pose X_WS = Pose::Identity();
  };

  ScannerConfig scanner_;
  Aabb object_bbox_;
  IntegrateConfig config_;
  Parallelism parallelism_;
  IntegrateStageBuffers names_;
  IntegrateStats stats_;
  CellIndex cells_;
  CellHash hash_;                  // cell -> model index
  std::size_t indexed_size_ = 0;   // model size the hash describes
  std::vector<std::int32_t> last_integration_;  // per model point: the run that last counted it
  std::int32_t integration_ = 0;   // runs so far
  std::vector<Integrated> kept_;   // with a scan_poses buffer only
  bool reintegrated_ = false;
  // Scratch reused from run to run: the ray table; per pixel, the point in S, then the point and
  // normal in W, whether a return, and its state (0 no return, 1 outside the box, 2 no normal,
  // 3 candidate); the pixels accepted by the merge.
  PixelRayTable rays_;
  std::vector<Eigen::Vector3f> p_S_;
  std::vector<Eigen::Vector3f> p_W_, n_W_;
  std::vector<std::uint8_t> hit_, state_;
  std::vector<std::uint32_t> added_;
};

}  // namespace insitu
