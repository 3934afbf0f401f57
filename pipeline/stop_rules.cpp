#include "pipeline/stop_rules.h"

#include <cstdio>

namespace insitu {

int unpaid_modeling_scans(const std::vector<ScanRecord>& scans, double fraction) {
  int unpaid = 0;
  for (std::size_t i = scans.size(); i >= 2; --i) {
    const ScanRecord& scan = scans[i - 1];
    const ScanRecord& before = scans[i - 2];
    if (scan.kind != ScanKind::kModeling) break;
    const double grown = static_cast<double>(scan.model_points - before.model_points);
    if (grown >= fraction * static_cast<double>(before.model_points) && grown > 0) break;
    ++unpaid;
  }
  return unpaid;
}

bool modeling_stopped_paying(const std::vector<ScanRecord>& scans, const ModelingStopRule& rule,
                             std::string* why) {
  if (rule.scans <= 0 || unpaid_modeling_scans(scans, rule.fraction) < rule.scans) return false;
  if (why) {
    char head[200];
    std::snprintf(head, sizeof head,
                  "modeling stopped paying: each of the last %d modeling scans grew the model "
                  "by less than %.3g%% (points added:",
                  rule.scans, 100.0 * rule.fraction);
    std::string text = head;
    const std::size_t n = scans.size();
    for (std::size_t i = n - static_cast<std::size_t>(rule.scans); i < n; ++i)
      text.append(1, ' ').append(std::to_string(scans[i].model_points - scans[i - 1].model_points));
    text += "; " + std::to_string(scans.back().model_points) +
            " model points; --modeling-stop-scans)";
    *why = text;
  }
  return true;
}

}  // namespace insitu
