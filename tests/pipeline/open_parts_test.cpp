// What a run leaves open (pipeline/open_parts.h): the parts, the reasons from what the planner
// found, the ties of the uncovered surface, and a run's report.json and report.html. The
// grouping itself is tested against a brute-force reference in tests/kernels/link_groups_test.cpp.

#include "pipeline/open_parts.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace insitu {
namespace {

namespace fs = std::filesystem;

TEST(OpenParts, TheReasonIsHowFarThePlannerGot) {
  PartViews v;
  EXPECT_EQ(open_reason(v), OpenReason::kNoViewpoint);
  v.viewpoints = 3;
  EXPECT_EQ(open_reason(v), OpenReason::kOutOfReach);
  v.configurations = 10;
  v.in_collision = 10;
  EXPECT_EQ(open_reason(v), OpenReason::kInCollision);
  v.in_collision = 8;
  v.unknown = 2;
  EXPECT_EQ(open_reason(v), OpenReason::kUnknownSpace);
  v.unknown = 1;
  v.free = 1;
  EXPECT_EQ(open_reason(v), OpenReason::kUnconnected);
  v.reachable = true;
  EXPECT_EQ(open_reason(v), OpenReason::kReachable);
  EXPECT_EQ(open_reason(v, 10, 4), OpenReason::kReachable);
  EXPECT_EQ(open_reason(v, 10, 5), OpenReason::kGivenUp);
  v = PartViews{};
  EXPECT_EQ(open_reason(v, 10, 6), OpenReason::kGivenUp);
  for (const OpenReason r :
       {OpenReason::kNoViewpoint, OpenReason::kOutOfReach, OpenReason::kInCollision,
        OpenReason::kUnknownSpace, OpenReason::kUnconnected, OpenReason::kReachable,
        OpenReason::kGivenUp, OpenReason::kNoTarget})
    EXPECT_STRNE(to_string(r), "?");
}

// n targets on a 1 cm grid line from `start` along +y, all with `normal`.
void add_targets(TargetSet* t, const Eigen::Vector3d& start, const Eigen::Vector3d& normal, int n,
                 int attempts) {
  for (int i = 0; i < n; ++i) {
    const std::size_t k = t->size();
    t->resize(k + 1);
    const auto c = static_cast<Eigen::Index>(k);
    t->mutable_position_W().col(c) = (start + Eigen::Vector3d(0, 0.01 * i, 0)).cast<float>();
    t->mutable_normal_W().col(c) = normal.cast<float>();
    t->mutable_attempts()[k] = static_cast<std::uint8_t>(attempts);
  }
}

TEST(OpenParts, TargetsGroupBySideAndPlace) {
  TargetSet t;
  add_targets(&t, {0.5, 0.0, 0.1}, {1, 0, 0}, 12, 0);      // a +x row
  add_targets(&t, {0.5, 0.0, 0.1}, {0, 0, -1}, 8, 3);      // the same place, facing down
  add_targets(&t, {0.9, 0.0, 0.1}, {1, 0.2, 0}, 6, 0);     // another +x row, far away
  add_targets(&t, {0.2, 0.0, 0.5}, {0, 1, 0}, 3, 0);       // too few
  OpenPartConfig config;
  const OpenParts open = group_targets(t, /*max_attempts=*/3, config);
  ASSERT_EQ(open.parts.size(), 3u);
  EXPECT_EQ(open.scattered_targets, 3u);
  EXPECT_EQ(open.parts[0].members.size(), 12u);
  EXPECT_EQ(open.parts[0].facing, "+x");
  EXPECT_EQ(open.parts[0].given_up, 0u);
  EXPECT_NEAR(open.parts[0].center_W.y(), 0.055, 1e-6);
  EXPECT_NEAR(open.parts[0].max_W.y() - open.parts[0].min_W.y(), 0.11, 1e-6);
  EXPECT_EQ(open.parts[1].facing, "-z");
  EXPECT_EQ(open.parts[1].given_up, 8u);
  EXPECT_EQ(open.parts[2].members.size(), 6u);
  EXPECT_NEAR(open.parts[2].normal_W.norm(), 1.0, 1e-9);
  config.max_parts = 1;
  const OpenParts capped = group_targets(t, 3, config);
  EXPECT_EQ(capped.parts.size(), 1u);
  EXPECT_EQ(capped.undiagnosed_parts, 2u);
}

TEST(OpenParts, UncoveredSurfaceTakesTheReasonOfThePartNearIt) {
  TargetSet t;
  add_targets(&t, {0.5, 0.0, 0.1}, {1, 0, 0}, 12, 0);
  OpenPartConfig config;
  OpenParts open = group_targets(t, 3, config);
  ASSERT_EQ(open.parts.size(), 1u);
  open.parts[0].reason = OpenReason::kInCollision;
  // 40 samples 2 cm in front of the row facing +x; 30 far away facing +x; 20 beside the row
  // facing -z (another side: not tied).
  Eigen::Matrix3Xd p(3, 90), n(3, 90);
  for (int i = 0; i < 90; ++i) {
    if (i < 40) {
      p.col(i) = Eigen::Vector3d(0.52, 0.003 * i, 0.1);
      n.col(i) = Eigen::Vector3d::UnitX();
    } else if (i < 70) {
      p.col(i) = Eigen::Vector3d(1.5, 0.003 * i, 0.1);
      n.col(i) = Eigen::Vector3d::UnitX();
    } else {
      p.col(i) = Eigen::Vector3d(0.5, 0.003 * (i - 70), 0.08);
      n.col(i) = -Eigen::Vector3d::UnitZ();
    }
  }
  tie_uncovered(p, n, 1000, t, config, &open);
  ASSERT_EQ(open.uncovered.size(), 3u);
  EXPECT_EQ(open.uncovered[0].samples, 40u);
  EXPECT_EQ(open.uncovered[0].part, 0);
  EXPECT_EQ(open.uncovered[0].reason, OpenReason::kInCollision);
  EXPECT_DOUBLE_EQ(open.uncovered[0].share, 0.04);
  EXPECT_EQ(open.uncovered[1].samples, 30u);
  EXPECT_EQ(open.uncovered[1].part, -1);
  EXPECT_EQ(open.uncovered[1].reason, OpenReason::kNoTarget);
  EXPECT_EQ(open.uncovered[2].facing, "-z");
  EXPECT_EQ(open.uncovered[2].part, -1);
  // Below min_uncovered_share (0.5% of 10000 = 50 samples) only the first group is listed.
  tie_uncovered(p, n, 10000, t, config, &open);
  EXPECT_EQ(open.uncovered.size(), 0u);
  tie_uncovered(p, n, 8000, t, config, &open);
  EXPECT_EQ(open.uncovered.size(), 1u);
}

TEST(OpenParts, AScanReportsWhatItLeftOpenAndWhy) {
  // Three scans of the mug: the run stops in the middle of its exploration, with targets left
  // whose views lie in unknown space. What the report says must add up.
  const fs::path out = fs::temp_directory_path() / "insitu_open_parts_test";
  fs::remove_all(out);
  const std::string command = std::string(INSITU_BINARY) + " scan " + INSITU_DATASETS_DIR +
                              "/scenes/mug.json --out " + out.string() +
                              " --max-scans 3 --quiet --seed 1";
  ASSERT_EQ(std::system(command.c_str()), 0);
  std::ifstream in(out / "report.json");
  const nlohmann::json report = nlohmann::json::parse(in);
  const nlohmann::json& open = report.at("open_parts");
  std::size_t in_parts = 0;
  for (const nlohmann::json& part : open.at("parts")) {
    in_parts += part.at("targets").get<std::size_t>();
    const std::string reason = part.at("reason");
    EXPECT_NE(reason, "no_target");
    EXPECT_LE(part.at("free").get<std::size_t>() + part.at("unknown").get<std::size_t>() +
                  part.at("in_collision").get<std::size_t>(),
              part.at("configurations").get<std::size_t>());
    if (reason == "unknown_space") {
      EXPECT_GT(part.at("unknown").get<std::size_t>(), 0u);
    }
    if (reason == "unconnected") {
      EXPECT_GT(part.at("free").get<std::size_t>(), 0u);
    }
    EXPECT_FALSE(part.at("detail").get<std::string>().empty());
  }
  const std::size_t targets = report.at("scans").back().at("targets");
  EXPECT_GT(in_parts, 0u);
  EXPECT_LE(in_parts + open.at("scattered_targets").get<std::size_t>(), targets);
  double missing = 0.0;
  for (const nlohmann::json& u : open.at("uncovered")) {
    missing += u.at("share").get<double>();
    if (u.contains("part")) {
      EXPECT_LT(u.at("part").get<int>(), static_cast<int>(open.at("parts").size()));
    }
  }
  EXPECT_GT(open.at("uncovered").size(), 0u);
  EXPECT_LE(missing, 1.0 - report.at("scans").back().at("coverage").get<double>() + 1e-9);
  std::ifstream html(out / "report.html");
  const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_NE(page.find("What is left open"), std::string::npos);
  fs::remove_all(out);
}

}  // namespace
}  // namespace insitu
