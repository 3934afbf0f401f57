#include "pipeline/report_pictures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Geometry>

#include "kernels/arm_geometry.h"
#include "pipeline/html.h"

namespace insitu {
namespace {

constexpr Rgb kLinkColour{150, 160, 178};
constexpr Rgb kScannerColour{235, 125, 40};
constexpr Rgb kFieldOfViewColour{205, 35, 35};
constexpr Rgb kSingleModelColour{31, 119, 180};

std::array<Capsule, kNumArmCapsules> arm_at(const RobotConfig& robot, const ScannerConfig& scanner,
                                            const JointVector& q_rad) {
  std::array<Capsule, kNumArmCapsules> capsules;
  arm_capsules(robot, scanner.X_FS, q_rad, capsules.data());
  return capsules;
}

/// The scanner's field of view from X_WS out to range_m: the four corner rays and the far
/// boundary (pixel_ray_S of the edge pixels at range_m), as thin capsules.
void field_of_view(const ScannerConfig& scanner, const Pose& X_WS, double range_m, double radius_m,
                   std::vector<Capsule>* out) {
  const Eigen::Vector3d o = X_WS.translation();
  const int w = scanner.width, h = scanner.height;
  auto at = [&](double row, double col) {
    // pixel_ray_S (contract §5) at fractional pixel coordinates, along the image border.
    const double u = (2.0 * col + 1.0) / w - 1.0, v = (2.0 * row + 1.0) / h - 1.0;
    const double alpha = u * scanner.fov_rad / 2, beta = v * scanner.fov_rad / 2;
    const Eigen::Vector3d ray_S(std::sin(alpha) * std::cos(beta), std::sin(beta), std::cos(alpha) * std::cos(beta));
    return Eigen::Vector3d(o + range_m * (X_WS.linear() * ray_S));
  };
  const std::array<std::array<double, 2>, 4> corners{{{0, 0}, {0, w - 1.0}, {h - 1.0, w - 1.0}, {h - 1.0, 0}}};
  constexpr int kSegments = 6;
  for (std::size_t c = 0; c < corners.size(); ++c) {
    const auto& from = corners[c];
    const auto& to = corners[(c + 1) % corners.size()];
    out->push_back({o, at(from[0], from[1]), radius_m});
    for (int s = 0; s < kSegments; ++s) {
      const double a = static_cast<double>(s) / kSegments, b = static_cast<double>(s + 1) / kSegments;
      out->push_back({at(from[0] + a * (to[0] - from[0]), from[1] + a * (to[1] - from[1])),
                      at(from[0] + b * (to[0] - from[0]), from[1] + b * (to[1] - from[1])), radius_m});
    }
  }
}

std::vector<std::size_t> evenly_spaced(std::size_t n, std::size_t at_most) {
  std::vector<std::size_t> picked;
  if (n == 0 || at_most == 0) return picked;
  if (n <= at_most) {
    for (std::size_t i = 0; i < n; ++i) picked.push_back(i);
    return picked;
  }
  for (std::size_t i = 0; i < at_most; ++i) {
    const std::size_t k = at_most == 1 ? n - 1 : (i * (n - 1) + (at_most - 1) / 2) / (at_most - 1);
    if (picked.empty() || picked.back() != k) picked.push_back(k);
  }
  return picked;
}

void check_inputs(const ReportHtmlInputs& in) {
  if (!in.report || !in.model || !in.map)
    throw std::invalid_argument("report_html: report, model and map are required");
}

std::string scan_summary(const ScanRecord& scan) {
  std::string text = "scan " + std::to_string(scan.index) + " (" + to_string(scan.kind) + "): " +
                     std::to_string(scan.targets) + " targets, " + std::to_string(scan.model_points) + " points";
  if (scan.coverage) text += ", coverage " + fixed(*scan.coverage, 2);
  return text;
}

}  // namespace

std::vector<int> first_scans(const RunReport& report, const PointSet& model) {
  std::vector<int> first(model.size(), 0);
  std::size_t begin = 0;
  for (std::size_t k = 0; k < report.scans.size(); ++k) {
    const int count = report.scans[k].model_points;
    if (count < 0 || static_cast<std::size_t>(count) < begin || static_cast<std::size_t>(count) > model.size())
      return {};
    std::fill(first.begin() + static_cast<std::ptrdiff_t>(begin), first.begin() + count, static_cast<int>(k));
    begin = static_cast<std::size_t>(count);
  }
  if (report.scans.empty() || begin != model.size()) return {};
  return first;
}

std::vector<Rgb> scan_point_colours(const std::vector<int>& first_scan, std::size_t n) {
  std::vector<Rgb> colours(n, kSingleModelColour);
  for (std::size_t i = 0; i < first_scan.size() && i < n; ++i)
    colours[i] = kScanColours[static_cast<std::size_t>(first_scan[i]) % kScanColours.size()];
  return colours;
}

Aabb model_view_box(const PointSet& model, const Aabb& fallback) {
  if (model.empty()) return fallback;
  Aabb box{model.xyz().rowwise().minCoeff().cast<double>(), model.xyz().rowwise().maxCoeff().cast<double>()};
  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(0.02 * std::max(1e-3, box.size().norm()));
  box.min -= pad;
  box.max += pad;
  return box;
}

double first_view_azimuth(const RunReport& report, const Eigen::Vector3d& centre) {
  if (report.scans.empty()) return 0;
  const Eigen::Vector3d d = report.scans.front().X_WS.translation() - centre;
  return std::atan2(d.y(), d.x());
}

std::vector<ReportPicture> render_model_pictures(const ReportHtmlInputs& in) {
  check_inputs(in);
  const RunReport& report = *in.report;
  const PointSet& model = *in.model;
  const std::vector<int> first = first_scans(report, model);
  const std::vector<Rgb> colours = scan_point_colours(first, model.size());
  const Aabb box = model_view_box(model, in.object_bbox);
  const double azimuth = first_view_azimuth(report, box.center()) + deg_to_rad(30);
  const double elevation = deg_to_rad(25);

  std::vector<ReportPicture> pictures;
  auto draw = [&](std::size_t n_points, double az, std::string caption) {
    RenderCamera camera = frame_box(box, az, elevation, in.picture_width, in.picture_height);
    RenderPoints points;
    points.n = n_points;
    points.xyz = model.xyz().data();
    points.normals = model.has_normals() ? model.normals().data() : nullptr;
    points.colours = colours.data();
    points.radius_m = std::max(0.0015, 0.75 * camera.pixel_m((camera.eye_W - camera.target_W).norm()));
    pictures.push_back({std::move(caption), render(camera, nullptr, points, {}, {}, in.parallelism)});
  };
  if (!first.empty()) {
    std::vector<std::size_t> picked{0, (report.scans.size() - 1) / 2, report.scans.size() - 1};
    picked.erase(std::unique(picked.begin(), picked.end()), picked.end());
    for (const std::size_t k : picked)
      draw(static_cast<std::size_t>(report.scans[k].model_points), azimuth,
           "The model after " + scan_summary(report.scans[k]));
  } else {
    draw(model.size(), azimuth, "The final model (" + std::to_string(model.size()) + " points)");
  }
  draw(model.size(), azimuth + kPi, "The final model from the other side");
  return pictures;
}

std::vector<ReportPicture> render_arm_pictures(const ReportHtmlInputs& in) {
  check_inputs(in);
  std::vector<ReportPicture> pictures;
  if (!in.robot || !in.scanner || in.report->scans.empty()) return pictures;
  const RunReport& report = *in.report;
  const PointSet& model = *in.model;
  const std::vector<int> first = first_scans(report, model);
  const std::vector<Rgb> colours = scan_point_colours(first, model.size());
  const std::vector<std::size_t> picked =
      evenly_spaced(report.scans.size(), static_cast<std::size_t>(std::max(0, in.max_arm_pictures)));

  // One camera for every picture: it sees the object box and the arm at all the picked views,
  // from beside the line from the arm's base to the object.
  Aabb box = in.object_bbox;
  auto grow = [&](const Eigen::Vector3d& p) {
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
  };
  grow(in.robot->X_WB.translation());
  for (const std::size_t k : picked)
    for (const Capsule& c : arm_at(*in.robot, *in.scanner, report.scans[k].joint_rad)) {
      grow(c.a_W);
      grow(c.b_W);
    }
  // From beside the line from the base to the object, or, where the true scene hides the arm
  // or the object from there (a pillar in front of them), the azimuth in 30 degree steps that
  // hides least of them (sampled at the capsules' ends and middles, the object box's centre and corners).
  std::vector<Eigen::Vector3d> arm_points_W;
  arm_points_W.push_back(in.object_bbox.center());
  for (int corner = 0; corner < 8; ++corner)
    arm_points_W.emplace_back((corner & 1) ? in.object_bbox.max.x() : in.object_bbox.min.x(),
                              (corner & 2) ? in.object_bbox.max.y() : in.object_bbox.min.y(),
                              (corner & 4) ? in.object_bbox.max.z() : in.object_bbox.min.z());
  for (const std::size_t k : picked)
    for (const Capsule& c : arm_at(*in.robot, *in.scanner, report.scans[k].joint_rad))
      arm_points_W.insert(arm_points_W.end(), {c.a_W, c.b_W, 0.5 * (c.a_W + c.b_W)});
  const Eigen::Vector3d base_to_object = in.object_bbox.center() - in.robot->X_WB.translation();
  const double side = std::atan2(base_to_object.y(), base_to_object.x()) - deg_to_rad(70);
  constexpr double kElevation = deg_to_rad(32);
  RenderCamera camera = frame_box(box, side, kElevation, in.picture_width, in.picture_height);
  if (in.world) {
    int fewest_hidden = std::numeric_limits<int>::max();
    for (int step = 0; step < 12; ++step) {
      const double azimuth = side + deg_to_rad(30) * ((step + 1) / 2) * (step % 2 ? 1 : -1);
      const RenderCamera candidate = frame_box(box, azimuth, kElevation, in.picture_width, in.picture_height);
      int hidden = 0;
      for (const Eigen::Vector3d& p : arm_points_W) {
        Hit hit;
        const Eigen::Vector3d d = p - candidate.eye_W;
        // Hidden by something other than the object itself (the box's corners lie around it).
        hidden += in.world->cast(candidate.eye_W, d, d.norm() - 0.01, &hit) && hit.set == ShapeSet::kObstacle ? 1 : 0;
      }
      if (hidden < fewest_hidden) {
        fewest_hidden = hidden;
        camera = candidate;
      }
    }
  }
  const double pixel_m = camera.pixel_m((camera.eye_W - camera.target_W).norm());

  for (const std::size_t k : picked) {
    const ScanRecord& scan = report.scans[k];
    std::vector<Capsule> capsules;
    std::vector<Rgb> capsule_colours;
    for (const Capsule& c : arm_at(*in.robot, *in.scanner, scan.joint_rad)) {
      capsules.push_back(c);
      capsule_colours.push_back(capsules.size() == kCapsuleScanner + 1 ? kScannerColour : kLinkColour);
    }
    const Eigen::Vector3d o = scan.X_WS.translation();
    const double range_m = std::clamp((in.object_bbox.center() - o).norm(), in.scanner->min_range_m,
                                      in.scanner->max_range_m);
    field_of_view(*in.scanner, scan.X_WS, range_m, std::max(0.002, 0.6 * pixel_m), &capsules);
    capsule_colours.resize(capsules.size(), kFieldOfViewColour);
    RenderPoints points;
    points.n = first.empty() ? 0 : static_cast<std::size_t>(scan.model_points);
    points.xyz = model.xyz().data();
    points.normals = model.has_normals() ? model.normals().data() : nullptr;
    points.colours = colours.data();
    points.radius_m = std::max(0.002, 0.6 * pixel_m);
    std::string caption = scan_summary(scan);
    if (scan.view_votes && scan.view_targets)
      caption += "; chosen for " + std::to_string(*scan.view_votes) + " of " + std::to_string(*scan.view_targets) +
                 " targets";
    if (scan.exploration_gain) caption += "; expected gain " + fixed(*scan.exploration_gain, 3);
    pictures.push_back({std::move(caption),
                        render(camera, in.world, points, {capsules, capsule_colours}, {}, in.parallelism)});
  }
  return pictures;
}

}  // namespace insitu
