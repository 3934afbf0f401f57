#include "pipeline/scheduler.h"

#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <stop_token>
#include <thread>

namespace insitu {

StageError::StageError(std::string stage, const std::string& original_what)
    : std::runtime_error("stage '" + stage + "': " + original_what), stage_(std::move(stage)) {}

struct Scheduler::Impl {
  using Clock = std::chrono::steady_clock;
  enum class State : char { kWaiting, kReady, kRunning, kDone, kSkipped, kFailed };

  // Whether what stage `s` reads was left unproduced in this run: for one of its required
  // reads, every earlier writer was skipped (a read of the run's starting value has no writers
  // to ask).
  bool inputs_skipped(std::size_t s) const {
    for (const std::vector<std::size_t>& sources : graph_->required_sources(s))
      if (!sources.empty() && std::all_of(sources.begin(), sources.end(), [&](std::size_t w) {
            return state_[w] == State::kSkipped;
          }))
        return true;
    return false;
  }

  Impl(int threads, OnFailure on_failure)
      : threads_(std::max(1, threads)), on_failure_(on_failure) {
    workers_.reserve(static_cast<std::size_t>(threads_ - 1));
    for (int w = 1; w < threads_; ++w)
      workers_.emplace_back([this, w](std::stop_token stop) { pool_main(stop, w); });
  }

  // A pool thread sleeps until run() starts a new generation, then works on it.
  void pool_main(std::stop_token stop, int worker) {
    std::unique_lock lock(mutex_);
    std::uint64_t seen = 0;
    while (cv_.wait(lock, stop, [&] { return generation_ != seen; })) {
      seen = generation_;
      work(lock, worker);
    }
  }

  bool over() const { return running_ == 0 && (stopping_ || ready_count_ == 0); }

  // The loop every worker runs, the calling thread included, until nothing runs or can start.
  // All state is guarded by mutex_ (held on entry and exit); it is released only while a
  // stage runs. Nothing here allocates, so nothing but a stage can throw mid-run.
  void work(std::unique_lock<std::mutex>& lock, int worker) {
    while (!over()) {
      if (stopping_ || ready_count_ == 0) {
        cv_.wait(lock);
        continue;
      }
      if (*should_stop_) {
        bool stop = true;
        try {
          stop = (*should_stop_)();
        } catch (...) {
          condition_error_ = std::current_exception();
        }
        if (stop) {
          stopping_ = true;
          stopped_ = true;
          continue;
        }
      }
      // Earliest-inserted ready stage first: with one worker this replays Kahn's order.
      const std::size_t s = static_cast<std::size_t>(
          std::find(state_.begin(), state_.end(), State::kReady) - state_.begin());
      state_[s] = State::kRunning;
      --ready_count_;
      ++running_;
      Stage& stage = graph_->stage(s);
      BufferStore& buffers = *buffers_;

      const bool skip_for_inputs = inputs_skipped(s);

      lock.unlock();
      const Clock::time_point start = Clock::now();
      std::exception_ptr error;
      bool ran = false;
      try {
        if (!skip_for_inputs && stage.should_run(buffers)) {
          ran = true;
          stage.run(buffers);
        }
      } catch (...) {
        error = std::current_exception();
      }
      const Clock::time_point end = Clock::now();
      lock.lock();

      --running_;
      StageTiming& timing = timings_[s];
      timing.start_ms = std::chrono::duration<double, std::milli>(start - epoch_).count();
      timing.end_ms = std::chrono::duration<double, std::milli>(end - epoch_).count();
      timing.wall_ms = std::chrono::duration<double, std::milli>(end - start).count();
      timing.worker = worker;
      if (error) {
        // Its dependents never become ready: their count of unfinished predecessors stays > 0.
        state_[s] = State::kFailed;
        errors_[s] = error;
        if (on_failure_ == OnFailure::kStopLaunching) stopping_ = true;
      } else {
        state_[s] = ran ? State::kDone : State::kSkipped;
        for (std::size_t next : graph_->successors(s))
          if (--unfinished_predecessors_[next] == 0) {
            state_[next] = State::kReady;
            ++ready_count_;
          }
      }
      cv_.notify_all();
    }
    cv_.notify_all();  // wake the workers still waiting in this run, so they leave it too
  }

  const int threads_;
  const OnFailure on_failure_;

  std::mutex mutex_;
  std::condition_variable_any cv_;  // a new run started, or a stage finished
  std::uint64_t generation_ = 0;    // run() count, so a pool thread sees each new run
  bool in_run_ = false;

  // The current run (guarded by mutex_).
  const StageGraph* graph_ = nullptr;
  BufferStore* buffers_ = nullptr;
  const std::function<bool()>* should_stop_ = nullptr;
  Clock::time_point epoch_{};
  std::vector<State> state_;
  std::vector<std::size_t> unfinished_predecessors_;
  std::vector<StageTiming> timings_;
  std::vector<std::exception_ptr> errors_;
  std::size_t ready_count_ = 0;
  std::size_t running_ = 0;
  bool stopping_ = false;  // no stage may start any more
  bool stopped_ = false;   // because should_stop said so
  std::exception_ptr condition_error_;

  // Last member: destroyed (stop requested, joined) before what the threads use.
  std::vector<std::jthread> workers_;
};

Scheduler::Scheduler(Parallelism parallelism, OnFailure on_failure)
    : impl_(std::make_unique<Impl>(parallelism.threads, on_failure)) {}

Scheduler::~Scheduler() = default;

int Scheduler::threads() const { return impl_->threads_; }

RunResult Scheduler::run(const StageGraph& graph, BufferStore& buffers,
                         const std::function<bool()>& should_stop) {
  Impl& m = *impl_;
  std::unique_lock lock(m.mutex_);
  if (m.in_run_) throw std::logic_error("Scheduler::run() called while a run is going on");

  const std::vector<std::string> missing = graph.missing_buffers(buffers);
  if (!missing.empty()) {
    std::string list;
    for (const auto& b : missing) list += (list.empty() ? "'" : ", '") + b + "'";
    throw std::invalid_argument("BufferStore has no buffer " + list +
                                " (the graph names it; emplace every buffer before a run)");
  }

  const std::size_t n = graph.size();
  m.graph_ = &graph;
  m.buffers_ = &buffers;
  m.should_stop_ = &should_stop;
  m.state_.assign(n, Impl::State::kWaiting);
  m.unfinished_predecessors_.assign(n, 0);
  m.timings_.assign(n, StageTiming{});
  m.errors_.assign(n, nullptr);
  m.ready_count_ = 0;
  m.running_ = 0;
  m.stopping_ = false;
  m.stopped_ = false;
  m.condition_error_ = nullptr;
  for (std::size_t s = 0; s < n; ++s) {
    m.timings_[s].stage = s;
    m.timings_[s].name = graph.name(s);
    m.unfinished_predecessors_[s] = graph.predecessors(s).size();
    if (m.unfinished_predecessors_[s] == 0) {
      m.state_[s] = Impl::State::kReady;
      ++m.ready_count_;
    }
  }
  m.in_run_ = true;
  m.epoch_ = Impl::Clock::now();
  ++m.generation_;
  m.cv_.notify_all();

  m.work(lock, 0);

  // Nothing runs any more; the pool threads only read the state, under the lock we hold.
  m.in_run_ = false;
  m.graph_ = nullptr;
  m.buffers_ = nullptr;
  m.should_stop_ = nullptr;

  const auto failed = std::find_if(m.errors_.begin(), m.errors_.end(),
                                   [](const std::exception_ptr& e) { return e != nullptr; });
  if (failed != m.errors_.end()) {
    const std::string name = m.timings_[static_cast<std::size_t>(failed - m.errors_.begin())].name;
    const std::exception_ptr error = *failed;
    lock.unlock();
    try {
      std::rethrow_exception(error);
    } catch (const std::exception& e) {
      throw StageError(name, e.what());
    } catch (...) {
      throw StageError(name, "unknown exception");
    }
  }
  if (m.condition_error_) {
    const std::exception_ptr error = m.condition_error_;
    lock.unlock();
    std::rethrow_exception(error);
  }

  RunResult result;
  result.status = m.stopped_ ? RunResult::Status::kStopped : RunResult::Status::kCompleted;
  result.epoch = m.epoch_;
  for (std::size_t s = 0; s < n; ++s) {
    if (m.state_[s] == Impl::State::kDone)
      result.timings.push_back(std::move(m.timings_[s]));
    else if (m.state_[s] == Impl::State::kSkipped)
      result.skipped.push_back(graph.name(s));
    else
      result.not_run.push_back(graph.name(s));
  }
  return result;
}

}  // namespace insitu
