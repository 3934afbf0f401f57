// trace.json: a valid Chrome trace whose slices nest properly, per track and per iteration, and
// whose stage times are report.json's; stages the DAG ran at once lie on different tracks.

#include "pipeline/trace.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/dag.h"
#include "pipeline/scan_run.h"
#include "pipeline/scheduler.h"
#include "stages/stage_names.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// Times are microseconds as doubles; one run's ends and the next one's starts may round to
// within this of each other.
constexpr double kToleranceUs = 1e-3;

struct Slice {
  std::string name;
  double begin_us = 0, end_us = 0;
  int tid = 0;
  int iteration = 0;
  std::string phase;
};

// Checks everything a trace must satisfy whatever ran; returns the X events.
std::vector<Slice> check_trace(const json& trace) {
  std::vector<Slice> slices;
  EXPECT_TRUE(trace.is_object());
  EXPECT_TRUE(trace.contains("traceEvents") && trace["traceEvents"].is_array());
  if (!trace.is_object() || !trace.contains("traceEvents")) return slices;
  std::set<int> named_tids;
  const std::set<std::string> phases = {"initial", "modeling", "exploration", "planning", "final"};
  for (const json& e : trace["traceEvents"]) {
    EXPECT_TRUE(e.contains("ph")) << e.dump();
    if (e["ph"] == "M") {
      if (e["name"] == "thread_name") {
        named_tids.insert(e["tid"].get<int>());
        EXPECT_TRUE(e["args"]["name"].is_string()) << e.dump();
      }
      continue;
    }
    EXPECT_EQ(e["ph"], "X") << e.dump();
    for (const char* key : {"name", "ts", "dur", "pid", "tid", "args"})
      EXPECT_TRUE(e.contains(key)) << key << " missing in " << e.dump();
    EXPECT_TRUE(e["args"].contains("iteration") && e["args"]["iteration"].is_number_integer())
        << e.dump();
    EXPECT_TRUE(e["args"].contains("phase") && phases.count(e["args"]["phase"].get<std::string>()))
        << e.dump();
    EXPECT_GE(e["dur"].get<double>(), 0.0) << e.dump();
    const double ts = e["ts"].get<double>();
    slices.push_back({e["name"].get<std::string>(), ts, ts + e["dur"].get<double>(),
                      e["tid"].get<int>(), e["args"]["iteration"].get<int>(),
                      e["args"]["phase"].get<std::string>()});
  }
  std::map<int, std::vector<const Slice*>> by_tid;
  for (const Slice& s : slices) {
    by_tid[s.tid].push_back(&s);
    EXPECT_TRUE(named_tids.count(s.tid)) << "track " << s.tid << " has no thread_name";
  }
  // On each track: slices either nest or follow each other (what Perfetto requires).
  for (auto& [tid, list] : by_tid) {
    std::stable_sort(list.begin(), list.end(), [](const Slice* a, const Slice* b) {
      return a->begin_us < b->begin_us ||
             (a->begin_us == b->begin_us && a->end_us > b->end_us);
    });
    std::vector<const Slice*> open;
    for (const Slice* s : list) {
      while (!open.empty() && open.back()->end_us <= s->begin_us + kToleranceUs) open.pop_back();
      if (!open.empty()) {
        EXPECT_LE(s->end_us, open.back()->end_us + kToleranceUs)
            << "on track " << tid << ", '" << s->name << "' overlaps '" << open.back()->name
            << "' without nesting in it";
      }
      open.push_back(s);
    }
  }
  // Iterations: one slice each on the iteration track, in order, one after the other; every
  // other slice inside its iteration's.
  std::map<int, const Slice*> iteration_slice;
  const Slice* previous = nullptr;
  for (const Slice* s : by_tid[TraceRecorder::kIterationTrack]) {
    EXPECT_EQ(s->name.rfind("iteration " + std::to_string(s->iteration) + " (" + s->phase + ")", 0), 0u)
        << s->name;
    EXPECT_TRUE(iteration_slice.emplace(s->iteration, s).second) << "two slices for " << s->name;
    if (previous) {
      EXPECT_GT(s->iteration, previous->iteration) << "iterations out of order";
      EXPECT_GE(s->begin_us + kToleranceUs, previous->end_us) << s->name << " overlaps";
    }
    previous = s;
  }
  for (const Slice& s : slices) {
    if (s.tid == TraceRecorder::kIterationTrack) continue;
    const auto it = iteration_slice.find(s.iteration);
    if (it == iteration_slice.end()) {
      ADD_FAILURE() << "'" << s.name << "' of iteration " << s.iteration << " has no iteration";
      continue;
    }
    EXPECT_GE(s.begin_us + kToleranceUs, it->second->begin_us) << s.name << " " << s.iteration;
    EXPECT_LE(s.end_us, it->second->end_us + kToleranceUs) << s.name << " " << s.iteration;
  }
  return slices;
}

// A stage that calls a function.
class FnStage final : public Stage {
 public:
  FnStage(std::string name, std::vector<std::string> reads, std::vector<std::string> writes,
          std::function<void()> fn = [] {})
      : name_(std::move(name)), reads_(std::move(reads)), writes_(std::move(writes)),
        fn_(std::move(fn)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override { return reads_; }
  std::vector<std::string> writes() const override { return writes_; }
  void run(BufferStore&) override { fn_(); }

 private:
  std::string name_;
  std::vector<std::string> reads_, writes_;
  std::function<void()> fn_;
};

// Both arrivals of a round must be inside their stages at once: left and right overlap in time.
// The timeout only guards against a hang (a serial scheduler never meets it).
class Meeting {
 public:
  void meet() {
    std::unique_lock lock(mutex_);
    const int round = arrived_++ / 2;
    cv_.notify_all();
    met_ = cv_.wait_for(lock, std::chrono::seconds(10), [&] { return arrived_ >= 2 * (round + 1); }) && met_;
  }
  bool met() const { return met_; }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
  bool met_ = true;
};

TEST(TraceTest, ConcurrentStagesOnTheirOwnTracksInsideTheirIterations) {
  Meeting meeting;
  FnStage top("top", {}, {"x"});
  FnStage left("left", {"x"}, {"l"}, [&] { meeting.meet(); });
  FnStage right("right", {"x"}, {"r"}, [&] { meeting.meet(); });
  FnStage bottom("bottom", {"l", "r"}, {"y"});
  const StageGraph graph({&top, &left, &right, &bottom});
  BufferStore buffers;
  for (const char* b : {"x", "l", "r", "y"}) buffers.emplace(BufferKey<int>{b}, 0);
  Scheduler scheduler(Parallelism{2});
  TraceRecorder trace;
  std::map<std::string, double> stage_ms;
  for (int iteration = 0; iteration < 3; ++iteration) {
    trace.add_run(scheduler.run(graph, buffers), iteration, "modeling", stage_ms);
    trace.add_run(scheduler.run(graph, buffers), iteration, iteration == 2 ? "final" : "planning");
  }
  ASSERT_TRUE(meeting.met());
  EXPECT_EQ(trace.size(), 24u);
  EXPECT_EQ(trace.last_iteration(), 2);
  EXPECT_THROW(trace.add_run(scheduler.run(graph, buffers), 1, "modeling"), std::logic_error);

  const std::vector<Slice> slices = check_trace(trace.to_json());
  ASSERT_EQ(slices.size(), 3u + 24u);
  int overlapping_pairs = 0;
  for (const Slice& a : slices)
    for (const Slice& b : slices)
      if (a.name == "left" && b.name == "right" && a.iteration == b.iteration &&
          a.begin_us < b.end_us && b.begin_us < a.end_us) {
        ++overlapping_pairs;
        EXPECT_NE(a.tid, b.tid) << "concurrent stages share a track";
      }
  EXPECT_EQ(overlapping_pairs, 6);  // both runs of each of the three iterations
  // No phase was set: "planning" for an iteration that planned, else its first stage's.
  for (const Slice& s : slices) {
    if (s.tid != TraceRecorder::kIterationTrack) continue;
    EXPECT_EQ(s.phase, s.iteration < 2 ? "planning" : "modeling") << s.name;
  }
  // stage_ms holds the first run of each iteration, the same durations as the slices'.
  double left_us = 0;
  for (const Slice& s : slices)
    if (s.name == "left" && s.phase == "modeling") left_us += s.end_us - s.begin_us;
  EXPECT_NEAR(stage_ms.at("left") * 1000.0, left_us, 1e-3);
}

TEST(TraceTest, ShortMugScanGivesAWellFormedTraceMatchingTheReport) {
  const fs::path out = fs::temp_directory_path() / "insitu_trace_test_mug";
  fs::remove_all(out);
  ScanOptions options;
  options.scene_file = fs::path(INSITU_DATASETS_DIR) / "scenes/mug.json";
  options.out_dir = out;
  options.max_scans = 3;
  options.threads = 2;
  options.quiet = true;
  const RunReport report = run_scan(options);
  ASSERT_EQ(report.scans.size(), 3u);

  std::ifstream in(out / "trace.json");
  const json trace = json::parse(in);
  const std::vector<Slice> slices = check_trace(trace);

  // Per iteration: the stages' durations add up to the scan's stage_ms (iteration i took scan
  // i; the final mesh sits in the last), and the executor's move and scan are slices.
  std::map<int, std::map<std::string, double>> ms;
  std::set<std::string> phases;
  std::map<int, std::string> iteration_phase;
  for (const Slice& s : slices) {
    if (s.tid == TraceRecorder::kIterationTrack) {
      iteration_phase[s.iteration] = s.phase;
      continue;
    }
    ms[s.iteration][s.name] += (s.end_us - s.begin_us) / 1000.0;
    phases.insert(s.phase);
  }
  ASSERT_EQ(ms.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE(i);
    EXPECT_TRUE(ms[i].count(stage_name::kMove) && ms[i].count(stage_name::kScan));
    EXPECT_EQ(iteration_phase[i], to_string(report.scans[i].kind));
    EXPECT_EQ(ms[i].size(), report.scans[i].stage_ms.size());
    for (const auto& [name, value] : report.scans[i].stage_ms)
      EXPECT_NEAR(ms[i][name], value, 1e-6) << name;
  }
  EXPECT_TRUE(ms[0].count(stage_name::kRegister) && ms[1].count(stage_name::kNbv) &&
              ms[2].count(stage_name::kMesh));
  EXPECT_FALSE(ms[0].count(stage_name::kNbv));  // the initial scan is not planned
  // Every stage the run had is one of stages/stage_names.h (report.json's stage_ms keys).
  for (const auto& [iteration, stages] : ms)
    for (const auto& [name, value] : stages) EXPECT_NE(find_stage(name), nullptr) << name;
  // One graph per iteration: its planners, motion, scan and perception carry its kind.
  EXPECT_TRUE(phases.count("initial") && phases.count("final"));
  EXPECT_FALSE(phases.count("planning"));
  fs::remove_all(out);
}

}  // namespace
}  // namespace insitu
