#pragma once
/// @file
/// IngestStage: the new scan's points near the object box, in the world through the reported
/// pose — the source cloud of registration.

#include <cstdint>
#include <string>
#include <vector>

#include "schemas/point_set.h"
#include "schemas/scene.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct IngestConfig {
  /// Points this far outside object_bbox are kept too, metres: the reported pose may be off by a
  /// couple of centimetres, and registration needs the object's points wherever they appear.
  double bbox_margin_m = 0.05;
};

/// @system
/// name: ingest
/// reads:  "scan" (Scan): range image and reported X_WS
/// writes: "scan_points" (PointSet, world frame W, metres, no normals)
/// @endsystem
class IngestStage final : public Stage {
 public:
  IngestStage(const ScannerConfig& scanner, const Aabb& object_bbox, IngestConfig config = {})
      : scanner_(scanner), object_bbox_(object_bbox), config_(config) {}
  std::string name() const override { return stage_name::kIngest; }
  std::vector<std::string> reads() const override { return buffer_names(buffer::kScan); }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kScanPoints); }
  void run(BufferStore& buffers) override;

 private:
  ScannerConfig scanner_;
  Aabb object_bbox_;
  IngestConfig config_;
  std::vector<float> xyz_;           // scratch, one scan's capacity
  std::vector<std::uint32_t> pixel_;
};

}  // namespace insitu
