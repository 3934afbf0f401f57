#pragma once
/// @file
/// trace.json: per-stage timings in the Chrome trace-event format (opens in Perfetto and
/// chrome://tracing). One complete ("X") event per stage run, on the track of the worker that
/// ran it, with the iteration and phase as arguments.

#include <chrono>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/scheduler.h"

namespace insitu {

class TraceRecorder {
 public:
  TraceRecorder() : epoch_(std::chrono::steady_clock::now()) {}

  /// Adds the stages of one Scheduler::run(), placed on the recorder's time line.
  void add_run(const RunResult& run, int iteration, const std::string& phase);
  /// Same, and adds each stage's wall time to `stage_ms` (report.json's per-scan stage_ms).
  void add_run(const RunResult& run, int iteration, const std::string& phase,
               std::map<std::string, double>& stage_ms);

  std::size_t size() const { return events_.size(); }
  nlohmann::json to_json() const;
  /// Writes the trace atomically. @throws std::runtime_error on I/O failure.
  void write(const std::filesystem::path& file) const;

 private:
  std::chrono::steady_clock::time_point epoch_;
  std::vector<nlohmann::json> events_;
};

}  // namespace insitu
