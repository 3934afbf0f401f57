#pragma once
/// @file
/// The files of insitu's HTML pages, embedded into the binary at build time
/// (pipeline/CMakeLists.txt): the page templates and the plots' style sheet from web/, and the
/// front-end code report.html inlines, three.js (build/three.module.min.js, an ES module with no
/// imports) and its OrbitControls addon (examples/jsm/controls/OrbitControls.js, which imports
/// "three"), from the npm package pinned by web/package-lock.json (installed with `npm ci` into
/// the build tree).

#include <string_view>

namespace insitu {

/// web/report.html: report.html with its placeholders (pipeline/html.h fill_template()).
std::string_view report_page_template();
/// web/compare.html: compare.html with its placeholders.
std::string_view compare_page_template();
/// web/plot.css: the style every plot of pipeline/plots.h carries inside its <svg>.
std::string_view plot_css();
/// The text of three.module.min.js (MIT licence; its header names it).
std::string_view three_module_js();
/// The text of OrbitControls.js, same package.
std::string_view three_orbit_controls_js();

}  // namespace insitu
