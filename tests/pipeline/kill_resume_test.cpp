// Nothing lost when `scan` is killed: SIGKILL at seeded random moments of short mug runs. After
// every kill the dataset is valid (it reads, every listed PNG reads) and `process` rebuilds it;
// `scan --resume` then finishes the run with the recorded scans first and unchanged, and the
// finished run's model is what `process` makes of its dataset. Each round kills a fresh run and
// then the resumed one, so a resume of a killed resumed run is covered too.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "schemas/dataset.h"
#include "tests/support/run_insitu.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::string kMug = std::string(INSITU_DATASETS_DIR) + "/scenes/mug.json";
constexpr int kMaxScans = 5;
constexpr int kKills = 20;
constexpr std::uint64_t kKillSeed = 20121;  // the kill moments are drawn from this seed only

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("insitu_kill_resume_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string scan_args(const fs::path& out, int max_scans, bool resume) {
  return "scan " + kMug + " --out " + out.string() + " --max-scans " + std::to_string(max_scans) +
         " --quiet --threads 2" + (resume ? " --resume" : "");
}

/// `insitu scan` as a child process we can kill, its output to /dev/null.
pid_t spawn_scan(const fs::path& out, bool resume) {
  std::vector<std::string> args = {INSITU_BINARY, "scan",        kMug,     "--out",
                                   out.string(),  "--max-scans", std::to_string(kMaxScans),
                                   "--quiet",     "--threads",   "2"};
  if (resume) args.push_back("--resume");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

/// How many scans dataset.json lists now (-1: none yet). The file is replaced by rename, so
/// each read sees one complete version.
int listed_scans(const fs::path& dataset_json) {
  std::ifstream in(dataset_json);
  if (!in) return -1;
  const std::string text{std::istreambuf_iterator<char>(in), {}};
  int n = 0;
  for (std::size_t at = text.find("\"file\""); at != std::string::npos; at = text.find("\"file\"", at + 1)) ++n;
  return n;
}

/// Waits until the child has recorded `scans` scans, then `delay` more, then SIGKILLs it.
/// Returns true if it was killed, false if it exited by itself first (its status in *status).
bool kill_after(pid_t pid, const fs::path& out, int scans, Clock::duration delay, int* status) {
  auto exited = [&] {
    int raw = 0;
    if (::waitpid(pid, &raw, WNOHANG) != pid) return false;
    *status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    return true;
  };
  while (scans > 0 && listed_scans(out / "dataset" / "dataset.json") < scans) {
    if (exited()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const Clock::time_point deadline = Clock::now() + delay;
  while (Clock::now() < deadline) {
    if (exited()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGKILL);
  int raw = 0;
  ::waitpid(pid, &raw, 0);
  *status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return WIFSIGNALED(raw) && WTERMSIG(raw) == SIGKILL;
}

/// After a kill: the dataset, when the run got as far as writing one, reads with every PNG
/// and `process` rebuilds it. Returns the joints of the recorded scans (empty: no scan or no
/// dataset.json yet).
std::vector<nlohmann::json> check_killed(const fs::path& killed, const fs::path& work) {
  const fs::path dataset_dir = killed / "dataset";
  std::vector<nlohmann::json> joints;
  if (!fs::exists(dataset_dir / "dataset.json")) return joints;
  const Dataset dataset = read_dataset(dataset_dir);  // throws (fails the test) if invalid
  for (std::size_t i = 0; i < dataset.scans.size(); ++i)
    EXPECT_EQ(read_scan(dataset, i).image.width, dataset.scanner.width);
  const nlohmann::json doc = read_json(dataset_dir / "dataset.json");
  for (const nlohmann::json& s : doc["scans"]) joints.push_back(s["joint_deg"]);
  fs::remove_all(work / "processed");
  const testing::Outcome p = testing::run_insitu("process " + dataset_dir.string() + " --out " +
                                                 (work / "processed").string() +
                                                 " --quiet --threads 2");
  EXPECT_EQ(p.status, 0) << p.output;
  if (p.status == 0)
    EXPECT_EQ(read_json(work / "processed" / "report.json")["scans"].size(), dataset.scans.size());
  return joints;
}

TEST(KillResume, KilledAtRandomMomentsTheDatasetIsValidAndTheRunResumes) {
  const fs::path work = fresh_dir("work");
  // An uninterrupted run: how long one scan takes here sets the scale of the kill delays.
  const fs::path whole = fresh_dir("whole");
  const auto t0 = Clock::now();
  const testing::Outcome full = testing::run_insitu(scan_args(whole, kMaxScans, false));
  ASSERT_EQ(full.status, 0) << full.output;
  const Clock::duration per_scan = (Clock::now() - t0) / kMaxScans;
  ASSERT_EQ(read_json(whole / "report.json")["scans"].size(), static_cast<std::size_t>(kMaxScans));

  std::mt19937_64 rng(kKillSeed);
  int kills = 0, with_scans = 0, in_resumed = 0;
  for (int round = 0; kills < kKills && round < kKills; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    const fs::path dir = fresh_dir("round");
    std::vector<nlohmann::json> recorded;
    // Kill the fresh run, then the run resumed from what it left.
    for (int attempt = 0; attempt < 2; ++attempt) {
      const int have = static_cast<int>(recorded.size());
      // After 0 .. kMaxScans-1 scans recorded (at least those there already), then a delay
      // anywhere within about one scan's time.
      const int after = std::uniform_int_distribution<int>(std::min(have, kMaxScans - 1), kMaxScans - 1)(rng);
      const auto delay = std::chrono::duration_cast<Clock::duration>(
          per_scan * std::uniform_real_distribution<double>(0.0, 1.0)(rng));
      const pid_t pid = spawn_scan(dir, attempt > 0);
      ASSERT_GT(pid, 0);
      int status = -1;
      const bool killed = kill_after(pid, dir, after, delay, &status);
      if (!killed) {
        // It finished first: the resume below has nothing left to do.
        ASSERT_EQ(status, 0) << "the run was not killed and failed";
        recorded.clear();
        const nlohmann::json doc = read_json(dir / "dataset" / "dataset.json");
        for (const nlohmann::json& s : doc["scans"]) recorded.push_back(s["joint_deg"]);
        break;
      }
      SCOPED_TRACE("kill " + std::to_string(kills));
      recorded = check_killed(dir, work);
      if (::testing::Test::HasFailure()) return;
      ++kills;
      with_scans += recorded.empty() ? 0 : 1;
      in_resumed += attempt > 0 ? 1 : 0;
    }
    // Finish the run.
    const testing::Outcome r = testing::run_insitu(scan_args(dir, kMaxScans, true));
    ASSERT_EQ(r.status, 0) << r.output;
    const nlohmann::json report = read_json(dir / "report.json");
    const nlohmann::json& scans = report["scans"];
    EXPECT_EQ(report["resumed_scans"], recorded.size());
    EXPECT_EQ(report["termination"], "max_scans") << report["termination_detail"];
    ASSERT_EQ(scans.size(), static_cast<std::size_t>(kMaxScans));
    const Dataset after = read_dataset(dir / "dataset");
    EXPECT_EQ(after.scans.size(), scans.size());
    for (std::size_t i = 0; i < recorded.size(); ++i) {
      EXPECT_EQ(scans[i]["index"], i);
      for (int j = 0; j < 6; ++j)
        EXPECT_NEAR(scans[i]["joint_deg"][j].get<double>(), recorded[i][j].get<double>(), 1e-9)
            << "scan " << i;
    }
    // The resumed run perceived its recorded scans as `process` does.
    fs::remove_all(work / "processed");
    const testing::Outcome p = testing::run_insitu("process " + (dir / "dataset").string() +
                                                   " --out " + (work / "processed").string() +
                                                   " --quiet --threads 2");
    ASSERT_EQ(p.status, 0) << p.output;
    EXPECT_TRUE(read_bytes(dir / "model.ply") == read_bytes(work / "processed" / "model.ply"));
    EXPECT_TRUE(read_bytes(dir / "mesh.ply") == read_bytes(work / "processed" / "mesh.ply"));
    // No temporary is left beside the outputs.
    for (const fs::path& folder : {dir, dir / "dataset", dir / "dataset" / "scans"})
      for (const fs::directory_entry& e : fs::directory_iterator(folder))
        EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
    if (::testing::Test::HasFailure()) return;
  }
  std::printf("%d kills, %d with scans recorded, %d in resumed runs\n", kills, with_scans, in_resumed);
  EXPECT_GE(kills, kKills);
  // The moments are spread over the run: most kills found scans recorded, many came in
  // resumed runs.
  EXPECT_GE(with_scans, kKills / 2);
  EXPECT_GE(in_resumed, kKills / 4);
}

TEST(KillResume, ResumingTheSameDatasetTwiceGivesTheSameScans) {
  const fs::path first = fresh_dir("same_a");
  const testing::Outcome r = testing::run_insitu(scan_args(first, 3, false));
  ASSERT_EQ(r.status, 0) << r.output;
  fs::remove(first / "report.json");
  const fs::path second = fresh_dir("same_b");
  fs::remove_all(second);
  fs::copy(first, second, fs::copy_options::recursive);
  std::vector<nlohmann::json> scans;
  std::vector<std::string> models;
  for (const fs::path& dir : {first, second}) {
    const testing::Outcome c = testing::run_insitu(scan_args(dir, 5, true));
    ASSERT_EQ(c.status, 0) << c.output;
    scans.push_back(read_json(dir / "report.json")["scans"]);
    models.push_back(read_bytes(dir / "model.ply"));
  }
  ASSERT_EQ(scans[0].size(), 5u);
  ASSERT_EQ(scans[1].size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(scans[0][i]["joint_deg"], scans[1][i]["joint_deg"]) << "scan " << i;
    EXPECT_EQ(scans[0][i]["kind"], scans[1][i]["kind"]) << "scan " << i;
  }
  EXPECT_TRUE(models[0] == models[1]);
  // The recorded provenance: kinds, and a viewpoint for every modeling scan.
  const nlohmann::json dataset = read_json(first / "dataset" / "dataset.json");
  ASSERT_EQ(dataset["scans"].size(), 5u);
  EXPECT_EQ(dataset["scans"][0]["kind"], "initial");
  for (const nlohmann::json& s : dataset["scans"]) {
    EXPECT_TRUE(s.contains("kind"));
    if (s["kind"] == "modeling") EXPECT_TRUE(s.contains("view_flat_index"));
  }
}

}  // namespace
}  // namespace insitu
