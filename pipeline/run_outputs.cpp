#include "pipeline/run_outputs.h"

#include "schemas/mesh_io.h"

namespace insitu {

void write_run_outputs(const std::filesystem::path& out_dir, const Perception& perception,
                       const RunResult& meshed, std::chrono::steady_clock::time_point started,
                       TraceRecorder& trace, RunReport& report, ReportHtmlInputs html) {
  std::map<std::string, double> unused_ms;  // a run without scans has no entry to count it in
  trace.add_run(meshed, std::max(0, trace.last_iteration()), "final",
                report.scans.empty() ? unused_ms : report.scans.back().stage_ms);
  report.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  perception.update_model_poses(&report.scans);
  write_ply_points(out_dir / "model.ply", perception.model());
  write_ply_mesh(out_dir / "mesh.ply", perception.mesh_result().mesh);
  write_ply_mesh(out_dir / "surface.ply", perception.surface().mesh, perception.surface().normals);
  write_octomap_bt(perception.map(), out_dir / "workspace.bt");
  trace.write(out_dir / "trace.json");
  write_report(out_dir / "report.json", report);
  html.report = &report;
  html.model = &perception.model();
  html.map = &perception.map();
  write_report_html(out_dir / "report.html", html);
}

}  // namespace insitu
