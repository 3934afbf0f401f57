// Base stations in the loop (README "Base stations"): the chair, which one base cannot finish,
// from the stations of datasets/scenes/chair_stations.json; and a station whose first scans
// cannot be placed in the model, which are refused, not integrated.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json read_json(const fs::path& file) {
  std::ifstream in(file);
  return json::parse(in);
}

/// Runs `insitu scan` on `scene` into a fresh folder and returns it.
fs::path scan(const fs::path& scene, const std::string& name, const std::string& options) {
  const fs::path out = fs::temp_directory_path() / ("insitu_stations_run_" + name);
  fs::remove_all(out);
  const std::string command = std::string(INSITU_BINARY) + " scan " + scene.string() +
                              " --out " + out.string() + " --quiet " + options;
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  return out;
}

TEST(StationsRun, TheChairFromThreeStationsIsRegisteredAtEach) {
  const fs::path out = scan(fs::path(INSITU_DATASETS_DIR) / "scenes/chair_stations.json",
                            "chair", "--seed 1 --threads 2");
  const json report = read_json(out / "report.json");
  const json& stations = report.at("stations");
  ASSERT_EQ(stations.size(), 3u) << report.dump(1);
  EXPECT_EQ(report.at("safety").at("collisions"), 0);
  EXPECT_GE(report.at("scans").back().at("coverage").get<double>(), 0.95);
  int previous_first = -1;
  for (std::size_t k = 1; k < stations.size(); ++k) {
    const json& s = stations[k];
    EXPECT_TRUE(s.at("registration").at("accepted").get<bool>()) << s.dump(1);
    // The base was off by up to 5 cm and 5 degrees; at the object the model holds the
    // station's scans within 2 mm and 0.2 degrees of the truth.
    EXPECT_LE(s.at("registration_error").at("object_mm").get<double>(), 2.0) << k;
    EXPECT_LE(s.at("registration_error").at("rotation_deg").get<double>(), 0.2) << k;
    EXPECT_GT(s.at("first_scan").get<int>(), previous_first);
    previous_first = s.at("first_scan").get<int>();
    EXPECT_GT(s.at("relocation_s").get<double>(), 0.0);
    EXPECT_FALSE(s.at("why").get<std::string>().empty());
  }
  // Every scan says its station, in the order the stations were stood at.
  int station = 0;
  for (const json& s : report.at("scans")) {
    const int here = s.value("station", 0);
    EXPECT_GE(here, station);
    station = here;
  }
  // The dataset marks each station's first scan with its placement, for `process`.
  const json dataset = read_json(out / "dataset/dataset.json");
  for (std::size_t k = 1; k < stations.size(); ++k) {
    const int first = stations[k].at("first_scan").get<int>();
    EXPECT_EQ(dataset.at("scans").at(first).at("base_placement").at("station"),
              stations[k].at("station"));
  }
  // The outputs a refactoring must not change: this bundled scene's committed digests at seed 1
  // with the default options (scripts/output_digests.py).
  const testing::Outcome digests =
      testing::run_command("python3 " + std::string(INSITU_SOURCE_DIR) +
                           "/scripts/output_digests.py --check-run chair_stations " + out.string());
  EXPECT_EQ(digests.status, 0) << digests.output;
  fs::remove_all(out);
}

TEST(StationsRun, ScansThatCannotBePlacedAreRefusedNotIntegrated) {
  // 07_dumbbell_table ends by itself after 10 scans at seed 1; a station across the table
  // sees mostly the side the model lacks, and its three first scans do not register.
  json scene = read_json(fs::path(INSITU_DATASETS_DIR) / "suite/07_dumbbell_table.json");
  scene["workspace"]["max"][0] = 2.0;
  scene["robot"]["stations"] = {{"bases", json::array({{{"xyz", {1.4, 0.05, 0.0}},
                                                        {"rpy_deg", {0.0, 0.0, 180.0}}}})}};
  const fs::path dir = fs::temp_directory_path() / "insitu_stations_run_scene";
  fs::create_directories(dir);
  std::ofstream(dir / "scene.json") << scene.dump(2);
  const fs::path out = scan(dir / "scene.json", "refused", "--seed 1 --threads 2");
  const json report = read_json(out / "report.json");
  EXPECT_EQ(report.at("termination"), "no_progress");
  EXPECT_NE(report.at("termination_detail").get<std::string>().find("could not be placed"),
            std::string::npos);
  const json& stations = report.at("stations");
  ASSERT_EQ(stations.size(), 2u);
  EXPECT_FALSE(stations[1].at("registration").at("accepted").get<bool>());
  const int first = stations[1].at("first_scan").get<int>() - 2;  // the first of three
  const json& scans = report.at("scans");
  ASSERT_EQ(static_cast<int>(scans.size()), first + 3);
  const json& before = scans.at(first - 1);
  for (int i = first; i < first + 3; ++i) {
    EXPECT_EQ(scans[i].at("registration"), "refused") << i;
    EXPECT_EQ(scans[i].at("station"), 1) << i;
    // Not integrated: the model and its coverage stay as they were.
    EXPECT_EQ(scans[i].at("model_points"), before.at("model_points")) << i;
    EXPECT_EQ(scans[i].at("coverage"), before.at("coverage")) << i;
  }
  EXPECT_EQ(report.at("safety").at("collisions"), 0);
  // `process` of the dataset refuses the same scans and builds the same model.
  const fs::path processed = fs::temp_directory_path() / "insitu_stations_run_processed";
  fs::remove_all(processed);
  const std::string command = std::string(INSITU_BINARY) + " process " +
                              (out / "dataset").string() + " --out " + processed.string() +
                              " --quiet";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const json again = read_json(processed / "report.json");
  EXPECT_EQ(again.at("scans").back().at("model_points"), scans.back().at("model_points"));
  EXPECT_EQ(again.at("scans").at(first).at("registration"), "refused");
  fs::remove_all(out);
  fs::remove_all(processed);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace insitu
