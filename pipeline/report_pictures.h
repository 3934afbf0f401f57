#pragma once
/// @file
/// The pictures of report.html, rendered by pipeline/sim/render.h: the model after selected
/// scans, and the arm at selected views with the scanner's field of view, in the true scene (as
/// in the paper's Figs. 6 and 7); and what the page's 3-D view shares with them (the colour of
/// the scan that first saw each model point, the box the model is framed in).

#include <array>
#include <string>
#include <vector>

#include "pipeline/report_html.h"
#include "pipeline/sim/render.h"

namespace insitu {

/// The colours of the scans (the scan that first saw a model point), cycled: Tableau's ten, then two.
inline constexpr std::array<Rgb, 12> kScanColours{{{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                                    {214, 39, 40}, {148, 103, 189}, {140, 86, 75},
                                                    {227, 119, 194}, {57, 59, 121}, {188, 189, 34},
                                                    {23, 190, 207}, {255, 187, 120}, {152, 223, 138}}};

/// first_scan[i]: the scan that first saw model point i, from the per-scan model sizes; empty
/// if the sizes do not describe the model (see ReportHtmlInputs).
std::vector<int> first_scans(const RunReport& report, const PointSet& model);

/// The colour of each of the n model points: kScanColours of its first scan, one colour for
/// all when first_scan is empty.
std::vector<Rgb> scan_point_colours(const std::vector<int>& first_scan, std::size_t n);

/// The model's bounding box, padded by 2% of its diagonal; `fallback` for an empty model.
Aabb model_view_box(const PointSet& model, const Aabb& fallback);

/// The azimuth (radians, about world z) of the first scan's viewpoint seen from `centre`
/// (0 if there is no scan).
double first_view_azimuth(const RunReport& report, const Eigen::Vector3d& centre);

/// One rendered picture of the page.
struct ReportPicture {
  std::string caption;
  Rgb8Image image;
};

/// The model pictures: the model after the first scan, a middle one and the last one (seen
/// from beside the first view), and the final model from the opposite side. Points are
/// coloured by the scan that first saw them.
/// @throws std::invalid_argument if report, model or map is null.
std::vector<ReportPicture> render_model_pictures(const ReportHtmlInputs& inputs);

/// The arm at selected views (empty unless robot and scanner are given): the true scene, the
/// arm's capsules (kernels/arm_geometry.h) at the reported joints, the scanner's field of view
/// as a frustum out to the object, and the model as it was after that scan.
/// @throws std::invalid_argument if report, model or map is null.
std::vector<ReportPicture> render_arm_pictures(const ReportHtmlInputs& inputs);

}  // namespace insitu
