#pragma once
/// @file
/// report.html: one self-contained page (inline CSS, JS, SVG and PNG data: URIs; opens offline)
/// that shows a run -- a table of the scans, plots (pipeline/plots.h: target patches per scan as
/// in the paper's Fig. 8, coverage per scan, stacked stage times per iteration), pictures
/// (pipeline/report_pictures.h: the model after selected scans; the arm at selected views with
/// the scanner's field of view, in the true scene, as in Figs. 6 and 7), and an interactive 3-D
/// view (three.js, embedded at build time) of the final model and the map's occupied voxels.
/// The page is web/report.html (embedded at build time) with its placeholders filled in.

#include <filesystem>
#include <string>
#include <vector>

#include "kernels/parallel.h"
#include "pipeline/report.h"
#include "pipeline/sim/world.h"
#include "schemas/point_set.h"
#include "schemas/robot_config.h"
#include "schemas/scanner_config.h"
#include "schemas/voxel_grid.h"

namespace insitu {

/// What the page is made from. The pointers must stay valid during the call.
///
/// The model only grows and its points never move (stages/integrate.h: appended in scan order,
/// first seen wins), so the model after scan k is the first report->scans[k].model_points
/// points of the final model, and a point's index tells which scan first saw it: the page's
/// snapshots are re-derived from the final model, none is kept during the run. If the counts
/// do not fit that (not non-decreasing, or beyond the final model), the model pictures show
/// the final model only.
struct ReportHtmlInputs {
  const RunReport* report = nullptr;  ///< required
  const PointSet* model = nullptr;    ///< required: the final model, world frame
  const VoxelGrid* map = nullptr;     ///< required: the final workspace map
  Aabb object_bbox;                   ///< world frame: frames the model pictures
  /// Robot, scanner and the true world, for the pictures of the arm at its views: given by
  /// `scan`; null for `process` (a dataset has no robot model or scene), which then shows the
  /// model pictures only. `world` may be null while robot and scanner are given (the arm is
  /// drawn without a scene).
  const RobotConfig* robot = nullptr;
  const ScannerConfig* scanner = nullptr;
  const World* world = nullptr;
  Parallelism parallelism;
  int picture_width = 480;
  int picture_height = 360;
  int max_arm_pictures = 12;  ///< views drawn with the arm: every one up to this, else evenly spaced
};

/// The whole page. @throws std::invalid_argument if report, model or map is null.
std::string report_html(const ReportHtmlInputs& inputs);

/// Writes report_html(inputs) to `file` atomically (schemas/atomic_file.h).
void write_report_html(const std::filesystem::path& file, const ReportHtmlInputs& inputs);

}  // namespace insitu
