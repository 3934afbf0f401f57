#pragma once
/// @file
/// Scheduler: runs the stages of a StageGraph once (one iteration) on a small pool of
/// std::jthread workers, each stage as soon as the writers of everything it reads have
/// finished, and records when and where each stage ran.
///
/// Determinism. With no stop and no failure every stage runs (or is skipped) exactly once,
/// after its predecessors; the graph's edges order every pair of stages that share a buffer
/// with a writer among them as their insertion order does, so the buffers hold what running
/// the stages one after another in insertion order gives, at any thread count (given stages
/// that are deterministic themselves). Among the stages that are ready at once, the
/// earliest-inserted starts first, so one worker runs them in insertion order.
/// Skipping. A ready stage is skipped when every earlier writer of one of its reads (other
/// than Stage::optional_reads()) was skipped, i.e. what it would read was not produced in this
/// run, or when Stage::should_run() says no; either depends on data alone, not on timing. A
/// skipped stage counts as finished for its successors and leaves its buffers as they were.
/// Failures. By default a failure skips exactly the stages that depend on the failed stage
/// (OnFailure::kSkipDependents), so which stages run, and which exception reaches the caller,
/// do not depend on timing or on the thread count.
/// A stop request is different by nature: it arrives at some moment (a signal, a deadline),
/// and which stages had started by then depends on that moment. A decision that must be
/// reproducible (e.g. "the model is complete") belongs in data that later stages read, or in
/// the loop between runs, not in `should_stop`.

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "pipeline/dag.h"
#include "stages/stage.h"

namespace insitu {

/// When and where one stage ran, in milliseconds of the steady clock since RunResult::epoch.
struct StageTiming {
  std::size_t stage = 0;  ///< insertion index in the StageGraph
  std::string name;       ///< Stage::name() (contract §4 stage_ms / trace.json name)
  double start_ms = 0.0;  ///< just before Stage::run() was called
  double end_ms = 0.0;    ///< just after it returned
  double wall_ms = 0.0;   ///< end_ms - start_ms
  int worker = 0;         ///< 0: the thread that called Scheduler::run(); 1..threads-1: the pool
};

/// What one Scheduler::run() did (a failed run throws StageError instead).
struct RunResult {
  enum class Status {
    kCompleted,  ///< every stage ran
    kStopped,    ///< should_stop() said stop; the stages in not_run did not start
  };
  Status status = Status::kCompleted;
  /// The run's time origin (taken as run() starts), to place several runs on one trace.
  std::chrono::steady_clock::time_point epoch{};
  /// One entry per stage that ran, in insertion order (sort by start_ms for a time line).
  std::vector<StageTiming> timings;
  /// Names of the stages that did not run, in insertion order; empty when kCompleted.
  std::vector<std::string> not_run;
  /// Names of the stages that were skipped (Stage::should_run(), or nothing produced for them
  /// to read), in insertion order. They are neither in timings nor in not_run.
  std::vector<std::string> skipped;

  explicit operator bool() const { return status == Status::kCompleted; }
};

/// What the scheduler does after a stage throws. Either way running stages finish, and the
/// failure of the earliest-inserted failed stage is rethrown once nothing runs any more.
enum class OnFailure {
  /// Stages that depend (transitively) on a failed stage do not start; all others still run.
  /// Which stages run and which exception is rethrown do not depend on timing.
  kSkipDependents,
  /// No stage starts after the first failure is seen. Stops sooner, but which stages ran (and
  /// so which of several independent failures happened) can depend on timing.
  kStopLaunching,
};

/// A stage's exception, with the stage attached. what() is "stage 'NAME': ORIGINAL_WHAT"
/// ("unknown exception" for a non-std::exception); nested_ptr() / rethrow_nested() give the
/// original exception unchanged, e.g. to map an InputError to exit status 2:
///   catch (const StageError& e) { try { e.rethrow_nested(); } catch (const InputError&) {...} }
class StageError : public std::runtime_error, public std::nested_exception {
 public:
  /// Must be constructed while the stage's exception is being handled (inside its catch
  /// block): std::nested_exception captures std::current_exception().
  StageError(std::string stage, const std::string& original_what);
  /// Name of the stage that threw.
  const std::string& stage() const { return stage_; }

 private:
  std::string stage_;
};

/// A pool of `parallelism.threads` workers: the calling thread plus threads-1 std::jthreads,
/// kept from run to run. threads <= 1 runs every stage on the calling thread.
/// Not copyable or movable. run() may be called from one thread at a time, and not from
/// inside a stage.
class Scheduler {
 public:
  explicit Scheduler(Parallelism parallelism = {},
                     OnFailure on_failure = OnFailure::kSkipDependents);
  ~Scheduler();
  Scheduler(const Scheduler&) = delete;
  Scheduler& operator=(const Scheduler&) = delete;

  /// Number of workers, counting the calling thread (>= 1).
  int threads() const;

  /// Runs every stage of `graph` once over `buffers`. A stage starts (or is skipped) when all
  /// its predecessors have finished or were skipped; ready stages start earliest-inserted
  /// first. Stage::should_run() is called on the worker that would run the stage, outside the
  /// lock; an exception from it counts as the stage's failure.
  ///
  /// `should_stop` (optional) is asked before each stage starts, under the scheduler's lock
  /// (so never concurrently with itself, but while other stages run: it must not look at
  /// buffers; an atomic flag, a deadline or std::stop_token::stop_requested() are typical).
  /// Once it returns true no stage starts; running stages finish, and the result is kStopped
  /// with the stages that did not run. It is not asked again in this run.
  ///
  /// @throws std::invalid_argument before any stage runs if `buffers` lacks a buffer the graph
  ///   names ("BufferStore has no buffer 'model' (the graph names it)").
  /// @throws StageError if a stage threw (see OnFailure), after every running stage finished.
  ///   If several stages threw, the earliest-inserted one is reported.
  /// @throws whatever `should_stop` threw, unchanged, after running stages finished (a stage
  ///   failure takes precedence).
  /// @throws std::logic_error if called while another run() of this scheduler is going on.
  RunResult run(const StageGraph& graph, BufferStore& buffers,
                const std::function<bool()>& should_stop = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace insitu
