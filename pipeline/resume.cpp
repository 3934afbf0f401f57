#include "pipeline/resume.h"

#include <algorithm>
#include <string>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/faults.h"
#include "schemas/error.h"

namespace insitu {

std::optional<Dataset> read_dataset_to_resume(const std::filesystem::path& dataset_dir,
                                              const Scene& scene) {
  std::error_code ec;
  if (!std::filesystem::exists(dataset_dir / "dataset.json", ec)) return std::nullopt;
  Dataset recorded = read_dataset(dataset_dir);
  const std::string file = (dataset_dir / "dataset.json").string();

  // Compared through their JSON forms, which is how the dataset stored the scene's values
  // (doubles round-trip exactly).
  Dataset expected;
  expected.scanner = scene.scanner;
  expected.workspace = scene.workspace;
  expected.object_bbox = scene.object_bbox;
  expected.range_scale_m = recorded.range_scale_m;
  Dataset header = recorded;
  header.scans.clear();
  const nlohmann::json want = dataset_to_json(expected);
  const nlohmann::json have = dataset_to_json(header);
  for (const char* key : {"scanner", "workspace", "object_bbox"}) {
    if (want[key] != have[key])
      throw InputError(file, std::string("/") + key,
                       std::string("recorded with a ") + key + " other than the scene's (" +
                           scene.file.string() + "): --resume continues a run of the same scene");
  }
  // A run that moved its base would have to be resumed at that base, with the station's
  // registration and roadmap rebuilt: not supported (README "Base stations").
  for (std::size_t i = 0; i < recorded.scans.size(); ++i)
    if (recorded.scans[i].placement)
      throw InputError(file, "/scans/" + std::to_string(i) + "/base_placement",
                       "the recorded run moved the arm's base to another station; --resume "
                       "does not continue such a run (process rebuilds its model)");
  if (!recorded.scans.empty() && !recorded.scans[0].origin.kind.empty() &&
      recorded.scans[0].origin.kind != "initial")
    throw InputError(file, "/scans/0/kind", "the first scan of a run must be \"initial\"");
  for (std::size_t i = 1; i < recorded.scans.size(); ++i)
    if (recorded.scans[i].origin.kind == "initial")
      throw InputError(file, "/scans/" + std::to_string(i) + "/kind",
                       "only the first scan of a run is \"initial\"");
  return recorded;
}

namespace {

// "NAME.tmp.PID", as write_file_atomically() names its temporaries.
bool is_temporary_name(const std::string& name) {
  const std::size_t at = name.rfind(".tmp.");
  if (at == std::string::npos || at == 0 || at + 5 == name.size()) return false;
  return std::all_of(name.begin() + static_cast<std::ptrdiff_t>(at + 5), name.end(),
                     [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

std::size_t remove_stale_temporaries(const std::filesystem::path& dir) {
  std::size_t removed = 0;
  for (const std::filesystem::path& folder : {dir, dir / "scans"}) {
    std::error_code ec;
    std::vector<std::filesystem::path> stale;
    for (std::filesystem::directory_iterator it(folder, ec), end; !ec && it != end;
         it.increment(ec)) {
      if (it->is_regular_file(ec) && is_temporary_name(it->path().filename().string()))
        stale.push_back(it->path());
    }
    for (const std::filesystem::path& p : stale) removed += std::filesystem::remove(p, ec) ? 1 : 0;
  }
  return removed;
}

ScanKind recorded_kind(const DatasetScan& scan, std::size_t index) {
  if (scan.origin.kind == "initial") return ScanKind::kInitial;
  if (scan.origin.kind == "modeling") return ScanKind::kModeling;
  if (scan.origin.kind == "exploration") return ScanKind::kExploration;
  return index == 0 ? ScanKind::kInitial : ScanKind::kExploration;
}

bool replay_recorded_scans(const Dataset& dataset, ScanLoop& loop, ModelEvaluator* evaluator,
                           EmptyScanWatch& empty, TraceRecorder& trace, RunReport& report) {
  bool stopped = false;
  for (std::size_t i = 0; i < dataset.scans.size(); ++i) {
    const DatasetScan& recorded = dataset.scans[i];
    const Scan scan = read_scan(dataset, i);
    ScanRecord entry;
    entry.index = scan.index;
    entry.kind = recorded_kind(recorded, i);
    entry.joint_rad = scan.joint_rad;
    entry.X_WS = scan.X_WS;
    entry.path_length_rad = recorded.origin.path_length_rad.value_or(0.0);
    entry.motion_s = recorded.origin.motion_s;
    entry.scan_s = recorded.origin.scan_s;
    // As the live loop did after this scan: a modeling scan's targets get their attempt and
    // its viewpoint is visited (stages/attempts.h); a dataset without kinds counts none.
    ScanOrigin origin = recorded.origin;
    origin.kind = to_string(entry.kind);
    trace.add_run(loop.replay(scan, origin), entry.index, "replay", entry.stage_ms);
    loop.perception().describe(&entry);
    if (evaluator) entry.coverage = evaluator->evaluate(loop.perception().model()).coverage;
    stopped = false;
    if (std::optional<FaultRecord> fault = empty.observe(scan.image, entry.index)) {
      stopped = fault->action == "stopped";
      report.faults.push_back(std::move(*fault));
    }
    report.scans.push_back(std::move(entry));
  }
  return stopped;
}

}  // namespace insitu
