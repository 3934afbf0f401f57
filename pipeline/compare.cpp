#include "pipeline/compare.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <tuple>

#include "pipeline/planning.h"
#include "pipeline/sim/sim_executor.h"
#include "schemas/atomic_file.h"
#include "schemas/error.h"
#include "schemas/scene.h"
#include "stages/view_planner.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

const char* const kLevelNames[] = {"80", "90", "95"};

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    throw std::runtime_error("report.json: " + where + "/" + key + ": missing");
  return j.at(key);
}

std::string fixed(double v, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, v);
  return buffer;
}

/// "mean (min-max)", or the single value when min == max.
std::string spread_text(const Spread& s, int digits) {
  if (s.n == 0) return "-";
  if (s.min == s.max) return fixed(s.mean, digits);
  return fixed(s.mean, digits) + " (" + fixed(s.min, digits) + "-" + fixed(s.max, digits) + ")";
}

std::string quoted(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string scene_name_of(const fs::path& scene_file) {
  std::ifstream in(scene_file);
  if (!in) throw InputError(scene_file.string(), "", "cannot open the scene file");
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("name") && j["name"].is_string()) return j["name"].get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(scene_file.string(), "", std::string("not JSON: ") + e.what());
  }
  return scene_file.stem().string();
}

// ---- the plot: a 5x7 pixel font, lines, a legend --------------------------------------------

/// Rows of a glyph, bit 4 the leftmost column.
using Glyph = std::array<std::uint8_t, 7>;

Glyph glyph_of(char c) {
  static const char* const kDigits = "0123456789";
  static const Glyph kDigitGlyphs[10] = {
      {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}, {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}, {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E},
      {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}, {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E},
      {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}, {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08},
      {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}, {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}};
  static const Glyph kLetters[26] = {
      {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F}, {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E},
      {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E}, {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F},
      {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E}, {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08},
      {0x00, 0x0F, 0x11, 0x11, 0x0F, 0x01, 0x0E}, {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11},
      {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E}, {0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C},
      {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12}, {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11}, {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11},
      {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E}, {0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10},
      {0x00, 0x00, 0x0D, 0x13, 0x0F, 0x01, 0x01}, {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10},
      {0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E}, {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06},
      {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D}, {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04},
      {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A}, {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11},
      {0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E}, {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F}};
  if (const char* d = std::strchr(kDigits, c); d && c) return kDigitGlyphs[d - kDigits];
  if (c >= 'a' && c <= 'z') return kLetters[c - 'a'];
  if (c >= 'A' && c <= 'Z') return kLetters[c - 'A'];
  switch (c) {
    case '-': return {0, 0, 0, 0x1F, 0, 0, 0};
    case '_': return {0, 0, 0, 0, 0, 0, 0x1F};
    case '.': return {0, 0, 0, 0, 0, 0x0C, 0x0C};
    case ',': return {0, 0, 0, 0, 0x0C, 0x04, 0x08};
    case ':': return {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0};
    case '%': return {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03};
    case '(': return {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02};
    case ')': return {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08};
    case '/': return {0, 0x01, 0x02, 0x04, 0x08, 0x10, 0};
    default: return {0, 0, 0, 0, 0, 0, 0};
  }
}

using Rgb = std::array<std::uint8_t, 3>;

class Canvas {
 public:
  explicit Canvas(Rgb8Image& image) : image_(image) {}
  void pixel(int x, int y, const Rgb& c) {
    if (x < 0 || y < 0 || x >= image_.width || y >= image_.height) return;
    const std::size_t at = 3 * (static_cast<std::size_t>(y) * image_.width + x);
    for (int k = 0; k < 3; ++k) image_.rgb[at + k] = c[k];
  }
  void rect(int x0, int y0, int x1, int y1, const Rgb& c) {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) pixel(x, y, c);
  }
  /// A line `thickness` pixels wide (Bresenham, a square brush).
  void line(int x0, int y0, int x1, int y1, const Rgb& c, int thickness) {
    const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
    const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
    int err = dx + dy;
    const int lo = -(thickness - 1) / 2, hi = thickness / 2;
    while (true) {
      rect(x0 + lo, y0 + lo, x0 + hi, y0 + hi, c);
      if (x0 == x1 && y0 == y1) break;
      const int e2 = 2 * err;
      if (e2 >= dy) {
        err += dy;
        x0 += sx;
      }
      if (e2 <= dx) {
        err += dx;
        y0 += sy;
      }
    }
  }
  /// Text with its top-left corner at (x, y), glyphs scaled by `scale`.
  void text(int x, int y, const std::string& s, const Rgb& c, int scale = 2) {
    for (char ch : s) {
      const Glyph g = glyph_of(ch);
      for (int r = 0; r < 7; ++r)
        for (int col = 0; col < 5; ++col)
          if (g[r] & (0x10 >> col))
            rect(x + col * scale, y + r * scale, x + col * scale + scale - 1,
                 y + r * scale + scale - 1, c);
      x += 6 * scale;
    }
  }
  static int text_width(const std::string& s, int scale = 2) {
    return static_cast<int>(s.size()) * 6 * scale;
  }

 private:
  Rgb8Image& image_;
};

const Rgb kPalette[] = {{214, 39, 40},  {31, 119, 180}, {44, 160, 44},  {255, 127, 14},
                        {148, 103, 189}, {140, 86, 75},  {227, 119, 194}, {23, 190, 207},
                        {127, 127, 127}, {188, 189, 34}};

}  // namespace

RunFigures run_figures(const nlohmann::json& report) {
  RunFigures f;
  f.scene = field(report, "scene", "").get<std::string>();
  f.planner = field(report, "planner", "").get<std::string>();
  f.seed = field(report, "seed", "").get<std::uint64_t>();
  f.termination = field(report, "termination", "").get<std::string>();
  const nlohmann::json& scans = field(report, "scans", "");
  for (const nlohmann::json& s : scans)
    f.coverage.push_back(s.contains("coverage") ? s["coverage"].get<double>() : 0.0);
  f.scans = static_cast<int>(f.coverage.size());
  for (int l = 0; l < 3; ++l)
    for (std::size_t i = 0; i < f.coverage.size(); ++i)
      if (f.coverage[i] >= kCompareLevels[l]) {
        f.scans_to[l] = static_cast<int>(i) + 1;
        break;
      }
  f.final_coverage = f.coverage.empty() ? 0.0 : f.coverage.back();
  const nlohmann::json& totals = field(report, "totals", "");
  f.path_length_rad = field(totals, "path_length_rad", "/totals").get<double>();
  f.wall_s = field(totals, "wall_s", "/totals").get<double>();
  const nlohmann::json& compute = field(totals, "compute", "/totals");
  f.compute_median_ms = compute.contains("median_ms") ? compute["median_ms"].get<double>() : 0.0;
  return f;
}

Spread spread_of(const std::vector<double>& values) {
  Spread s;
  s.n = values.size();
  if (values.empty()) return s;
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(values.size());
  return s;
}

std::vector<GroupFigures> group_figures(const std::vector<RunFigures>& runs,
                                        const std::vector<std::string>& scene_order,
                                        const std::vector<std::string>& planner_order) {
  auto rank_of = [](const std::vector<std::string>& order, const std::string& name) {
    const auto it = std::find(order.begin(), order.end(), name);
    return static_cast<std::size_t>(it - order.begin());
  };
  std::vector<const RunFigures*> sorted;
  for (const RunFigures& r : runs) sorted.push_back(&r);
  std::stable_sort(sorted.begin(), sorted.end(), [&](const RunFigures* a, const RunFigures* b) {
    const auto ka = std::make_tuple(rank_of(scene_order, a->scene), a->scene,
                                    rank_of(planner_order, a->planner), a->planner, a->seed);
    const auto kb = std::make_tuple(rank_of(scene_order, b->scene), b->scene,
                                    rank_of(planner_order, b->planner), b->planner, b->seed);
    return ka < kb;
  });
  std::vector<GroupFigures> groups;
  std::size_t i = 0;
  while (i < sorted.size()) {
    std::size_t j = i;
    while (j < sorted.size() && sorted[j]->scene == sorted[i]->scene &&
           sorted[j]->planner == sorted[i]->planner)
      ++j;
    GroupFigures g;
    g.scene = sorted[i]->scene;
    g.planner = sorted[i]->planner;
    g.runs = j - i;
    std::vector<double> to[3], final_coverage, scans, path, compute;
    std::size_t longest = 0;
    for (std::size_t k = i; k < j; ++k) {
      const RunFigures& r = *sorted[k];
      for (int l = 0; l < 3; ++l)
        if (r.scans_to[l]) to[l].push_back(*r.scans_to[l]);
      final_coverage.push_back(r.final_coverage);
      scans.push_back(r.scans);
      path.push_back(r.path_length_rad);
      compute.push_back(r.compute_median_ms);
      ++g.terminations[r.termination];
      longest = std::max(longest, r.coverage.size());
    }
    for (int l = 0; l < 3; ++l) g.scans_to[l] = spread_of(to[l]);
    g.final_coverage = spread_of(final_coverage);
    g.scans = spread_of(scans);
    g.path_length_rad = spread_of(path);
    g.compute_median_ms = spread_of(compute);
    g.mean_coverage.assign(longest, 0.0);
    for (std::size_t n = 0; n < longest; ++n) {
      double sum = 0;
      for (std::size_t k = i; k < j; ++k) {
        const std::vector<double>& c = sorted[k]->coverage;
        sum += c.empty() ? 0.0 : c[std::min(n, c.size() - 1)];
      }
      g.mean_coverage[n] = sum / static_cast<double>(g.runs);
    }
    groups.push_back(std::move(g));
    i = j;
  }
  return groups;
}

namespace {

std::string terminations_text(const std::map<std::string, int>& t) {
  std::string out;
  for (const auto& [name, count] : t) out += (out.empty() ? "" : ", ") + name + " " + std::to_string(count);
  return out;
}

std::string scans_to_text(const Spread& s, std::size_t runs) {
  if (s.n == 0) return "not reached";
  std::string text = spread_text(s, 1);
  if (s.n < runs) text += ", " + std::to_string(s.n) + "/" + std::to_string(runs) + " runs";
  return text;
}

}  // namespace

std::string compare_markdown(const std::vector<GroupFigures>& groups, std::size_t missing_runs) {
  std::ostringstream md;
  md << "# insitu compare\n\n"
     << "Per scene and planner, over the seeds: mean (min-max). Scans are counted from 1 (the "
        "initial scan included); scans to X% are over the runs that reached X% (with how many "
        "did, where not all). Path length in joint space, radians. Compute: the median compute "
        "per iteration of each run (wall time: varies from run to run).\n";
  if (missing_runs > 0)
    md << "\n" << missing_runs << " run(s) missing (failed or not finished): not in the tables.\n";
  std::string scene;
  for (const GroupFigures& g : groups) {
    if (g.scene != scene) {
      scene = g.scene;
      md << "\n## " << scene << "\n\n"
         << "| planner | runs | scans to 80% | scans to 90% | scans to 95% | final coverage | "
            "scans | termination | path length, rad | compute per iteration, ms |\n"
         << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    }
    md << "| " << g.planner << " | " << g.runs;
    for (int l = 0; l < 3; ++l) md << " | " << scans_to_text(g.scans_to[l], g.runs);
    md << " | " << spread_text(g.final_coverage, 3) << " | " << spread_text(g.scans, 1) << " | "
       << terminations_text(g.terminations) << " | " << spread_text(g.path_length_rad, 1) << " | "
       << spread_text(g.compute_median_ms, 0) << " |\n";
  }
  return md.str();
}

std::string compare_csv(const std::vector<GroupFigures>& groups) {
  std::ostringstream csv;
  csv << "scene,planner,runs";
  for (const char* l : kLevelNames)
    csv << ",reached_" << l << ",scans_to_" << l << "_mean,scans_to_" << l << "_min,scans_to_" << l
        << "_max";
  csv << ",final_coverage_mean,final_coverage_min,final_coverage_max,scans_mean,scans_min,"
         "scans_max,complete,no_progress,max_scans,path_length_rad_mean,path_length_rad_min,"
         "path_length_rad_max,compute_median_ms_mean,compute_median_ms_min,"
         "compute_median_ms_max\n";
  auto spread = [](const Spread& s, int digits) {
    return fixed(s.mean, digits) + "," + fixed(s.min, digits) + "," + fixed(s.max, digits);
  };
  for (const GroupFigures& g : groups) {
    auto count = [&](const char* t) {
      const auto it = g.terminations.find(t);
      return it == g.terminations.end() ? 0 : it->second;
    };
    csv << g.scene << "," << g.planner << "," << g.runs;
    for (int l = 0; l < 3; ++l)
      csv << "," << g.scans_to[l].n << ","
          << (g.scans_to[l].n ? spread(g.scans_to[l], 2) : std::string(",,"));
    csv << "," << spread(g.final_coverage, 4) << "," << spread(g.scans, 2) << ","
        << count("complete") << "," << count("no_progress") << "," << count("max_scans") << ","
        << spread(g.path_length_rad, 3) << "," << spread(g.compute_median_ms, 1) << "\n";
  }
  return csv.str();
}

std::string runs_csv(const std::vector<RunFigures>& runs) {
  std::ostringstream csv;
  csv << "scene,planner,seed,scans,termination,scans_to_80,scans_to_90,scans_to_95,"
         "final_coverage,path_length_rad,compute_median_ms,wall_s\n";
  for (const RunFigures& r : runs) {
    csv << r.scene << "," << r.planner << "," << r.seed << "," << r.scans << "," << r.termination;
    for (int l = 0; l < 3; ++l) csv << "," << (r.scans_to[l] ? std::to_string(*r.scans_to[l]) : "");
    csv << "," << fixed(r.final_coverage, 4) << "," << fixed(r.path_length_rad, 3) << ","
        << fixed(r.compute_median_ms, 1) << "," << fixed(r.wall_s, 1) << "\n";
  }
  return csv.str();
}

Rgb8Image coverage_plot(const std::vector<const GroupFigures*>& groups, const std::string& title,
                        int width, int height) {
  Rgb8Image image(width, height);
  std::fill(image.rgb.begin(), image.rgb.end(), std::uint8_t{255});  // a white page
  Canvas canvas(image);
  const Rgb black{0, 0, 0}, grey{215, 215, 215}, dark{90, 90, 90};
  int legend_width = 0;
  for (const GroupFigures* g : groups)
    legend_width = std::max(legend_width, Canvas::text_width(g->planner));
  const int left = 70, right = width - legend_width - 60, top = 76, bottom = height - 60;
  std::size_t longest = 1;
  for (const GroupFigures* g : groups) longest = std::max(longest, g->mean_coverage.size());
  const int max_scan = static_cast<int>(longest);
  auto x_of = [&](double scan) {
    return left + static_cast<int>(std::lround((scan - 1.0) / std::max(1, max_scan - 1) *
                                               (right - left)));
  };
  auto y_of = [&](double coverage) {
    return bottom - static_cast<int>(std::lround(coverage * (bottom - top)));
  };
  // Grid and axes.
  for (int t = 0; t <= 10; ++t) {
    const int y = y_of(t / 10.0);
    canvas.line(left, y, right, y, grey, 1);
    if (t % 2 == 0) canvas.text(left - 48, y - 7, fixed(t / 10.0, 1), dark);
  }
  const int step = max_scan <= 12 ? 1 : max_scan <= 30 ? 5 : 10;
  for (int s = 1; s <= max_scan; ++s) {
    if (s != 1 && s % step != 0) continue;
    const int x = x_of(s);
    canvas.line(x, top, x, bottom, grey, 1);
    canvas.text(x - Canvas::text_width(std::to_string(s)) / 2, bottom + 8, std::to_string(s), dark);
  }
  canvas.line(left, bottom, right, bottom, black, 1);
  canvas.line(left, top, left, bottom, black, 1);
  // The title on the first line, the axis name on the second, above the axis.
  canvas.text(left, 14, title, black);
  canvas.text((left + right) / 2 - Canvas::text_width("scans") / 2, bottom + 34, "scans", black);
  canvas.text(8, top - 28, "coverage", black);
  // The lines and the legend.
  for (std::size_t k = 0; k < groups.size(); ++k) {
    const Rgb& c = kPalette[k % std::size(kPalette)];
    const std::vector<double>& m = groups[k]->mean_coverage;
    for (std::size_t n = 1; n < m.size(); ++n)
      canvas.line(x_of(static_cast<double>(n)), y_of(m[n - 1]), x_of(static_cast<double>(n + 1)),
                  y_of(m[n]), c, 2);
    if (m.size() == 1) canvas.rect(x_of(1) - 2, y_of(m[0]) - 2, x_of(1) + 2, y_of(m[0]) + 2, c);
    const int ly = top + 10 + static_cast<int>(k) * 24;
    canvas.line(right + 15, ly + 7, right + 40, ly + 7, c, 3);
    canvas.text(right + 48, ly, groups[k]->planner, black);
  }
  return image;
}

std::vector<CompareRun> compare_runs(const CompareOptions& options) {
  std::vector<CompareRun> runs;
  for (int seed = 1; seed <= options.seeds; ++seed)
    for (const fs::path& scene : options.scenes)
      for (const std::string& planner : options.planners) {
        CompareRun run;
        run.id = scene.stem().string() + "-" + planner + "-" + std::to_string(seed);
        run.dir = options.out_dir / "runs" / run.id;
        run.command = "mkdir -p " + quoted(run.dir.string()) + " && " +
                      quoted(options.insitu_binary.string()) + " scan " +
                      quoted(scene.string()) + " --out " + quoted(run.dir.string()) +
                      " --planner " + planner + " --seed " + std::to_string(seed) +
                      " --max-scans " + std::to_string(options.max_scans) + " --threads " +
                      std::to_string(options.threads) + " 2> " +
                      quoted((run.dir / "scan.log").string());
        runs.push_back(std::move(run));
      }
  return runs;
}

int run_compare(const CompareOptions& options) {
  const std::vector<std::string> known = view_planner_names();
  for (const std::string& p : options.planners)
    if (std::find(known.begin(), known.end(), p) == known.end())
      throw InputError("", "--planners", "no planner named '" + p + "'");
  if (options.out_dir.empty()) throw InputError("", "--out", "is required");
  if (!options.merge) {
    if (options.scenes.empty()) throw InputError("", "scenes", "give at least one scene file");
    if (options.planners.empty()) throw InputError("", "--planners", "give at least one planner");
    if (options.seeds < 1) throw InputError("", "--seeds", "must be at least 1");
  }
  std::set<std::string> stems;
  for (const fs::path& s : options.scenes)
    if (!stems.insert(s.stem().string()).second)
      throw InputError(s.string(), "scenes", "two scene files with the same name");

  // A bad scene is bad input before anything runs or is written, with the message `scan` would
  // give: the scene file itself, the object box's reach, the simulated arm at home.
  if (!options.merge)
    for (const fs::path& s : options.scenes) {
      const Scene scene = load_scene(s);
      require_object_in_reach(scene);
      const SimExecutor at_home(scene, /*seed=*/1);  // throws for a home in collision
    }

  const std::vector<CompareRun> runs = compare_runs(options);
  if (options.list) {
    for (const CompareRun& r : runs) std::cout << r.command << "\n";
    return 0;
  }
  int status = 0;
  std::size_t missing = 0;
  if (!options.merge) {
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const CompareRun& r = runs[i];
      if (fs::exists(r.dir / "report.json")) continue;
      if (!options.quiet)
        std::cerr << "insitu compare: " << i + 1 << "/" << runs.size() << ": " << r.id << "\n";
      const int raw = std::system(r.command.c_str());
      if (raw != 0 || !fs::exists(r.dir / "report.json")) {
        std::cerr << "insitu compare: " << r.id << " failed (see " << (r.dir / "scan.log").string()
                  << ")\n";
        status = 1;
        ++missing;
      }
    }
  }

  // The tables, from whatever run folders there are.
  std::vector<std::string> scene_order;
  for (const fs::path& s : options.scenes) scene_order.push_back(scene_name_of(s));
  std::vector<std::string> planner_order = options.planners.empty() ? known : options.planners;
  std::vector<RunFigures> figures;
  const fs::path runs_dir = options.out_dir / "runs";
  std::vector<fs::path> reports;
  if (fs::is_directory(runs_dir))
    for (const auto& entry : fs::directory_iterator(runs_dir))
      if (fs::exists(entry.path() / "report.json")) reports.push_back(entry.path() / "report.json");
  std::sort(reports.begin(), reports.end());
  for (const fs::path& file : reports) {
    std::ifstream in(file);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(file.string(), "", std::string("not JSON: ") + e.what());
    }
    RunFigures f;
    try {
      f = run_figures(j);
    } catch (const std::exception& e) {
      throw InputError(file.string(), "", e.what());
    }
    const bool scene_wanted = scene_order.empty() || std::find(scene_order.begin(), scene_order.end(),
                                                               f.scene) != scene_order.end();
    const bool planner_wanted =
        options.planners.empty() ||
        std::find(options.planners.begin(), options.planners.end(), f.planner) !=
            options.planners.end();
    const bool seed_wanted = options.merge || f.seed <= static_cast<std::uint64_t>(options.seeds);
    if (scene_wanted && planner_wanted && seed_wanted) figures.push_back(std::move(f));
  }
  if (options.merge && !options.scenes.empty() && !options.planners.empty())
    missing = runs.size() > figures.size() ? runs.size() - figures.size() : 0;
  const std::vector<GroupFigures> groups = group_figures(figures, scene_order, planner_order);
  // runs.csv in the groups' order.
  std::vector<RunFigures> ordered = figures;
  {
    auto rank_of = [](const std::vector<std::string>& order, const std::string& name) {
      return static_cast<std::size_t>(std::find(order.begin(), order.end(), name) - order.begin());
    };
    std::stable_sort(ordered.begin(), ordered.end(), [&](const RunFigures& a, const RunFigures& b) {
      return std::make_tuple(rank_of(scene_order, a.scene), a.scene,
                             rank_of(planner_order, a.planner), a.planner, a.seed) <
             std::make_tuple(rank_of(scene_order, b.scene), b.scene,
                             rank_of(planner_order, b.planner), b.planner, b.seed);
    });
  }
  fs::create_directories(options.out_dir);
  write_file_atomically(options.out_dir / "compare.md", compare_markdown(groups, missing));
  write_file_atomically(options.out_dir / "compare.csv", compare_csv(groups));
  write_file_atomically(options.out_dir / "runs.csv", runs_csv(ordered));
  std::size_t i = 0;
  while (i < groups.size()) {
    std::vector<const GroupFigures*> scene_groups;
    std::size_t j = i;
    for (; j < groups.size() && groups[j].scene == groups[i].scene; ++j)
      scene_groups.push_back(&groups[j]);
    write_png_rgb8(options.out_dir / ("coverage-" + groups[i].scene + ".png"),
                   coverage_plot(scene_groups, groups[i].scene + ": coverage per scan, mean over seeds"));
    i = j;
  }
  if (!options.quiet)
    std::cerr << "insitu compare: " << figures.size() << " run(s) in "
              << (options.out_dir / "compare.md").string() << "\n";
  return status;
}

}  // namespace insitu
