#include "stages/ingest.h"

#include <algorithm>

#include "kernels/range_to_points.h"
#include "schemas/scan.h"

namespace insitu {

void IngestStage::run(BufferStore& buffers) {
  const Scan& scan = buffers.get(buffer::kScan);
  xyz_.resize(3 * scan.image.size());
  pixel_.resize(scan.image.size());
  const std::size_t n = range_image_to_points(scan.image, scanner_, scan.X_WS, object_bbox_,
                                              config_.bbox_margin_m, xyz_.data(), pixel_.data());
  PointSet& points = buffers.get(buffer::kScanPoints);
  points = PointSet(n);
  std::copy_n(xyz_.data(), 3 * n, points.mutable_xyz().data());
}

}  // namespace insitu
