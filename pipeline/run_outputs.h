#pragma once
/// @file
/// What `scan` and `process` write when a run ends (contract section 4), in one place, so that
/// both write the same files in the same way: model.ply, mesh.ply, surface.ply, workspace.bt,
/// trace.json, report.json and report.html, each atomically.

#include <chrono>
#include <filesystem>

#include "pipeline/perception.h"
#include "pipeline/report.h"
#include "pipeline/report_html.h"
#include "pipeline/scheduler.h"
#include "pipeline/trace.h"

namespace insitu {

/// Writes the outputs of a finished run to `out_dir` (which exists). `meshed` is the run of the
/// mesh stage over the final model (its time is counted in the last scan's stage_ms and shown
/// on the trace); the report's wall time runs from `started` to now; each scan's model pose is
/// taken from `perception` (update_model_poses()). `html` gives what report.html draws besides
/// the report, the model and the map, which are filled in here.
void write_run_outputs(const std::filesystem::path& out_dir, const Perception& perception,
                       const RunResult& meshed, std::chrono::steady_clock::time_point started,
                       TraceRecorder& trace, RunReport& report, ReportHtmlInputs html);

}  // namespace insitu
