// scan --part-tier in the loop (stages/part_tier.h), on a suite scene whose tiers run out early
// (07_dumbbell_table, seed 1: the default ends no_progress after 10 scans): the part tier
// changes nothing before the scan where the default stopped, then takes views of its own.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace insitu {
namespace {

namespace fs = std::filesystem;

nlohmann::json run_scan(const std::string& name, const std::string& options) {
  const fs::path out = fs::temp_directory_path() / ("insitu_part_tier_loop_" + name);
  fs::remove_all(out);
  const std::string command = std::string(INSITU_BINARY) + " scan " + INSITU_DATASETS_DIR +
                              "/suite/07_dumbbell_table.json --out " + out.string() +
                              " --seed 1 --quiet --max-scans 16 " + options;
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream in(out / "report.json");
  nlohmann::json report = nlohmann::json::parse(in);
  fs::remove_all(out);
  return report;
}

TEST(PartTierLoop, TakesOverWhereTheTiersRanOutAndChangesNothingBefore) {
  const nlohmann::json plain = run_scan("default", "");
  const nlohmann::json parts = run_scan("parts", "--part-tier");
  ASSERT_EQ(plain.at("termination"), "no_progress");
  const auto& a = plain.at("scans");
  const auto& b = parts.at("scans");
  ASSERT_GT(b.size(), a.size());
  // Scan for scan the same up to where the default stopped, none of them from the part tier.
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].at("joint_deg"), b[i].at("joint_deg")) << i;
    EXPECT_NE(b[i].value("view_tier", 0), 3) << i;
  }
  // The next one is the part tier's, where the default found nothing.
  EXPECT_EQ(b[a.size()].at("view_tier"), 3);
  EXPECT_NE(b[a.size()].at("why").get<std::string>().find("part tier"), std::string::npos);
  EXPECT_GE(b.back().at("coverage").get<double>(), a.back().at("coverage").get<double>());
  EXPECT_EQ(parts.at("safety").at("collisions"), 0);
}

}  // namespace
}  // namespace insitu
