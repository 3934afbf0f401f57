#pragma once
/// @file
/// AttemptsStage ("attempts"): the targets' bookkeeping after a scan (Torabi & Gupta 2012,
/// section 4.3): a modeling view was aimed at the targets it was expected to see, so each of them
/// that is still there afterwards has had one more attempt, and the viewpoint it was taken from
/// is not offered again. Then the targets still worth planning for are gathered for the next
/// iteration's view planners.
///
/// While no point of the object has been seen (the model is empty: the home scan missed the
/// object box, or saw only its surroundings), there is no target patch, and the paper's loop
/// has nothing to plan for. The object box itself then gives the targets: points on its six
/// faces with outward normals (box_face_targets()), so the modeling planner turns the scanner
/// to the box, and the exploration planner explores toward views of it, until the object is
/// seen and its own targets take over. They are made anew after every scan (no attempts are
/// kept: each view is visited once, so the box's views run out if the object stays hidden).
///
/// @stage attempts
///   reads:  taken (Scan: as the executor gave it; the reported pose X_WS, the scan's index),
///           scan_origin (ScanOrigin: the kind, and the modeling viewpoint's flat index),
///           targets (TargetSet), visited_views (VisitedViews), model (PointSet: empty or not)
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
  /// The object box whose faces give the targets while nothing of the object is seen.
  Aabb object_bbox;
  /// Their spacing on each face, metres (at least 2 and at most 16 per side).
  double box_target_spacing_m = 0.05;
};

/// Targets on the six faces of `box`, normals outward: on each face a grid of n x m points at
/// the centres of equal cells, n and m the face's sides over spacing_m rounded up, within
/// [2, 16]. Their scan_index is -1 (no scan made them), kind kNear, weight 1, no PCA normal.
TargetSet box_face_targets(const Aabb& box, double spacing_m);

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
                        buffer::kVisitedViews, buffer::kModel);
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
