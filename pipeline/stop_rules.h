#pragma once
/// @file
/// When modeling stops paying: the loop's stop rule for a model whose last modeling scans
/// added next to nothing. The paper ends a run when few targets are left (--complete-targets);
/// on a large object each scan can leave new targets at its own range jumps and image borders
/// (the edges of a surface already modelled), so a run whose model no longer grows would take
/// scans to --max-scans. This rule ends it first, as no_progress, with the numbers.

#include <cstddef>
#include <string>
#include <vector>

#include "pipeline/report.h"

namespace insitu {

/// The rule's two parameters (ScanOptions::modeling_stop_scans, modeling_stop_fraction).
struct ModelingStopRule {
  /// This many modeling scans in a row, each with too little growth, end the run; 0: never.
  int scans = 4;
  /// A modeling scan pays if it grew the model (the de-duplicated object points, IntegrateStage)
  /// by at least this share of the model's size before it, and by at least one point. In
  /// [0, 1).
  double fraction = 0.01;
};

/// How many of the last scans in `scans` (in order, the initial scan first) are modeling scans
/// that each grew model_points by less than rule.fraction times the model_points of the scan
/// before: counted back from the last scan, stopping at the first scan that is not such a scan
/// (an exploration scan, the initial scan, or a modeling scan that paid). A scan whose model
/// shrank (re-integrated at refined poses) counts as one that did not pay.
int unpaid_modeling_scans(const std::vector<ScanRecord>& scans, double fraction);

/// True if the last rule.scans scans (rule.scans > 0) are unpaid modeling scans, with `why`
/// (if not null) set to the sentence report.json's termination_detail gives: the count, the
/// share and each scan's growth.
bool modeling_stopped_paying(const std::vector<ScanRecord>& scans, const ModelingStopRule& rule,
                             std::string* why);

}  // namespace insitu
