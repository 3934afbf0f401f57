#include "pipeline/trace.h"

#include "schemas/atomic_file.h"

namespace insitu {

void TraceRecorder::add_run(const RunResult& run, int iteration, const std::string& phase) {
  const double offset_us =
      std::chrono::duration<double, std::micro>(run.epoch - epoch_).count();
  for (const StageTiming& t : run.timings) {
    events_.push_back({{"name", t.name},
                       {"cat", "stage"},
                       {"ph", "X"},
                       {"ts", offset_us + 1000.0 * t.start_ms},
                       {"dur", 1000.0 * t.wall_ms},
                       {"pid", 1},
                       {"tid", t.worker},
                       {"args", {{"iteration", iteration}, {"phase", phase}}}});
  }
}

void TraceRecorder::add_run(const RunResult& run, int iteration, const std::string& phase,
                            std::map<std::string, double>& stage_ms) {
  add_run(run, iteration, phase);
  for (const StageTiming& t : run.timings) stage_ms[t.name] += t.wall_ms;
}

nlohmann::json TraceRecorder::to_json() const {
  nlohmann::json events = nlohmann::json::array();
  events.push_back({{"name", "process_name"}, {"ph", "M"}, {"pid", 1}, {"args", {{"name", "insitu"}}}});
  for (const auto& e : events_) events.push_back(e);
  return {{"traceEvents", events}, {"displayTimeUnit", "ms"}};
}

void TraceRecorder::write(const std::filesystem::path& file) const {
  write_file_atomically(file, to_json().dump() + "\n");
}

}  // namespace insitu
