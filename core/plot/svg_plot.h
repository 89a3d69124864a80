// Minimal SVG line charts for docs and evaluation reports.
//
// A figure is a vertical stack of panels sharing the x axis; each panel has
// its own y range, line series and shaded x intervals (e.g. "radio active").
// No dependency beyond the standard library: the output is a plain SVG file
// any browser or GitHub shows.
#pragma once

#include "util/result.h"

#include <string>
#include <utility>
#include <vector>

namespace earmag::plot {

struct Series {
  std::string label;
  std::string color;  // CSS colour, e.g. "#1f77b4"
  std::vector<std::pair<double, double>> points;  // (x, y); NaN y breaks the line
  bool dots = false;  // draw as points instead of a line (wrapping headings)
};

struct Panel {
  std::string y_label;
  double y_min = 0, y_max = 0;  // equal: fit to the data
  std::vector<Series> series;
  std::vector<std::pair<double, double>> shaded;  // x intervals
  std::string shaded_label;
};

struct Figure {
  std::string title;
  std::string x_label;
  std::vector<Panel> panels;
  int width = 960;
  int panel_height = 260;
};

std::string to_svg(const Figure& figure);
Status write_svg(const Figure& figure, const std::string& path);

}  // namespace earmag::plot
