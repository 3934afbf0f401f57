#include "pipeline/faults.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "schemas/pose.h"
#include "stages/executor_stages.h"

namespace insitu {

double max_joint_difference_rad(const JointVector& a, const JointVector& b) {
  double largest = 0.0;
  for (std::size_t j = 0; j < a.size(); ++j) {
    const double d = std::abs(a[j] - b[j]);
    if (std::isnan(d)) return d;
    largest = std::max(largest, d);
  }
  return largest;
}

bool is_empty_scan(const RangeImage& image) {
  for (float r : image.range_m)
    if (r != RangeImage::kNoReturn) return false;
  return true;
}

std::optional<FaultRecord> EmptyScanWatch::observe(const RangeImage& image, int index) {
  const bool empty = is_empty_scan(image);
  const bool twice = empty && last_empty_;
  last_empty_ = empty;
  if (!empty) return std::nullopt;
  if (index == 0)
    return FaultRecord{"empty_scan", index, "stopped",
                       "the initial scan has no return and no free ray: nothing to plan from"};
  if (twice)
    return FaultRecord{"empty_scan", index, "stopped",
                       "a second scan in a row has no return and no free ray: the scanner has "
                       "likely failed"};
  return FaultRecord{"empty_scan", index, "continued",
                     "the scan has no return and no free ray; planning goes on from the "
                     "configuration the arm reported"};
}

const char* fault_kind(ExecutorError::Reason reason) {
  switch (reason) {
    case ExecutorError::Reason::kSpawn: return "executor_spawn";
    case ExecutorError::Reason::kExited: return "executor_exited";
    case ExecutorError::Reason::kTimeout: return "executor_timeout";
    case ExecutorError::Reason::kMalformed: return "executor_malformed";
    case ExecutorError::Reason::kDriverFailure:
    case ExecutorError::Reason::kStopped: return "executor_failure";
  }
  return "executor_failure";
}

FaultRecord check_reached(const JointVector& expected_rad, const JointVector& reported_rad,
                          double tolerance_rad, int scan_index, const std::string& during) {
  // The scan stage's own test, so that a motion it does not scan after is always a fault.
  if (within_tolerance(expected_rad, reported_rad, tolerance_rad)) return {};
  int worst = 0;
  double worst_rad = 0.0;
  for (int j = 0; j < 6; ++j) {
    const double d = std::abs(expected_rad[j] - reported_rad[j]);
    if (!(d <= worst_rad)) {  // NaN counts as the worst
      worst = j;
      worst_rad = d;
    }
  }
  char numbers[200];
  std::snprintf(numbers, sizeof numbers,
                "joint %d at %.3f deg, expected %.3f deg (%.3f deg off, more than the %.3f deg "
                "tolerance, --executor-tolerance-deg)",
                worst + 1, rad_to_deg(reported_rad[worst]), rad_to_deg(expected_rad[worst]),
                rad_to_deg(worst_rad), rad_to_deg(tolerance_rad));
  const std::string detail =
      during.empty() ? std::string("after the motion to scan ") + std::to_string(scan_index) +
                           " the arm reported " + numbers + ", the commanded end; no scan was taken there"
                     : std::string("the arm reported another configuration ") + during + ": " + numbers +
                           "; the scan is kept with the pose reported with it, and the run stops";
  return {"configuration_mismatch", scan_index, "stopped", detail};
}

}  // namespace insitu
