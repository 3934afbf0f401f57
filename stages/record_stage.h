#pragma once
/// @file
/// RecordStage: appends each scan to the run's dataset (contract §5) as soon as it is taken.

#include <string>
#include <vector>

#include "schemas/dataset.h"
#include "stages/buffer_keys.h"
#include "stages/executor.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

/// How many scans the dataset holds after this iteration (buffer "recorded").
struct RecordedScans {
  int count = 0;
};

/// @system RecordStage
/// reads:  "taken"       (Scan: as the executor gave it)
///         "scan_origin" (ScanOrigin: why the scan was taken, stored beside it for --resume)
///         "motion"      (MotionResult: the path length and duration it records)
/// writes: "recorded"    (RecordedScans)
/// The dataset on disk is valid after every run() (DatasetWriter writes atomically). Nothing
/// else reads what it writes in an iteration, so it runs beside the perception stages.
class RecordStage final : public Stage {
 public:
  explicit RecordStage(DatasetWriter& writer) : writer_(&writer) {}
  std::string name() const override { return stage_name::kRecord; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kTaken, buffer::kScanOrigin, buffer::kMotion);
  }
  std::vector<std::string> writes() const override { return buffer_names(buffer::kRecorded); }
  void run(BufferStore& buffers) override {
    ScanOrigin origin = buffers.get(buffer::kScanOrigin);
    const MotionResult& motion = buffers.get(buffer::kMotion);
    const Scan& taken = buffers.get(buffer::kTaken);
    origin.path_length_rad = motion.path_length_rad;
    origin.motion_s = motion.duration_s;
    origin.scan_s = taken.duration_s;
    writer_->add(taken, origin);
    buffers.get(buffer::kRecorded).count = static_cast<int>(writer_->dataset().scans.size());
  }

 private:
  DatasetWriter* writer_;
};

}  // namespace insitu
