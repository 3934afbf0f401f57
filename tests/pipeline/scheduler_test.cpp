// Scheduler: ordering, real concurrency, stop requests, failures, and results that do not
// depend on the thread count.

#include "pipeline/scheduler.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "schemas/error.h"

namespace insitu {
namespace {

using ::testing::ElementsAre;
using ::testing::MatchesRegex;

// A hang guard, not a timing assertion: a correct scheduler meets every rendezvous within
// microseconds; a serial one never does, and fails after this instead of hanging.
constexpr auto kRendezvousTimeout = std::chrono::seconds(10);

// The made-up buffers of these graphs, named as the stages declare them: ints, and the
// randomised graph's 64-bit words.
constexpr BufferKey<int> key(std::string_view name) { return {name}; }
constexpr BufferKey<std::uint64_t> word_key(std::string_view name) { return {name}; }

class FnStage final : public Stage {
 public:
  FnStage(std::string name, std::vector<std::string> reads, std::vector<std::string> writes,
          std::function<void(BufferStore&)> fn)
      : name_(std::move(name)), reads_(std::move(reads)), writes_(std::move(writes)),
        fn_(std::move(fn)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override { return reads_; }
  std::vector<std::string> writes() const override { return writes_; }
  void run(BufferStore& buffers) override { fn_(buffers); }

 private:
  std::string name_;
  std::vector<std::string> reads_, writes_;
  std::function<void(BufferStore&)> fn_;
};

// Counts arrivals; wait_for() returns whether `count` arrivals happened before the timeout.
class Rendezvous {
 public:
  void arrive() {
    std::lock_guard lock(mutex_);
    ++arrived_;
    cv_.notify_all();
  }
  bool wait_for(int count) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, kRendezvousTimeout, [&] { return arrived_ >= count; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
};

std::vector<std::string> names_of(const RunResult& result) {
  std::vector<std::string> names;
  for (const auto& t : result.timings) names.push_back(t.name);
  return names;
}

const StageTiming& timing_of(const RunResult& result, const std::string& name) {
  for (const auto& t : result.timings)
    if (t.name == name) return t;
  throw std::logic_error("no timing for " + name);
}

class SchedulerThreads : public ::testing::TestWithParam<int> {};

INSTANTIATE_TEST_SUITE_P(Workers, SchedulerThreads, ::testing::Values(1, 2),
                         [](const auto& test) { return std::to_string(test.param) + "_threads"; });

TEST_P(SchedulerThreads, DiamondRunsInDependencyOrder) {
  // seed=3; a = seed+1 = 4; b = 2a = 8; c = a+10 = 14; d = 100b + c = 814.
  FnStage a("A", {"seed"}, {"a"},
            [](BufferStore& s) { s.get(key("a")) = s.get(key("seed")) + 1; });
  FnStage b("B", {"a"}, {"b"}, [](BufferStore& s) { s.get(key("b")) = 2 * s.get(key("a")); });
  FnStage c("C", {"a"}, {"c"}, [](BufferStore& s) { s.get(key("c")) = s.get(key("a")) + 10; });
  FnStage d("D", {"b", "c"}, {"d"},
            [](BufferStore& s) { s.get(key("d")) = 100 * s.get(key("b")) + s.get(key("c")); });
  const StageGraph graph({&a, &b, &c, &d}, {"seed"});
  BufferStore store;
  for (const char* name : {"seed", "a", "b", "c", "d"}) store.emplace(key(name), 0);
  store.get(key("seed")) = 3;

  Scheduler scheduler(Parallelism{GetParam()});
  ASSERT_EQ(scheduler.threads(), GetParam());
  const RunResult result = scheduler.run(graph, store);

  ASSERT_TRUE(result);
  EXPECT_EQ(result.status, RunResult::Status::kCompleted);
  EXPECT_TRUE(result.not_run.empty());
  EXPECT_EQ(store.get(key("d")), 814);
  EXPECT_THAT(names_of(result), ElementsAre("A", "B", "C", "D"));  // insertion order
  for (std::size_t i = 0; i < result.timings.size(); ++i) {
    const StageTiming& t = result.timings[i];
    EXPECT_EQ(t.stage, i);
    EXPECT_GE(t.start_ms, 0.0);
    EXPECT_LE(t.start_ms, t.end_ms);
    EXPECT_NEAR(t.wall_ms, t.end_ms - t.start_ms, 1e-9);
    EXPECT_GE(t.worker, 0);
    EXPECT_LT(t.worker, GetParam());
  }
  const auto &ta = timing_of(result, "A"), &tb = timing_of(result, "B"),
             &tc = timing_of(result, "C"), &td = timing_of(result, "D");
  EXPECT_GE(tb.start_ms, ta.end_ms);
  EXPECT_GE(tc.start_ms, ta.end_ms);
  EXPECT_GE(td.start_ms, tb.end_ms);
  EXPECT_GE(td.start_ms, tc.end_ms);
  if (GetParam() == 1) {
    // One worker, the calling thread, in insertion order: B before C.
    EXPECT_GE(tc.start_ms, tb.end_ms);
    for (const auto& t : result.timings) EXPECT_EQ(t.worker, 0);
  }
}

TEST_P(SchedulerThreads, OneWorkerRunsInInsertionOrder) {
  std::vector<std::string> started;  // one worker: no concurrent access
  auto record = [&](const std::string& name) {
    return [&started, name](BufferStore&) { started.push_back(name); };
  };
  // "late" is independent of everything and inserted last; "sink" needs "mid" and "other".
  FnStage first("first", {}, {"f"}, record("first"));
  FnStage other("other", {}, {"o"}, record("other"));
  FnStage mid("mid", {"f"}, {"m"}, record("mid"));
  FnStage sink("sink", {"m", "o"}, {}, record("sink"));
  FnStage late("late", {}, {"l"}, record("late"));
  const StageGraph graph({&first, &other, &mid, &sink, &late});
  BufferStore store;
  for (const char* name : {"f", "m", "o", "l"}) store.emplace(key(name), 0);
  if (GetParam() != 1) GTEST_SKIP() << "the start order is fixed only with one worker";
  Scheduler(Parallelism{1}).run(graph, store);
  EXPECT_THAT(started, ElementsAre("first", "other", "mid", "sink", "late"));
}

TEST_P(SchedulerThreads, IndependentStagesRunConcurrently) {
  if (GetParam() < 2) GTEST_SKIP() << "needs two workers";
  // Each of P and Q waits until both have started: only possible if they run at once.
  Rendezvous started;
  std::atomic<bool> p_met{false}, q_met{false};
  FnStage p("P", {}, {"p"}, [&](BufferStore&) {
    started.arrive();
    p_met = started.wait_for(2);
  });
  FnStage q("Q", {}, {"q"}, [&](BufferStore&) {
    started.arrive();
    q_met = started.wait_for(2);
  });
  FnStage join("join", {"p", "q"}, {}, [](BufferStore&) {});
  const StageGraph graph({&p, &q, &join});
  BufferStore store;
  store.emplace(key("p"), 0);
  store.emplace(key("q"), 0);

  Scheduler scheduler(Parallelism{GetParam()});
  const RunResult result = scheduler.run(graph, store);
  ASSERT_TRUE(result);
  EXPECT_TRUE(p_met);
  EXPECT_TRUE(q_met);
  EXPECT_NE(timing_of(result, "P").worker, timing_of(result, "Q").worker);
  // They overlapped in time, as recorded.
  EXPECT_LT(timing_of(result, "P").start_ms, timing_of(result, "Q").end_ms);
  EXPECT_LT(timing_of(result, "Q").start_ms, timing_of(result, "P").end_ms);
}

TEST_P(SchedulerThreads, StopRequestStopsBeforeTheNextStage) {
  std::atomic<bool> stop{false};
  int asked = 0;
  FnStage a("A", {}, {"a"}, [&](BufferStore&) { stop = true; });
  FnStage b("B", {"a"}, {"b"}, [](BufferStore&) { ADD_FAILURE() << "B ran after the stop"; });
  FnStage c("C", {"b"}, {}, [](BufferStore&) { ADD_FAILURE() << "C ran after the stop"; });
  const StageGraph graph({&a, &b, &c});
  BufferStore store;
  store.emplace(key("a"), 0);
  store.emplace(key("b"), 0);

  Scheduler scheduler(Parallelism{GetParam()});
  const RunResult result = scheduler.run(graph, store, [&] {
    ++asked;
    return stop.load();
  });
  EXPECT_FALSE(result);
  EXPECT_EQ(result.status, RunResult::Status::kStopped);
  EXPECT_THAT(names_of(result), ElementsAre("A"));
  EXPECT_THAT(result.not_run, ElementsAre("B", "C"));
  EXPECT_EQ(asked, 2);  // before A, before B; not again once it said stop

  // The same scheduler runs the whole graph next time.
  stop = false;
  FnStage quiet_a("A", {}, {"a"}, [](BufferStore&) {});
  FnStage quiet_b("B", {"a"}, {"b"}, [](BufferStore&) {});
  FnStage quiet_c("C", {"b"}, {}, [](BufferStore&) {});
  const RunResult again =
      scheduler.run(StageGraph({&quiet_a, &quiet_b, &quiet_c}), store, [&] { return stop.load(); });
  EXPECT_TRUE(again);
  EXPECT_THAT(names_of(again), ElementsAre("A", "B", "C"));
}

TEST_P(SchedulerThreads, StopBeforeTheFirstStageRunsNothing) {
  FnStage a("A", {}, {"a"}, [](BufferStore&) { ADD_FAILURE() << "A ran"; });
  FnStage b("B", {"a"}, {}, [](BufferStore&) { ADD_FAILURE() << "B ran"; });
  const StageGraph graph({&a, &b});
  BufferStore store;
  store.emplace(key("a"), 0);
  const RunResult result =
      Scheduler(Parallelism{GetParam()}).run(graph, store, [] { return true; });
  EXPECT_EQ(result.status, RunResult::Status::kStopped);
  EXPECT_TRUE(result.timings.empty());
  EXPECT_THAT(result.not_run, ElementsAre("A", "B"));
}

TEST_P(SchedulerThreads, StopLetsRunningStagesFinish) {
  if (GetParam() < 2) GTEST_SKIP() << "needs two workers";
  // P and Q run together; P asks to stop while Q is still running. Q must finish; neither
  // P's nor Q's dependent may start.
  Rendezvous started;
  std::atomic<bool> stop{false}, q_finished{false};
  FnStage p("P", {}, {"p"}, [&](BufferStore&) {
    started.arrive();
    ASSERT_TRUE(started.wait_for(2));
    stop = true;
  });
  FnStage q("Q", {}, {"q"}, [&](BufferStore&) {
    started.arrive();
    ASSERT_TRUE(started.wait_for(2));
    const auto give_up = std::chrono::steady_clock::now() + kRendezvousTimeout;
    while (!stop && std::chrono::steady_clock::now() < give_up) std::this_thread::yield();
    q_finished = true;
  });
  FnStage r("R", {"p"}, {}, [](BufferStore&) { ADD_FAILURE() << "R ran"; });
  FnStage s("S", {"q"}, {}, [](BufferStore&) { ADD_FAILURE() << "S ran"; });
  const StageGraph graph({&p, &q, &r, &s});
  BufferStore store;
  store.emplace(key("p"), 0);
  store.emplace(key("q"), 0);

  const RunResult result =
      Scheduler(Parallelism{GetParam()}).run(graph, store, [&] { return stop.load(); });
  EXPECT_TRUE(q_finished);
  EXPECT_EQ(result.status, RunResult::Status::kStopped);
  EXPECT_THAT(names_of(result), ElementsAre("P", "Q"));
  EXPECT_THAT(result.not_run, ElementsAre("R", "S"));
}

TEST_P(SchedulerThreads, ExceptionNamesTheStageAndKeepsTheOriginal) {
  std::atomic<bool> mesh_ran{false};
  FnStage registration("register", {"scan"}, {"cloud"}, [](BufferStore&) {});
  FnStage integrate("integrate", {"cloud"}, {"model"},
                    [](BufferStore&) { throw std::runtime_error("boom"); });
  FnStage mesh("mesh", {"model"}, {}, [&](BufferStore&) { mesh_ran = true; });
  const StageGraph graph({&registration, &integrate, &mesh}, {"scan"});
  BufferStore store;
  for (const char* name : {"scan", "cloud", "model"}) store.emplace(key(name), 0);

  Scheduler scheduler(Parallelism{GetParam()});
  try {
    scheduler.run(graph, store);
    FAIL() << "no exception";
  } catch (const StageError& e) {
    EXPECT_THAT(e.what(), MatchesRegex("stage 'integrate': boom"));
    EXPECT_EQ(e.stage(), "integrate");
    try {
      e.rethrow_nested();
    } catch (const std::runtime_error& original) {
      EXPECT_STREQ(original.what(), "boom");
    }
  }
  EXPECT_FALSE(mesh_ran);

  // An InputError keeps its type (the CLI maps it to exit status 2).
  FnStage load("load", {}, {"scan"}, [](BufferStore&) {
    throw InputError("dataset.json", "/scans/3/file", "no such file");
  });
  try {
    scheduler.run(StageGraph({&load}), store);
    FAIL() << "no exception";
  } catch (const StageError& e) {
    EXPECT_STREQ(e.what(), "stage 'load': dataset.json: /scans/3/file: no such file");
    EXPECT_THROW(e.rethrow_nested(), InputError);
  }

  // A non-std exception still names the stage.
  FnStage odd("odd", {}, {}, [](BufferStore&) { throw 42; });
  try {
    scheduler.run(StageGraph({&odd}), store);
    FAIL() << "no exception";
  } catch (const StageError& e) {
    EXPECT_STREQ(e.what(), "stage 'odd': unknown exception");
    EXPECT_THROW(e.rethrow_nested(), int);
  }
}

TEST_P(SchedulerThreads, FailureWaitsForRunningStages) {
  if (GetParam() < 2) GTEST_SKIP() << "needs two workers";
  Rendezvous started;
  std::atomic<bool> long_finished{false};
  FnStage failing("failing", {}, {}, [&](BufferStore&) {
    started.arrive();
    ASSERT_TRUE(started.wait_for(2));
    throw std::runtime_error("failed while 'long' runs");
  });
  FnStage long_stage("long", {}, {}, [&](BufferStore&) {
    started.arrive();
    ASSERT_TRUE(started.wait_for(2));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    long_finished = true;
  });
  BufferStore store;
  Scheduler scheduler(Parallelism{GetParam()});
  EXPECT_THROW(scheduler.run(StageGraph({&failing, &long_stage}), store), StageError);
  EXPECT_TRUE(long_finished);  // run() returned only after 'long' was done
}

// Which stages run after a failure, and which failure is reported, must not depend on timing
// or on the thread count: a failure skips exactly its dependents.
TEST(Scheduler, FailuresAreDeterministicAcrossThreadCounts) {
  std::map<int, std::set<std::string>> ran_by_threads;
  std::map<int, std::string> reported_by_threads;
  for (int threads : {1, 2, 3}) {
    for (int repeat = 0; repeat < 20; ++repeat) {
      std::mutex mutex;
      std::set<std::string> ran;
      auto mark = [&](const std::string& name, bool fail) {
        return [&, name, fail](BufferStore&) {
          {
            std::lock_guard lock(mutex);
            ran.insert(name);
          }
          if (fail) throw std::runtime_error(name + " failed");
        };
      };
      // slow_ok -> fail_b -> after_b; fail_c (a source, inserted later) -> after_c; free.
      // With one worker fail_b fails first; with two, fail_c usually fails first. Either way
      // both fail, after_b and after_c are skipped, free runs, and fail_b is reported.
      FnStage slow_ok("slow_ok", {}, {"s"}, [&](BufferStore& s) {
        mark("slow_ok", false)(s);
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      });
      FnStage fail_b("fail_b", {"s"}, {"b"}, mark("fail_b", true));
      FnStage fail_c("fail_c", {}, {"c"}, mark("fail_c", true));
      FnStage after_b("after_b", {"b"}, {}, mark("after_b", false));
      FnStage after_c("after_c", {"c"}, {}, mark("after_c", false));
      FnStage free_stage("free", {}, {}, mark("free", false));
      const StageGraph graph({&slow_ok, &fail_b, &fail_c, &after_b, &after_c, &free_stage});
      BufferStore store;
      for (const char* name : {"s", "b", "c"}) store.emplace(key(name), 0);
      std::string reported;
      try {
        Scheduler(Parallelism{threads}).run(graph, store);
      } catch (const StageError& e) {
        reported = e.stage();
      }
      EXPECT_EQ(reported, "fail_b") << threads << " threads";
      EXPECT_THAT(ran, ElementsAre("fail_b", "fail_c", "free", "slow_ok"))  // std::set: sorted
          << threads << " threads";
    }
  }
}

TEST(Scheduler, StopLaunchingPolicyStopsAtTheFirstFailure) {
  bool b_ran = false;
  FnStage a("a", {}, {}, [](BufferStore&) { throw std::runtime_error("a failed"); });
  FnStage b("b", {}, {}, [&](BufferStore&) { b_ran = true; });
  BufferStore store;
  Scheduler scheduler(Parallelism{1}, OnFailure::kStopLaunching);
  EXPECT_THROW(scheduler.run(StageGraph({&a, &b}), store), StageError);
  EXPECT_FALSE(b_ran);  // one worker: a runs first, then nothing starts

  Scheduler skipping(Parallelism{1}, OnFailure::kSkipDependents);
  EXPECT_THROW(skipping.run(StageGraph({&a, &b}), store), StageError);
  EXPECT_TRUE(b_ran);  // b does not depend on a
}

// A graph of integer "hash" stages that read, overwrite and update buffers in place, some
// before and some after other writers of the same buffer. Its meaning is running the stages one
// after another in insertion order (the reference below calls them in a plain loop, with no
// scheduler and no graph); every thread count must give the same buffers, over repeated runs
// on one scheduler.
TEST(Scheduler, ResultsEqualTheStagesRunInInsertionOrder) {
  struct Spec {
    std::string name;
    std::vector<std::string> reads;
    std::string write;
  };
  // v1 and v3 are read before they are written (their values from the start of the run), v2
  // and v5 have several writers, s5, s6 and s11 update in place.
  const std::vector<Spec> specs = {
      {"s1", {"in", "v1"}, "v2"},  {"s2", {"v2", "v3"}, "v4"},       {"s3", {"in"}, "v1"},
      {"s4", {"v4"}, "v5"},        {"s5", {"v1", "v2"}, "v2"},       {"s6", {"v5", "v4"}, "v5"},
      {"s7", {"v2"}, "v6"},        {"s8", {"v5", "v6", "v1"}, "v3"}, {"s9", {"v3"}, "v7"},
      {"s10", {"v2"}, "v5"},       {"s11", {"v7", "v5"}, "v7"},
  };
  const auto mix = [](std::uint64_t h, std::uint64_t v) {
    return (h ^ v) * 1099511628211ull;  // FNV-1a step
  };
  const auto step = [mix](const Spec& spec, BufferStore& s) {
    std::uint64_t h = 1469598103934665603ull ^ std::hash<std::string>{}(spec.name);
    for (const auto& r : spec.reads) h = mix(h, s.get(word_key(r)));
    s.get(word_key(spec.write)) = h;
  };
  const std::vector<std::string> buffers = {"in", "v1", "v2", "v3", "v4", "v5", "v6", "v7"};
  const auto fill = [&](BufferStore& store) {
    std::uint64_t start = 0x9e3779b97f4a7c15ull;
    for (const auto& b : buffers) store.emplace(word_key(b), start++);
  };
  BufferStore reference;
  fill(reference);
  for (const Spec& spec : specs) step(spec, reference);

  std::vector<std::unique_ptr<FnStage>> stages;
  std::vector<Stage*> pointers;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const Spec spec = specs[i];
    // Deterministic per-stage delays make the interleavings vary between stages.
    const auto delay = std::chrono::microseconds(200 * ((i * 7) % 5));
    stages.push_back(std::make_unique<FnStage>(
        spec.name, spec.reads, std::vector<std::string>{spec.write},
        [spec, step, delay](BufferStore& s) {
          std::this_thread::sleep_for(delay);
          step(spec, s);
        }));
    pointers.push_back(stages.back().get());
  }
  const StageGraph graph(pointers, {"in", "v1", "v3", "v5", "v7"});

  for (int threads : {1, 2, 4}) {
    Scheduler scheduler(Parallelism{threads});
    for (int repeat = 0; repeat < 10; ++repeat) {
      BufferStore store;
      fill(store);
      const RunResult result = scheduler.run(graph, store);
      ASSERT_TRUE(result);
      ASSERT_EQ(result.timings.size(), specs.size());
      for (const auto& buffer : buffers)
        EXPECT_EQ(store.get(word_key(buffer)), reference.get(word_key(buffer)))
            << buffer << ", " << threads << " threads";
      // Every stage started after all its predecessors ended, by the recorded times.
      for (std::size_t s = 0; s < graph.size(); ++s)
        for (std::size_t p : graph.predecessors(s))
          EXPECT_GE(result.timings[s].start_ms, result.timings[p].end_ms);
    }
  }
}

// A stage that runs only when the buffer "go" holds a non-zero value.
class GatedFnStage final : public Stage {
 public:
  GatedFnStage(std::string name, std::vector<std::string> reads, std::vector<std::string> writes,
               std::function<void(BufferStore&)> fn)
      : inner_(std::move(name), std::move(reads), std::move(writes), std::move(fn)) {}
  std::string name() const override { return inner_.name(); }
  std::vector<std::string> reads() const override {
    std::vector<std::string> r = inner_.reads();
    r.push_back("go");
    return r;
  }
  std::vector<std::string> writes() const override { return inner_.writes(); }
  bool should_run(const BufferStore& buffers) const override {
    return buffers.get(key("go")) != 0;
  }
  void run(BufferStore& buffers) override { inner_.run(buffers); }

 private:
  FnStage inner_;
};

// What a skipped stage leaves: its buffers as they were; the stages that would read what only
// it produces are skipped too; a stage whose buffer an earlier writer that ran produced runs.
TEST(Scheduler, SkippedStagesAndWhatTheySkipAreTheSameAtAnyThreadCount) {
  for (int threads : {1, 2, 3}) {
    for (int go : {0, 1}) {
      std::mutex mutex;
      std::set<std::string> ran;
      auto mark = [&](const std::string& name, std::function<void(BufferStore&)> body) {
        return [&, name, body](BufferStore& s) {
          {
            std::lock_guard lock(mutex);
            ran.insert(name);
          }
          body(s);
        };
      };
      FnStage decide("decide", {}, {"go"},
                     mark("decide", [go](BufferStore& s) { s.get(key("go")) = go; }));
      FnStage plan("plan", {}, {"plan"},
                   mark("plan", [](BufferStore& s) { s.get(key("plan")) = 1; }));
      GatedFnStage second("second", {"plan"}, {"plan", "extra"},
                          mark("second", [](BufferStore& s) {
                            s.get(key("plan")) = 2;
                            s.get(key("extra")) = 5;
                          }));
      FnStage use_extra("use_extra", {"extra"}, {"used"}, mark("use_extra", [](BufferStore& s) {
                          s.get(key("used")) = s.get(key("extra"));
                        }));
      FnStage then("then", {"used"}, {"then"}, mark("then", [](BufferStore& s) {
                     s.get(key("then")) = s.get(key("used")) + 1;
                   }));
      FnStage use_plan("use_plan", {"plan"}, {"chosen"}, mark("use_plan", [](BufferStore& s) {
                         s.get(key("chosen")) = 10 * s.get(key("plan"));
                       }));
      const StageGraph graph({&decide, &plan, &second, &use_extra, &then, &use_plan});
      BufferStore store;
      for (const char* name : {"go", "plan", "extra", "used", "then", "chosen"})
        store.emplace(key(name), -1);
      const RunResult result = Scheduler(Parallelism{threads}).run(graph, store);
      ASSERT_TRUE(result);
      if (go) {
        EXPECT_THAT(result.skipped, ElementsAre());
        EXPECT_EQ(store.get(key("chosen")), 20);
        EXPECT_EQ(store.get(key("then")), 6);
      } else {
        EXPECT_THAT(result.skipped, ElementsAre("second", "use_extra", "then"))
            << threads << " threads";
        EXPECT_THAT(ran, ElementsAre("decide", "plan", "use_plan"));  // std::set: sorted
        EXPECT_EQ(store.get(key("chosen")), 10);  // the plan as the first writer left it
        EXPECT_EQ(store.get(key("extra")), -1);   // as it was before the run
        EXPECT_EQ(store.get(key("then")), -1);
      }
      EXPECT_EQ(result.timings.size() + result.skipped.size(), graph.size());
      EXPECT_TRUE(result.not_run.empty());
    }
  }
}

// A stage that joins two branches reads both; the one that was not taken does not skip it.
class JoinStage final : public Stage {
 public:
  std::string name() const override { return "join"; }
  std::vector<std::string> reads() const override { return {"go", "first", "second"}; }
  std::vector<std::string> optional_reads() const override { return {"first", "second"}; }
  std::vector<std::string> writes() const override { return {"joined"}; }
  void run(BufferStore& s) override {
    s.get(key("joined")) = s.get(key("go")) ? s.get(key("second")) : s.get(key("first"));
  }
};

TEST(Scheduler, AnOptionalReadOfAnUnproducedBufferDoesNotSkip) {
  for (int threads : {1, 2}) {
    for (int go : {0, 1}) {
      FnStage decide("decide", {}, {"go"}, [go](BufferStore& s) { s.get(key("go")) = go; });
      GatedFnStage second("second_branch", {}, {"second"},
                          [](BufferStore& s) { s.get(key("second")) = 2; });
      // The first branch runs only when the second does not.
      class NotGo final : public Stage {
       public:
        std::string name() const override { return "first_branch"; }
        std::vector<std::string> reads() const override { return {"go"}; }
        std::vector<std::string> writes() const override { return {"first"}; }
        bool should_run(const BufferStore& s) const override { return s.get(key("go")) == 0; }
        void run(BufferStore& s) override { s.get(key("first")) = 1; }
      } first;
      JoinStage join;
      const StageGraph graph({&decide, &first, &second, &join});
      BufferStore store;
      for (const char* name : {"go", "first", "second", "joined"}) store.emplace(key(name), -1);
      const RunResult result = Scheduler(Parallelism{threads}).run(graph, store);
      EXPECT_THAT(result.skipped, ElementsAre(go ? "first_branch" : "second_branch"));
      EXPECT_EQ(store.get(key("joined")), go ? 2 : 1);
    }
  }
}

TEST(Scheduler, MissingBufferIsRefusedBeforeAnyStageRuns) {
  bool ran = false;
  FnStage a("a", {"scan"}, {"model"}, [&](BufferStore&) { ran = true; });
  const StageGraph graph({&a}, {"scan"});
  BufferStore store;
  store.emplace(key("scan"), 0);
  Scheduler scheduler;
  try {
    scheduler.run(graph, store);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), MatchesRegex("BufferStore has no buffer 'model' .*"));
  }
  EXPECT_FALSE(ran);
}

TEST(Scheduler, RunFromInsideAStageIsRefused) {
  Scheduler scheduler(Parallelism{2});
  FnStage inner("inner", {}, {}, [](BufferStore&) {});
  const StageGraph inner_graph({&inner});
  FnStage outer("outer", {}, {}, [&](BufferStore& s) { scheduler.run(inner_graph, s); });
  BufferStore store;
  try {
    scheduler.run(StageGraph({&outer}), store);
    FAIL() << "no exception";
  } catch (const StageError& e) {
    EXPECT_THAT(e.what(), MatchesRegex("stage 'outer': Scheduler::run.. called while a run .*"));
  }
}

TEST(Scheduler, StopConditionExceptionPropagatesUnchanged) {
  FnStage a("a", {}, {}, [](BufferStore&) {});
  BufferStore store;
  Scheduler scheduler(Parallelism{2});
  EXPECT_THROW(scheduler.run(StageGraph({&a}), store,
                             []() -> bool { throw std::out_of_range("condition"); }),
               std::out_of_range);
}

TEST(Scheduler, EmptyGraphAndThreadCounts) {
  BufferStore store;
  const RunResult result = Scheduler().run(StageGraph({}), store);
  EXPECT_TRUE(result);
  EXPECT_TRUE(result.timings.empty());
  EXPECT_EQ(Scheduler().threads(), Parallelism{}.threads);
  EXPECT_EQ(Scheduler(Parallelism{0}).threads(), 1);
  EXPECT_EQ(Scheduler(Parallelism{-3}).threads(), 1);
  EXPECT_EQ(Scheduler(Parallelism{3}).threads(), 3);
}

}  // namespace
}  // namespace insitu
