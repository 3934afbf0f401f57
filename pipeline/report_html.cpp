#include "pipeline/report_html.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>

#include "kernels/arm_geometry.h"
#include "pipeline/sim/render.h"
#include "pipeline/web_assets.h"
#include "schemas/atomic_file.h"
#include "schemas/range_image.h"

namespace insitu {
namespace {

// Colours of the scans (the scan that first saw a model point), cycled: Tableau's ten, then two.
constexpr std::array<Rgb, 12> kScanColours{{{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                             {214, 39, 40}, {148, 103, 189}, {140, 86, 75},
                                             {227, 119, 194}, {57, 59, 121}, {188, 189, 34},
                                             {23, 190, 207}, {255, 187, 120}, {152, 223, 138}}};
constexpr Rgb kLinkColour{150, 160, 178};
constexpr Rgb kScannerColour{235, 125, 40};
constexpr Rgb kFieldOfViewColour{205, 35, 35};
constexpr Rgb kSingleModelColour{31, 119, 180};

// The stages of contract §4, in the order the plot stacks them; others follow in name order.
constexpr std::array<std::string_view, 14> kStageOrder{
    "scan", "move", "record", "ingest", "register", "map_update", "integrate",
    "targets", "nbv", "view_configs", "roadmap_update", "path_search", "explore", "mesh"};
constexpr std::array<std::string_view, 14> kStageColours{
    "#9e9e9e", "#c7c7c7", "#dbdb8d", "#1f77b4", "#aec7e8", "#2ca02c", "#98df8a",
    "#d62728", "#ff7f0e", "#ffbb78", "#9467bd", "#c5b0d5", "#8c564b", "#e377c2"};

std::string escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(std::string_view bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) | static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

template <class T>
std::string base64_of(const std::vector<T>& values) {
  return base64(std::string_view(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T)));
}

std::string num(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

std::string png_data_uri(const Rgb8Image& image) {
  const std::vector<std::uint8_t> png = encode_png_rgb8(image);
  return "data:image/png;base64," + base64_of(png);
}

double compute_ms(const ScanRecord& scan) {
  double total = 0;
  for (const auto& [name, ms] : scan.stage_ms)
    if (name != "scan" && name != "move") total += ms;
  return total;
}

/// first_scan[i]: the scan that first saw model point i, from the per-scan model sizes; empty
/// if the sizes do not describe the model (see ReportHtmlInputs).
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

std::vector<Rgb> point_colours(const std::vector<int>& first_scan, std::size_t n) {
  std::vector<Rgb> colours(n, kSingleModelColour);
  for (std::size_t i = 0; i < first_scan.size() && i < n; ++i)
    colours[i] = kScanColours[static_cast<std::size_t>(first_scan[i]) % kScanColours.size()];
  return colours;
}

Aabb points_bounds(const PointSet& model, const Aabb& fallback) {
  if (model.empty()) return fallback;
  Aabb box{model.xyz().rowwise().minCoeff().cast<double>(), model.xyz().rowwise().maxCoeff().cast<double>()};
  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(0.02 * std::max(1e-3, box.size().norm()));
  box.min -= pad;
  box.max += pad;
  return box;
}

/// Azimuth of the first scan's viewpoint seen from `centre` (0 if there is no scan).
double first_view_azimuth(const RunReport& report, const Eigen::Vector3d& centre) {
  if (report.scans.empty()) return 0;
  const Eigen::Vector3d d = report.scans.front().X_WS.translation() - centre;
  return std::atan2(d.y(), d.x());
}

const char* kind_name(ScanKind kind) { return to_string(kind); }

// ---- plots (inline SVG) ----

struct Axis {
  double lo = 0, hi = 1;
  std::vector<double> ticks;
};

Axis nice_axis(double lo, double hi, int wanted_ticks = 5, double min_step = 0) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = std::max(min_step, (hi - lo) / wanted_ticks);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  Axis axis;
  axis.lo = std::floor(lo / step) * step;
  axis.hi = std::ceil(hi / step) * step;
  for (double t = axis.lo; t <= axis.hi + 1e-9 * step; t += step) axis.ticks.push_back(t);
  return axis;
}

std::string tick_label(double v) {
  if (std::abs(v - std::round(v)) < 1e-9) return num(v, 0);
  return std::abs(v) < 1 ? num(v, 2) : num(v, 1);
}

/// Plot frame: the area, both axes with ticks and labels, the title. x runs over scan indices.
class SvgPlot {
 public:
  static constexpr double kWidth = 640, kHeight = 280, kLeft = 64, kRight = 16, kTop = 30, kBottom = 44;

  SvgPlot(std::string id, std::string title, std::string y_label, Axis x, Axis y, double legend_width = 0)
      : x_(std::move(x)), y_(std::move(y)), legend_width_(legend_width) {
    const double width = kWidth + legend_width_;
    svg_ << "<svg id=\"" << id << "\" class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width
         << "\" height=\"" << kHeight << "\" viewBox=\"0 0 " << width << ' ' << kHeight << "\">\n";
    svg_ << "<text x=\"" << kLeft << "\" y=\"18\" class=\"title\">" << escape(title) << "</text>\n";
    for (const double t : y_.ticks) {
      const double py = y_px(t);
      svg_ << "<line class=\"grid\" x1=\"" << kLeft << "\" x2=\"" << kWidth - kRight << "\" y1=\"" << py
           << "\" y2=\"" << py << "\"/><text class=\"tick\" x=\"" << kLeft - 6 << "\" y=\"" << py + 4
           << "\" text-anchor=\"end\">" << tick_label(t) << "</text>\n";
    }
    for (const double t : x_.ticks) {
      const double px = x_px(t);
      svg_ << "<line class=\"axis\" x1=\"" << px << "\" x2=\"" << px << "\" y1=\"" << kHeight - kBottom
           << "\" y2=\"" << kHeight - kBottom + 4 << "\"/><text class=\"tick\" x=\"" << px << "\" y=\""
           << kHeight - kBottom + 17 << "\" text-anchor=\"middle\">" << tick_label(t) << "</text>\n";
    }
    svg_ << "<line class=\"axis\" x1=\"" << kLeft << "\" x2=\"" << kWidth - kRight << "\" y1=\""
         << kHeight - kBottom << "\" y2=\"" << kHeight - kBottom << "\"/>\n";
    svg_ << "<line class=\"axis\" x1=\"" << kLeft << "\" x2=\"" << kLeft << "\" y1=\"" << kTop << "\" y2=\""
         << kHeight - kBottom << "\"/>\n";
    svg_ << "<text class=\"label\" x=\"" << (kLeft + kWidth - kRight) / 2 << "\" y=\"" << kHeight - 8
         << "\" text-anchor=\"middle\">scan</text>\n";
    svg_ << "<text class=\"label\" transform=\"translate(14 " << (kTop + kHeight - kBottom) / 2
         << ") rotate(-90)\" text-anchor=\"middle\">" << escape(y_label) << "</text>\n";
  }

  double x_px(double x) const { return kLeft + (x - x_.lo) / (x_.hi - x_.lo) * (kWidth - kLeft - kRight); }
  double y_px(double y) const { return kHeight - kBottom - (y - y_.lo) / (y_.hi - y_.lo) * (kHeight - kTop - kBottom); }
  std::ostringstream& body() { return svg_; }

  void legend(int row, std::string_view colour, std::string_view text) {
    const double x = kWidth + 4, y = kTop + 16.0 * row;
    svg_ << "<rect x=\"" << x << "\" y=\"" << y << "\" width=\"10\" height=\"10\" fill=\"" << colour
         << "\"/><text class=\"tick\" x=\"" << x + 14 << "\" y=\"" << y + 9 << "\">" << escape(text) << "</text>\n";
  }

  std::string finish() {
    svg_ << "</svg>\n";
    return svg_.str();
  }

 private:
  Axis x_, y_;
  double legend_width_;
  std::ostringstream svg_;
};

Axis scan_axis(const RunReport& report) {
  const double last = report.scans.empty() ? 1 : static_cast<double>(report.scans.back().index);
  Axis x = nice_axis(0, std::max(1.0, last), 8, 1.0);  // scans are whole numbers
  x.lo = -0.5;  // room for the first bar
  x.hi = std::max(1.0, last) + 0.5;
  x.ticks.erase(std::remove_if(x.ticks.begin(), x.ticks.end(), [&](double t) { return t < 0 || t > last + 0.25; }),
                x.ticks.end());
  return x;
}

/// One series of (scan, value) as a polyline with a dot per scan.
std::string line_plot(const RunReport& report, const std::string& id, const std::string& title,
                      const std::string& y_label, const std::vector<std::pair<double, double>>& points,
                      std::string_view colour, std::optional<std::pair<double, double>> y_range = std::nullopt) {
  double hi = 1;
  for (const auto& p : points) hi = std::max(hi, p.second);
  Axis y = y_range ? nice_axis(y_range->first, y_range->second) : nice_axis(0, hi);
  SvgPlot plot(id, title, y_label, scan_axis(report), y);
  std::ostringstream& s = plot.body();
  s << "<polyline class=\"series\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\" points=\"";
  for (const auto& [x, v] : points) s << plot.x_px(x) << ',' << plot.y_px(v) << ' ';
  s << "\"/>\n";
  for (const auto& [x, v] : points)
    s << "<circle class=\"mark\" cx=\"" << plot.x_px(x) << "\" cy=\"" << plot.y_px(v) << "\" r=\"3\" fill=\"" << colour
      << "\"><title>scan " << num(x, 0) << ": " << tick_label(v) << "</title></circle>\n";
  return plot.finish();
}

std::vector<std::string> stage_names(const RunReport& report) {
  std::set<std::string> seen;
  for (const ScanRecord& scan : report.scans)
    for (const auto& [name, ms] : scan.stage_ms) seen.insert(name);
  std::vector<std::string> names;
  for (const std::string_view name : kStageOrder)
    if (seen.erase(std::string(name))) names.emplace_back(name);
  names.insert(names.end(), seen.begin(), seen.end());
  return names;
}

std::string stage_colour(const std::string& name, std::size_t order) {
  for (std::size_t i = 0; i < kStageOrder.size(); ++i)
    if (kStageOrder[i] == name) return std::string(kStageColours[i]);
  static constexpr std::array<std::string_view, 6> kMore{"#7f7f7f", "#bcbd22", "#17becf", "#f7b6d2", "#c49c94", "#9edae5"};
  return std::string(kMore[order % kMore.size()]);
}

std::string stage_plot(const RunReport& report) {
  const std::vector<std::string> names = stage_names(report);
  double hi = 1;
  for (const ScanRecord& scan : report.scans) {
    double total = 0;
    for (const auto& [name, ms] : scan.stage_ms) total += ms;
    hi = std::max(hi, total / 1000.0);
  }
  SvgPlot plot("plot-stages", "Stage times per iteration (stacked)", "seconds", scan_axis(report), nice_axis(0, hi), 120);
  std::ostringstream& s = plot.body();
  const double bar = std::max(1.0, 0.7 * (plot.x_px(1) - plot.x_px(0)));
  for (const ScanRecord& scan : report.scans) {
    double bottom = 0;
    for (std::size_t k = 0; k < names.size(); ++k) {
      const auto it = scan.stage_ms.find(names[k]);
      if (it == scan.stage_ms.end() || it->second <= 0) continue;
      const double top = bottom + it->second / 1000.0;
      s << "<rect class=\"bar\" x=\"" << plot.x_px(scan.index) - bar / 2 << "\" y=\"" << plot.y_px(top)
        << "\" width=\"" << bar << "\" height=\"" << std::max(0.0, plot.y_px(bottom) - plot.y_px(top))
        << "\" fill=\"" << stage_colour(names[k], k) << "\"><title>scan " << scan.index << ": " << names[k] << ' '
        << num(it->second, 1) << " ms</title></rect>\n";
      bottom = top;
    }
  }
  for (std::size_t k = 0; k < names.size(); ++k) plot.legend(static_cast<int>(k), stage_colour(names[k], k), names[k]);
  return plot.finish();
}

// ---- pictures ----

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
  std::string text = "scan " + std::to_string(scan.index) + " (" + kind_name(scan.kind) + "): " +
                     std::to_string(scan.targets) + " targets, " + std::to_string(scan.model_points) + " points";
  if (scan.coverage) text += ", coverage " + num(*scan.coverage, 2);
  return text;
}

}  // namespace

std::vector<ReportPicture> render_model_pictures(const ReportHtmlInputs& in) {
  check_inputs(in);
  const RunReport& report = *in.report;
  const PointSet& model = *in.model;
  const std::vector<int> first = first_scans(report, model);
  const std::vector<Rgb> colours = point_colours(first, model.size());
  const Aabb box = points_bounds(model, in.object_bbox);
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
  const std::vector<Rgb> colours = point_colours(first, model.size());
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
    if (scan.exploration_gain) caption += "; expected gain " + num(*scan.exploration_gain, 3);
    pictures.push_back({std::move(caption),
                        render(camera, in.world, points, {capsules, capsule_colours}, {}, in.parallelism)});
  }
  return pictures;
}

std::string report_html(const ReportHtmlInputs& in) {
  check_inputs(in);
  const RunReport& report = *in.report;
  const PointSet& model = *in.model;
  const VoxelGrid& map = *in.map;
  std::ostringstream page;

  page << R"(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>insitu report: )" << escape(report.scene) << R"(</title>
<script>
// Installed first, so it sees every later script's errors: the headless test reads them.
window.insituCheck = {errors: [], status: "pending"};
window.addEventListener("error", (e) => insituCheck.errors.push("error: " + (e.message || e.type)));
window.addEventListener("unhandledrejection", (e) => insituCheck.errors.push("unhandled rejection: " + e.reason));
{ const original = console.error;
  console.error = (...args) => { insituCheck.errors.push("console.error: " + args.join(" ")); original(...args); }; }
</script>
<style>
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1200px; padding: 16px 24px; color: #222; background: #fff; }
h1 { font-size: 22px; margin: 4px 0 2px; } h2 { font-size: 17px; margin: 26px 0 8px; border-bottom: 1px solid #ddd; }
.detail { color: #555; margin: 0 0 10px; }
dl.summary { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; margin: 8px 0; }
dl.summary dt { color: #666; } dl.summary dd { margin: 0; }
#view3d { width: 960px; height: 540px; border: 1px solid #ccc; background: #f4f5f8; position: relative; }
.controls { margin: 6px 0; color: #555; } .controls label { margin-right: 16px; }
.plots { display: flex; flex-wrap: wrap; gap: 12px; }
svg.plot { background: #fff; border: 1px solid #e4e4e4; }
svg .title { font-size: 14px; font-weight: 600; } svg .tick { font-size: 11px; fill: #444; } svg .label { font-size: 12px; fill: #333; }
svg .grid { stroke: #eee; } svg .axis { stroke: #888; }
.pictures { display: flex; flex-wrap: wrap; gap: 12px; }
figure { margin: 0; width: )" << in.picture_width << R"(px; } figure img { display: block; border: 1px solid #ddd; }
figcaption { font-size: 12px; color: #444; padding: 3px 0; }
table { border-collapse: collapse; font-size: 13px; } th, td { padding: 3px 8px; border-bottom: 1px solid #eee; text-align: right; }
th { background: #f3f3f3; position: sticky; top: 0; } td.text, th.text { text-align: left; }
.swatch { display: inline-block; width: 10px; height: 10px; margin-right: 4px; vertical-align: middle; }
</style></head><body>
)";
  // Heading and summary.
  int modeling = 0, exploration = 0;
  double path_rad = 0;
  for (const ScanRecord& s : report.scans) {
    modeling += s.kind == ScanKind::kModeling;
    exploration += s.kind == ScanKind::kExploration;
    path_rad += s.path_length_rad;
  }
  std::vector<double> sorted = report.compute_ms;
  std::sort(sorted.begin(), sorted.end());
  page << "<h1>insitu " << escape(report.planner == "process" ? "process" : "scan") << ": " << escape(report.scene)
       << "</h1>\n<p class=\"detail\">ended <b>" << to_string(report.termination) << "</b>: "
       << escape(report.termination_detail) << "</p>\n<dl class=\"summary\">\n";
  page << "<dt>scans</dt><dd>" << report.scans.size() << " (" << modeling << " modeling, " << exploration
       << " exploration)</dd>\n";
  if (!report.scans.empty()) {
    const ScanRecord& last = report.scans.back();
    page << "<dt>model</dt><dd>" << last.model_points << " points, " << last.targets << " targets left</dd>\n";
    if (last.coverage) page << "<dt>coverage</dt><dd>" << num(*last.coverage, 3) << "</dd>\n";
  }
  if (report.planner != "process") {
    page << "<dt>path length</dt><dd>" << num(path_rad, 2) << " rad (joint space)</dd>\n";
    page << "<dt>safety</dt><dd>" << report.safety.collisions << " collisions, minimum clearance "
         << num(report.safety.min_clearance_m, 3) << " m over " << report.checked_configurations
         << " configurations</dd>\n";
    page << "<dt>planner, seed</dt><dd>" << escape(report.planner) << ", " << report.seed << "</dd>\n";
    if (report.min_view_fraction && report.second_tier_fraction)
      page << "<dt>view rule</dt><dd>more than " << num(100.0 * *report.min_view_fraction, 1)
           << "% of the targets; second tier "
           << (*report.second_tier_fraction > 0.0
                   ? num(100.0 * *report.second_tier_fraction, 1) + "% of all"
                   : std::string("off"))
           << "</dd>\n";
  }
  if (!sorted.empty())
    page << "<dt>compute per iteration</dt><dd>median " << num(sorted[sorted.size() / 2] / 1000.0, 2) << " s, maximum "
         << num(sorted.back() / 1000.0, 2) << " s</dd>\n";
  page << "<dt>wall time</dt><dd>" << num(report.wall_s, 1) << " s</dd>\n</dl>\n";

  // The 3-D view.
  std::vector<float> voxels;  // occupied voxel centres, x y z
  const auto states = map.states();
  for (std::size_t i = 0; i < states.size(); ++i)
    if (states[i] == VoxelGrid::kOccupied) {
      const Eigen::Vector3d c = map.center_W(map.voxel_of_index(i));
      voxels.insert(voxels.end(), {static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z())});
    }
  std::vector<float> xyz(model.xyz().data(), model.xyz().data() + 3 * model.size());
  const std::vector<int> first = first_scans(report, model);
  std::vector<std::uint8_t> rgb;
  rgb.reserve(3 * model.size());
  for (const Rgb& c : point_colours(first, model.size())) rgb.insert(rgb.end(), c.begin(), c.end());
  const Aabb view_box = points_bounds(model, in.object_bbox);
  const Eigen::Vector3d centre = view_box.center();
  const double azimuth = first_view_azimuth(report, centre) + deg_to_rad(30);
  page << "<h2>3-D view</h2>\n<div class=\"controls\"><label><input type=\"checkbox\" id=\"show-model\" checked> model ("
       << model.size() << " points)</label><label><input type=\"checkbox\" id=\"show-voxels\" checked> occupied voxels ("
       << voxels.size() / 3 << ", " << num(map.resolution_m() * 100, 1)
       << " cm)</label>drag: rotate, right-drag: pan, wheel: zoom</div>\n<div id=\"view3d\"></div>\n";
  page << "<script type=\"application/json\" id=\"view3d-config\">{\"centre\":[" << centre.x() << ',' << centre.y() << ','
       << centre.z() << "],\"radius\":" << std::max(0.05, 0.5 * view_box.size().norm()) << ",\"azimuth\":" << azimuth
       << ",\"voxel_m\":" << map.resolution_m() << ",\"point_m\":" << 0.004 << "}</script>\n";
  // Little-endian float32 and uint8 arrays, as x86 and ARM hold them and JS typed arrays read them.
  page << "<script type=\"text/plain\" id=\"model-xyz\">" << base64_of(xyz) << "</script>\n";
  page << "<script type=\"text/plain\" id=\"model-rgb\">" << base64_of(rgb) << "</script>\n";
  page << "<script type=\"text/plain\" id=\"voxel-xyz\">" << base64_of(voxels) << "</script>\n";

  // Plots.
  std::vector<std::pair<double, double>> targets, coverage;
  for (const ScanRecord& s : report.scans) {
    targets.emplace_back(s.index, s.targets);
    if (s.coverage) coverage.emplace_back(s.index, *s.coverage);
  }
  page << "<h2>Plots</h2>\n<div class=\"plots\">\n"
       << line_plot(report, "plot-targets", "Target patches per scan (the paper's Fig. 8)", "targets", targets, "#d62728");
  if (!coverage.empty())
    page << line_plot(report, "plot-coverage", "Coverage per scan (against the scene's ground truth)", "coverage",
                      coverage, "#2ca02c", std::make_pair(0.0, 1.0));
  page << stage_plot(report) << "</div>\n";

  // Pictures.
  page << "<h2>The model after selected scans</h2>\n<p class=\"detail\">Rendered by insitu's ray caster; each point "
          "is coloured by the scan that first saw it:";
  for (std::size_t k = 0; k < std::min(report.scans.size(), kScanColours.size()); ++k) {
    const Rgb& c = kScanColours[k];
    page << " <span class=\"swatch\" style=\"background:rgb(" << int(c[0]) << ',' << int(c[1]) << ',' << int(c[2])
         << ")\"></span>" << k;
  }
  if (report.scans.size() > kScanColours.size()) page << " (then again from the first colour)";
  page << ".</p>\n<div class=\"pictures\" id=\"model-pictures\">\n";
  for (const ReportPicture& p : render_model_pictures(in))
    page << "<figure><img alt=\"" << escape(p.caption) << "\" width=\"" << p.image.width << "\" height=\""
         << p.image.height << "\" src=\"" << png_data_uri(p.image) << "\"><figcaption>" << escape(p.caption)
         << "</figcaption></figure>\n";
  page << "</div>\n";
  const std::vector<ReportPicture> arm = render_arm_pictures(in);
  if (!arm.empty()) {
    page << "<h2>The arm at its views</h2>\n<p class=\"detail\">The true scene (grey: the object, tan: obstacles), "
            "the arm's collision capsules at the reported joints (the scanner in orange), the scanner's field of "
            "view out to the object (red) and the model after that scan"
         << (arm.size() < report.scans.size() ? " (" + std::to_string(arm.size()) + " of the " +
                                                    std::to_string(report.scans.size()) + " views, evenly spaced)"
                                              : std::string())
         << ".</p>\n<div class=\"pictures\" id=\"arm-pictures\">\n";
    for (const ReportPicture& p : arm)
      page << "<figure><img alt=\"" << escape(p.caption) << "\" width=\"" << p.image.width << "\" height=\""
           << p.image.height << "\" src=\"" << png_data_uri(p.image) << "\"><figcaption>" << escape(p.caption)
           << "</figcaption></figure>\n";
    page << "</div>\n";
  }

  // The table.
  const bool any_coverage = !coverage.empty();
  page << "<h2>Scans</h2>\n<table id=\"scans\"><thead><tr><th>scan</th><th class=\"text\">kind</th><th>targets</th>"
          "<th>model points</th>"
       << (any_coverage ? "<th>coverage</th>" : "")
       << "<th>path (rad)</th><th>compute (s)</th><th class=\"text\">registration</th><th class=\"text\">why</th></tr>"
          "</thead><tbody>\n";
  for (const ScanRecord& s : report.scans) {
    page << "<tr><td>" << s.index << "</td><td class=\"text\">" << kind_name(s.kind) << "</td><td>" << s.targets
         << "</td><td>" << s.model_points << "</td>";
    if (any_coverage) page << "<td>" << (s.coverage ? num(*s.coverage, 3) : std::string("")) << "</td>";
    page << "<td>" << num(s.path_length_rad, 2) << "</td><td>" << num(compute_ms(s) / 1000.0, 2)
         << "</td><td class=\"text\">" << escape(s.registration) << "</td><td class=\"text\">";
    if (s.view_votes && s.view_targets) page << "seen by " << *s.view_votes << " of " << *s.view_targets << " targets";
    if (s.view_tier && *s.view_tier == 2) page << " (second tier)";
    if (s.exploration_gain) page << "expected gain " << num(*s.exploration_gain, 3);
    page << "</td></tr>\n";
  }
  page << "</tbody></table>\n<pre id=\"insitu-check\" hidden></pre>\n";

  // three.js, its orbit controls, and the view. The modules are data: URIs behind an import
  // map, so the page needs no server and no network.
  page << "<script type=\"importmap\">{\"imports\":{\"three\":\"data:text/javascript;base64,"
       << base64(three_module_js()) << "\",\"three/addons/OrbitControls.js\":\"data:text/javascript;base64,"
       << base64(three_orbit_controls_js()) << "\"}}</script>\n";
  page << R"(<script type="module">
import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";
function bytes(id) {
  const text = atob(document.getElementById(id).textContent.trim());
  const out = new Uint8Array(text.length);
  for (let i = 0; i < text.length; ++i) out[i] = text.charCodeAt(i);
  return out;
}
function floats(id) { const b = bytes(id); return new Float32Array(b.buffer, 0, b.length / 4); }
const config = JSON.parse(document.getElementById("view3d-config").textContent);
const host = document.getElementById("view3d");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(host.clientWidth, host.clientHeight);
host.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f5f8);
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const camera = new THREE.PerspectiveCamera(40, host.clientWidth / host.clientHeight, 0.01, 100);
camera.up.set(0, 0, 1);
const c = new THREE.Vector3(...config.centre);
const d = 4.5 * config.radius, el = 0.5;
camera.position.set(c.x + d * Math.cos(el) * Math.cos(config.azimuth), c.y + d * Math.cos(el) * Math.sin(config.azimuth), c.z + d * Math.sin(el));
scene.add(new THREE.AmbientLight(0xffffff, 1.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(1, -1.5, 3);
scene.add(sun);

const modelGeometry = new THREE.BufferGeometry();
const xyz = floats("model-xyz"), rgb = bytes("model-rgb");
modelGeometry.setAttribute("position", new THREE.BufferAttribute(xyz, 3));
modelGeometry.setAttribute("color", new THREE.BufferAttribute(rgb, 3, true));
const model = new THREE.Points(modelGeometry, new THREE.PointsMaterial({ size: config.point_m, vertexColors: true }));
scene.add(model);

const voxelXyz = floats("voxel-xyz");
const voxelCount = voxelXyz.length / 3;
const voxels = new THREE.InstancedMesh(
  new THREE.BoxGeometry(config.voxel_m, config.voxel_m, config.voxel_m),
  new THREE.MeshLambertMaterial({ color: 0x8a94a6, transparent: true, opacity: 0.35, depthWrite: false }), Math.max(1, voxelCount));
const m = new THREE.Matrix4();
for (let i = 0; i < voxelCount; ++i) { m.makeTranslation(voxelXyz[3 * i], voxelXyz[3 * i + 1], voxelXyz[3 * i + 2]); voxels.setMatrixAt(i, m); }
voxels.count = voxelCount;
voxels.instanceMatrix.needsUpdate = true;
scene.add(voxels);

const controls = new OrbitControls(camera, renderer.domElement);
controls.target.copy(c);
controls.update();
const draw = () => renderer.render(scene, camera);
controls.addEventListener("change", draw);
for (const [id, object] of [["show-model", model], ["show-voxels", voxels]])
  document.getElementById(id).addEventListener("change", (e) => { object.visible = e.target.checked; draw(); });
new ResizeObserver(() => { renderer.setSize(host.clientWidth, host.clientHeight); camera.aspect = host.clientWidth / host.clientHeight; camera.updateProjectionMatrix(); draw(); }).observe(host);
draw();

// What the headless test reads (report_html_test): where the plots and the view are, and
// whether they drew; the screenshot is checked against these boxes.
const box = (e) => { const r = e.getBoundingClientRect(); return [r.left + scrollX, r.top + scrollY, r.width, r.height]; };
const check = window.insituCheck;
check.view3d = { box: box(renderer.domElement), points: xyz.length / 3, voxels: voxelCount, calls: renderer.info.render.calls };
check.plots = {};
for (const svg of document.querySelectorAll("svg.plot")) check.plots[svg.id] = { box: box(svg), marks: svg.querySelectorAll("circle, rect.bar").length };
check.pictures = document.querySelectorAll("figure img").length;
check.status = "drawn";
document.getElementById("insitu-check").textContent = JSON.stringify(check);
</script>
</body></html>
)";
  return page.str();
}

void write_report_html(const std::filesystem::path& file, const ReportHtmlInputs& inputs) {
  write_file_atomically(file, report_html(inputs));
}

}  // namespace insitu
