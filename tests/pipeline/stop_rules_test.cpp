// The modeling stop rule (pipeline/stop_rules.h) on hand-made scan records whose answer can be
// read off: which scans count, where the count stops, and the sentence it gives.

#include "pipeline/stop_rules.h"

#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace insitu {
namespace {

// An initial scan of `first` points, then one scan per (kind, model size after it).
std::vector<ScanRecord> scans(int first, const std::vector<std::pair<ScanKind, int>>& rest) {
  std::vector<ScanRecord> out(1);
  out[0].model_points = first;
  for (const auto& [kind, points] : rest) {
    ScanRecord s;
    s.index = static_cast<int>(out.size());
    s.kind = kind;
    s.model_points = points;
    out.push_back(s);
  }
  return out;
}

constexpr ScanKind M = ScanKind::kModeling;
constexpr ScanKind E = ScanKind::kExploration;

TEST(StopRules, CountsTheTrailingModelingScansThatGrewTooLittle) {
  // Growth 1000 (pays), then 5, 9, 0: each below 1% of about 2000.
  const auto s = scans(1000, {{M, 2000}, {M, 2005}, {M, 2014}, {M, 2014}});
  EXPECT_EQ(unpaid_modeling_scans(s, 0.01), 3);
  // At 0.1% the 5-point scan (0.25%) and the 9-point one (0.45%) pay; the 0-point one never does.
  EXPECT_EQ(unpaid_modeling_scans(s, 0.001), 1);
}

TEST(StopRules, ExactlyTheShareItselfPaysAndShrinkingDoesNot) {
  // 1% of 1000 is 10: a growth of 10 pays, 9 does not; a model that shrank did not pay.
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{M, 1010}}), 0.01), 0);
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{M, 1009}}), 0.01), 1);
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{M, 990}}), 0.01), 1);
  // With a share of 0 a scan pays if it added any point at all.
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{M, 1001}}), 0.0), 0);
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{M, 1000}}), 0.0), 1);
}

TEST(StopRules, AnExplorationScanOrTheInitialScanEndsTheCount) {
  // The exploration scan between them breaks the run of unpaid modeling scans.
  const auto s = scans(1000, {{M, 1001}, {M, 1002}, {E, 1002}, {M, 1003}});
  EXPECT_EQ(unpaid_modeling_scans(s, 0.01), 1);
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {{E, 1000}}), 0.01), 0);
  EXPECT_EQ(unpaid_modeling_scans(scans(1000, {}), 0.01), 0);
  // The initial scan is never counted, whatever its size.
  EXPECT_EQ(unpaid_modeling_scans(scans(0, {{M, 0}, {M, 0}}), 0.01), 2);
}

TEST(StopRules, StopsAtTheGivenCountWithTheNumbers) {
  const auto s = scans(5000, {{M, 10000}, {M, 10020}, {M, 10050}, {M, 10060}, {M, 10061}});
  std::string why;
  EXPECT_FALSE(modeling_stopped_paying(s, ModelingStopRule{5, 0.01}, &why));
  EXPECT_TRUE(why.empty());
  ASSERT_TRUE(modeling_stopped_paying(s, ModelingStopRule{4, 0.01}, &why));
  EXPECT_EQ(why,
            "modeling stopped paying: each of the last 4 modeling scans grew the model by less "
            "than 1% (points added: 20 30 10 1; 10061 model points; --modeling-stop-scans)");
  // 0 turns the rule off.
  EXPECT_FALSE(modeling_stopped_paying(s, ModelingStopRule{0, 0.01}, nullptr));
}

}  // namespace
}  // namespace insitu
