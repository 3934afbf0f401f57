#pragma once
/// @file
/// SVG charts for insitu's HTML pages (report.html, compare.html): line plots and stacked bar
/// plots on a fixed frame (640 x 280 px plus an optional legend column on the right), each one
/// self-contained `<svg class="plot">` element with its own <style>, so it reads the same inline
/// in a page and as a file of its own.
///
/// Marks carry their values as tooltips (<title>), and each line plot's polyline names its
/// series in data-series, so a reader (or a test) finds the data in the markup.

#include <string>
#include <utility>
#include <vector>

namespace insitu {

/// An axis: its range in data units and where its labelled ticks are.
struct PlotAxis {
  double lo = 0, hi = 1;
  std::vector<double> ticks;
};

/// An axis over [lo, hi] (widened to whole steps) with about `wanted_ticks` ticks at a step of
/// 1, 2, 2.5 or 5 times a power of ten, at least `min_step`. hi <= lo is taken as lo + 1.
PlotAxis nice_axis(double lo, double hi, int wanted_ticks = 5, double min_step = 0);

/// An axis of whole numbers first .. last (scan indices, scan counts; last < first + 1 is taken
/// as first + 1), with half a step of room each side for bars and dots, ticks only on whole
/// numbers from first to last.
PlotAxis count_axis(double first, double last);

/// What every plot has: its id (the svg element's), title, axis names and axes.
struct PlotFrame {
  std::string id;
  std::string title;
  std::string x_label;
  std::string y_label;
  PlotAxis x, y;
  double legend_width_px = 0;  ///< room for a legend right of the plot; 0: none
};

/// One line of a line plot: a polyline through `xy` and a dot at each point.
struct PlotSeries {
  std::string name;    ///< in the legend (if the frame has one), data-series and the tooltips
  std::string colour;  ///< a CSS colour
  std::vector<std::pair<double, double>> xy;
};

/// The series' lines, in order, and (if frame.legend_width_px > 0) a legend of their names.
/// A dot's tooltip reads "<x_label> <x>: <y>", after "<name>, " for a named series.
std::string line_plot_svg(const PlotFrame& frame, const std::vector<PlotSeries>& series);

/// One part of a bar: its height in y units, colour and tooltip.
struct BarSegment {
  double value = 0;
  std::string colour;
  std::string tooltip;
};

/// A bar at x, its segments stacked from 0 in order; segments with value <= 0 are left out.
struct StackedBar {
  double x = 0;
  std::vector<BarSegment> segments;
};

/// A legend entry: a colour swatch and its text.
struct LegendEntry {
  std::string colour;
  std::string text;
};

/// Bars 0.7 of one x unit wide (at least 1 px), and the legend (if frame.legend_width_px > 0).
std::string stacked_bar_plot_svg(const PlotFrame& frame, const std::vector<StackedBar>& bars,
                                 const std::vector<LegendEntry>& legend);

}  // namespace insitu
