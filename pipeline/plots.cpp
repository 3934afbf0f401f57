#include "pipeline/plots.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string_view>

#include "pipeline/html.h"
#include "pipeline/web_assets.h"

namespace insitu {
namespace {

std::string tick_label(double v) {
  if (std::abs(v - std::round(v)) < 1e-9) return fixed(v, 0);
  return std::abs(v) < 1 ? fixed(v, 2) : fixed(v, 1);
}

/// The frame of a plot: its area, both axes with ticks and labels, the title, the legend.
class SvgPlot {
 public:
  static constexpr double kWidth = 640, kHeight = 280, kLeft = 64, kRight = 16, kTop = 30, kBottom = 44;

  explicit SvgPlot(const PlotFrame& frame) : x_(frame.x), y_(frame.y) {
    const double width = kWidth + frame.legend_width_px;
    svg_ << "<svg id=\"" << html_escape(frame.id) << "\" class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" width=\""
         << width << "\" height=\"" << kHeight << "\" viewBox=\"0 0 " << width << ' ' << kHeight << "\">\n";
    svg_ << "<style>" << plot_css() << "</style>\n";
    svg_ << "<text x=\"" << kLeft << "\" y=\"18\" class=\"title\">" << html_escape(frame.title) << "</text>\n";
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
         << "\" text-anchor=\"middle\">" << html_escape(frame.x_label) << "</text>\n";
    svg_ << "<text class=\"label\" transform=\"translate(14 " << (kTop + kHeight - kBottom) / 2
         << ") rotate(-90)\" text-anchor=\"middle\">" << html_escape(frame.y_label) << "</text>\n";
  }

  double x_px(double x) const { return kLeft + (x - x_.lo) / (x_.hi - x_.lo) * (kWidth - kLeft - kRight); }
  double y_px(double y) const { return kHeight - kBottom - (y - y_.lo) / (y_.hi - y_.lo) * (kHeight - kTop - kBottom); }
  std::ostringstream& body() { return svg_; }

  void legend(int row, std::string_view colour, std::string_view text) {
    const double x = kWidth + 4, y = kTop + 16.0 * row;
    svg_ << "<rect x=\"" << x << "\" y=\"" << y << "\" width=\"10\" height=\"10\" fill=\"" << html_escape(colour)
         << "\"/><text class=\"tick\" x=\"" << x + 14 << "\" y=\"" << y + 9 << "\">" << html_escape(text) << "</text>\n";
  }

  std::string finish() {
    svg_ << "</svg>\n";
    return svg_.str();
  }

 private:
  PlotAxis x_, y_;
  std::ostringstream svg_;
};

}  // namespace

PlotAxis nice_axis(double lo, double hi, int wanted_ticks, double min_step) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = std::max(min_step, (hi - lo) / wanted_ticks);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  PlotAxis axis;
  axis.lo = std::floor(lo / step) * step;
  axis.hi = std::ceil(hi / step) * step;
  for (double t = axis.lo; t <= axis.hi + 1e-9 * step; t += step) axis.ticks.push_back(t);
  return axis;
}

PlotAxis count_axis(double first, double last) {
  const double end = std::max(first + 1, last);
  PlotAxis x = nice_axis(first, end, 8, 1.0);  // whole numbers
  x.lo = first - 0.5;                          // room for the first bar
  x.hi = end + 0.5;
  x.ticks.erase(std::remove_if(x.ticks.begin(), x.ticks.end(),
                               [&](double t) { return t < first || t > last + 0.25; }),
                x.ticks.end());
  return x;
}

std::string line_plot_svg(const PlotFrame& frame, const std::vector<PlotSeries>& series) {
  SvgPlot plot(frame);
  std::ostringstream& s = plot.body();
  for (const PlotSeries& line : series) {
    const std::string colour = html_escape(line.colour);
    const std::string prefix = line.name.empty() ? std::string() : html_escape(line.name) + ", ";
    s << "<polyline class=\"series\"";
    if (!line.name.empty()) s << " data-series=\"" << html_escape(line.name) << '"';
    s << " fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\" points=\"";
    for (const auto& [x, v] : line.xy) s << plot.x_px(x) << ',' << plot.y_px(v) << ' ';
    s << "\"/>\n";
    for (const auto& [x, v] : line.xy)
      s << "<circle class=\"mark\" cx=\"" << plot.x_px(x) << "\" cy=\"" << plot.y_px(v) << "\" r=\"3\" fill=\""
        << colour << "\"><title>" << prefix << html_escape(frame.x_label) << ' ' << tick_label(x) << ": "
        << tick_label(v) << "</title></circle>\n";
  }
  if (frame.legend_width_px > 0)
    for (std::size_t k = 0; k < series.size(); ++k)
      plot.legend(static_cast<int>(k), series[k].colour, series[k].name);
  return plot.finish();
}

std::string stacked_bar_plot_svg(const PlotFrame& frame, const std::vector<StackedBar>& bars,
                                 const std::vector<LegendEntry>& legend) {
  SvgPlot plot(frame);
  std::ostringstream& s = plot.body();
  const double width = std::max(1.0, 0.7 * (plot.x_px(1) - plot.x_px(0)));
  for (const StackedBar& bar : bars) {
    double bottom = 0;
    for (const BarSegment& segment : bar.segments) {
      if (segment.value <= 0) continue;
      const double top = bottom + segment.value;
      s << "<rect class=\"bar\" x=\"" << plot.x_px(bar.x) - width / 2 << "\" y=\"" << plot.y_px(top)
        << "\" width=\"" << width << "\" height=\"" << std::max(0.0, plot.y_px(bottom) - plot.y_px(top))
        << "\" fill=\"" << html_escape(segment.colour) << "\"><title>" << html_escape(segment.tooltip)
        << "</title></rect>\n";
      bottom = top;
    }
  }
  if (frame.legend_width_px > 0)
    for (std::size_t k = 0; k < legend.size(); ++k)
      plot.legend(static_cast<int>(k), legend[k].colour, legend[k].text);
  return plot.finish();
}

}  // namespace insitu
