#pragma once
/// @file
/// SurfaceStage: the fused surface of the object (surface.ply, issue 21 item 3): every scan that
/// joined the model, at the pose the model holds it at, fused into a truncated signed distance
/// field over the object box (kernels/tsdf.h), and the field's zero level as triangles.

#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "kernels/pixel_rays.h"
#include "kernels/tsdf.h"
#include "schemas/pose.h"
#include "schemas/range_image.h"
#include "schemas/scanner_config.h"
#include "stages/buffer_keys.h"
#include "stages/register.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// The scans the surface is fused from, in the order they came: each range image with the scan's
/// index and its pose in the model (scanner to world).
struct SurfaceScans {
  struct Entry {
    int scan_index = 0;
    RangeImage image;
    Pose X_WS = Pose::Identity();
  };
  std::vector<Entry> scans;
};

namespace buffer {
/// The scans to fuse (read by surface; filled by Perception, pipeline/perception.h).
inline constexpr BufferKey<SurfaceScans> kSurfaceScans{"surface_scans"};
/// The fused surface (written by surface).
inline constexpr BufferKey<FusedSurface> kSurface{"surface"};
}  // namespace buffer

/// @system SurfaceScanStage
/// Stage "surface_scans": keeps the scan for the surface if its object points join the model:
/// its registration did not refuse it and it has a return in the object box (scan_points).
///   reads:  scan (Scan), registration (ScanRegistration: its X_WS, the pose the model holds the
///           scan at; the refined one with --refine-poses), scan_points (PointSet)
///   writes: surface_scans (SurfaceScans, appended to)
class SurfaceScanStage : public Stage {
 public:
  explicit SurfaceScanStage(BufferKey<ScanRegistration> registration = buffer::kRegistration)
      : registration_(registration) {}
  std::string name() const override { return stage_name::kSurfaceScans; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kScan, registration_, buffer::kScanPoints);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kSurfaceScans); }
  void run(BufferStore& buffers) override;

 private:
  BufferKey<ScanRegistration> registration_;
};

/// @system SurfaceStage
/// Stage "surface": fuses every scan of buffers.surface_scans into a new field over the object
/// box (scan order; the field is rebuilt each run, so poses the refinement moved are fused where
/// they are now) and extracts its surface. Deterministic at any thread count (kernels/tsdf.h).
///   reads:  surface_scans (SurfaceScans)
///   writes: surface (FusedSurface; empty when no scan has a return in the box)
class SurfaceStage : public Stage {
 public:
  /// `scanner` gives the ray model; `object_box` the world box the field covers.
  /// @throws std::invalid_argument naming the field if `config` is not valid.
  SurfaceStage(const ScannerConfig& scanner, const Aabb& object_box, TsdfConfig config = {},
               Parallelism parallelism = {});
  std::string name() const override { return stage_name::kSurface; }
  std::vector<std::string> reads() const override { return buffer_names(buffer::kSurfaceScans); }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kSurface); }
  void run(BufferStore& buffers) override;

  /// The fusion itself.
  FusedSurface fuse(const SurfaceScans& scans) const;

 private:
  Aabb object_box_;
  TsdfConfig config_;
  Parallelism parallelism_;
  PixelRayTable rays_;
};

}  // namespace insitu
