#pragma once
/// @file
/// AttemptsStage ("attempts"): the targets' bookkeeping after a scan (Torabi & Gupta 2012,
/// section 4.3): a modeling view was aimed at the targets it was expected to see, so each of them
/// that is still there afterwards has had one more attempt, and the viewpoint it was taken from
/// is not offered again. Then the targets still worth planning for are gathered for the next
/// iteration's view planners.
///
/// @stage attempts
///   reads:  taken (Scan: as the executor gave it; the reported pose X_WS, the scan's index),
///           scan_origin (ScanOrigin: the kind, and the modeling viewpoint's flat index),
///           targets (TargetSet), visited_views (VisitedViews)
///   writes: targets (attempts, in place), visited_views (in place),
///           active_targets (TargetSet: the targets with fewer than max_attempts attempts)

#include <cstddef>
#include <string>
#include <vector>

#include "schemas/pose.h"
#include "schemas/scanner_config.h"
#include "schemas/target_set.h"
#include "stages/buffer_keys.h"
#include "stages/stage.h"
#include "stages/stage_names.h"

namespace insitu {

struct AttemptsConfig {
  /// Targets with this many attempts no longer vote and no longer count against completion:
  /// that many views meant to see them did not.
  int max_attempts = 2;
  /// The view space's size (ViewSpace::size()): a recorded viewpoint index at or beyond it is
  /// not one of this space's and is not marked visited.
  std::size_t view_space_size = 0;
};

/// Adds one attempt (saturating at 255) to every target of `targets` that lies in the field of
/// view of a scanner at X_WS (world frame) and could be seen from there: in its cone of apex
/// angle scanner.fov_rad, within [min_range_m, max_range_m], and facing it within the breakdown
/// angle (its normal at most breakdown_angle_rad from the direction back to the scanner). The
/// targets that scan `scan_index` made itself are left out. Returns how many were counted.
std::size_t count_attempts(const ScannerConfig& scanner, const Pose& X_WS, int scan_index,
                           TargetSet* targets);

/// The targets of `all` with fewer than max_attempts attempts, in their order.
TargetSet active_targets(const TargetSet& all, int max_attempts);

class AttemptsStage final : public Stage {
 public:
  AttemptsStage(const ScannerConfig& scanner, AttemptsConfig config)
      : scanner_(scanner), config_(config) {}

  std::string name() const override { return stage_name::kAttempts; }
  std::vector<std::string> reads() const override {
    return buffer_names(buffer::kTaken, buffer::kScanOrigin, buffer::kTargets,
                        buffer::kVisitedViews);
  }
  std::vector<std::string> writes() const override {
    return buffer_names(buffer::kTargets, buffer::kVisitedViews, buffer::kActiveTargets);
  }
  void run(BufferStore& buffers) override;

 private:
  ScannerConfig scanner_;
  AttemptsConfig config_;
};

}  // namespace insitu
