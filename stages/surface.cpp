#include "stages/surface.h"

#include <stdexcept>

#include "schemas/point_set.h"
#include "schemas/scan.h"

namespace insitu {

SurfaceStage::SurfaceStage(const ScannerConfig& scanner, const Aabb& object_box, TsdfConfig config,
                           Parallelism parallelism)
    : object_box_(object_box),
      config_(config),
      parallelism_(parallelism),
      rays_(scanner.width, scanner.height, scanner.fov_rad) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument(error);
}

FusedSurface SurfaceStage::fuse(const SurfaceScans& scans) const {
  TsdfVolume volume(object_box_, config_);
  for (const SurfaceScans::Entry& scan : scans.scans)
    volume.fuse(scan.image, rays_, scan.X_WS, parallelism_);
  return volume.extract(parallelism_);
}

void SurfaceScanStage::run(BufferStore& buffers) {
  const ScanRegistration& registration = buffers.get(registration_);
  if (registration.refused() || buffers.get(buffer::kScanPoints).size() == 0) return;
  const Scan& scan = buffers.get(buffer::kScan);
  buffers.get(buffer::kSurfaceScans).scans.push_back({scan.index, scan.image, registration.X_WS});
}

void SurfaceStage::run(BufferStore& buffers) {
  buffers.get(buffer::kSurface) = fuse(buffers.get(buffer::kSurfaceScans));
}

}  // namespace insitu
