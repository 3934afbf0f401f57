// Replays the fuzz seed corpus (fuzz/corpus/TARGET/) and every past finding
// (fuzz/regressions/TARGET/) through the normal parsers, by the same bodies the libFuzzer targets
// run (fuzz/fuzz_inputs.h): each input must be accepted or rejected with an InputError, never
// crash, abort or throw anything else. The seeds' outcomes are known and checked, so a parser
// that starts rejecting the bundled files (or accepting an 8-bit PNG) fails here too.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "fuzz/fuzz_inputs.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

const fs::path kFuzzDir = fs::path(INSITU_SOURCE_DIR) / "fuzz";

std::vector<std::uint8_t> read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  EXPECT_TRUE(in) << file;
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The files of fuzz/SUB/TARGET, sorted (absent folder: none).
std::vector<fs::path> files_in(const std::string& sub, const std::string& target) {
  std::vector<fs::path> out;
  const fs::path dir = kFuzzDir / sub / target;
  if (!fs::is_directory(dir)) return out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

bool scene(std::span<const std::uint8_t> bytes) {
  return fuzz::scene_input(bytes, fs::path(INSITU_DATASETS_DIR) / "scenes" / "fuzz_input.json");
}

const std::map<std::string, std::function<bool(std::span<const std::uint8_t>)>>& targets() {
  static const std::map<std::string, std::function<bool(std::span<const std::uint8_t>)>> t = {
      {"scene", scene},
      {"dataset", fuzz::dataset_input},
      {"png", fuzz::png_input},
      {"executor_response", fuzz::executor_response_input},
      {"mesh", fuzz::mesh_input},
  };
  return t;
}

TEST(FuzzCorpus, EverySeedHasItsKnownOutcome) {
  // Rejected seeds are named so; every other seed is a valid input of its parser.
  const std::vector<std::string> rejected = {"gray8_3x2.png", "rgb16_1x1.png"};
  for (const auto& [target, parse] : targets()) {
    const std::vector<fs::path> seeds = files_in("corpus", target);
    EXPECT_GE(seeds.size(), 2u) << target;
    for (const fs::path& seed : seeds) {
      const bool expect_accepted =
          std::find(rejected.begin(), rejected.end(), seed.filename().string()) == rejected.end();
      bool accepted = false;
      EXPECT_NO_THROW(accepted = parse(read_bytes(seed))) << seed;
      EXPECT_EQ(accepted, expect_accepted) << seed;
    }
  }
}

TEST(FuzzCorpus, EveryPastFindingIsRejectedOrAcceptedCleanly) {
  for (const auto& [target, parse] : targets()) {
    for (const fs::path& finding : files_in("regressions", target)) {
      EXPECT_NO_THROW(parse(read_bytes(finding))) << finding;
    }
  }
}

TEST(FuzzCorpus, BrokenSeedsAreRejected) {
  // A cut seed is no longer valid: the bodies report rejection rather than accept everything.
  for (const auto& [target, parse] : targets()) {
    for (const fs::path& seed : files_in("corpus", target)) {
      std::vector<std::uint8_t> bytes = read_bytes(seed);
      bytes.resize(bytes.size() * 2 / 3);
      bool accepted = true;
      EXPECT_NO_THROW(accepted = parse(bytes)) << seed;
      EXPECT_FALSE(accepted) << seed;
    }
  }
}

TEST(FuzzCorpus, ExecutorInputWithoutAKnownOpIsIgnored) {
  const std::string text = "fly\n{\"ok\": true}";
  EXPECT_FALSE(fuzz::executor_response_input(
      {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}));
  const std::string bye = "bye\n{\"ok\": true}";
  EXPECT_TRUE(fuzz::executor_response_input(
      {reinterpret_cast<const std::uint8_t*>(bye.data()), bye.size()}));
}

}  // namespace
}  // namespace insitu
