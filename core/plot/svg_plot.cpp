#include "plot/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "util/xml_escape.h"

namespace earmag::plot {
namespace {

constexpr int kLeft = 70, kRight = 20, kTop = 40, kGap = 50, kBottom = 45;

std::string num(double v) {
  if (std::abs(v) < 1e-9) v = 0;  // no "-0.0" tick labels
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

// A "nice" tick step for a range: 1, 2 or 5 times a power of ten.
double tick_step(double range, int target) {
  const double raw = range / std::max(target, 1);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

// The x range shared by every panel: all points', or [0, 1] when there is none.
std::pair<double, double> x_range(const Figure& f) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  for (const auto& p : f.panels)
    for (const auto& s : p.series)
      for (const auto& [x, y] : s.points) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
      }
  if (!(x1 > x0)) {
    x0 = 0;
    x1 = 1;
  }
  return {x0, x1};
}

// A panel's y range: as given, or its finite points' padded by 5% each way.
std::pair<double, double> y_range(const Panel& p) {
  double y0 = p.y_min, y1 = p.y_max;
  if (y1 > y0) return {y0, y1};
  y0 = std::numeric_limits<double>::infinity();
  y1 = -y0;
  for (const auto& s : p.series)
    for (const auto& [x, y] : s.points)
      if (std::isfinite(y)) {
        y0 = std::min(y0, y);
        y1 = std::max(y1, y);
      }
  if (!(y1 > y0)) {
    y0 = 0;
    y1 = 1;
  }
  const double pad = 0.05 * (y1 - y0);
  return {y0 - pad, y1 + pad};
}

// One panel's data-to-pixel mapping.
struct Scale {
  double x0, x1, y0, y1;
  int plot_w, top, height;
  double sx(double x) const { return kLeft + (x - x0) / (x1 - x0) * plot_w; }
  double sy(double y) const { return top + height - (y - y0) / (y1 - y0) * height; }
};

void draw_shading(std::ostringstream& o, const Panel& p, const Scale& c) {
  for (const auto& [a, b] : p.shaded)
    o << "<rect x=\"" << num(c.sx(a)) << "\" y=\"" << c.top << "\" width=\"" << num(c.sx(b) - c.sx(a))
      << "\" height=\"" << c.height << "\" fill=\"#2ca02c\" fill-opacity=\"0.12\"/>\n";
}

void draw_axes(std::ostringstream& o, const Panel& p, const Scale& c) {
  o << "<rect x=\"" << kLeft << "\" y=\"" << c.top << "\" width=\"" << c.plot_w << "\" height=\""
    << c.height << "\" fill=\"none\" stroke=\"#444\"/>\n";
  const double ys = tick_step(c.y1 - c.y0, 5);
  for (double y = std::ceil(c.y0 / ys) * ys; y <= c.y1; y += ys)
    o << "<line x1=\"" << kLeft << "\" x2=\"" << kLeft + c.plot_w << "\" y1=\"" << num(c.sy(y))
      << "\" y2=\"" << num(c.sy(y)) << "\" stroke=\"#ddd\"/><text x=\"" << kLeft - 6 << "\" y=\""
      << num(c.sy(y) + 4) << "\" text-anchor=\"end\">" << num(y) << "</text>\n";
  const double xs = tick_step(c.x1 - c.x0, 10);
  for (double x = std::ceil(c.x0 / xs) * xs; x <= c.x1; x += xs)
    o << "<text x=\"" << num(c.sx(x)) << "\" y=\"" << c.top + c.height + 16
      << "\" text-anchor=\"middle\">" << num(x) << "</text>\n";
  o << "<text transform=\"translate(16," << c.top + c.height / 2 << ") rotate(-90)\" "
    << "text-anchor=\"middle\">" << util::xml_escape(p.y_label) << "</text>\n";
}

// Dots inside the y range only; a line clamped to it, broken at NaN.
void draw_series(std::ostringstream& o, const Series& s, const Scale& c) {
  if (s.dots) {
    o << "<g fill=\"" << s.color << "\">";
    for (const auto& [x, y] : s.points)
      if (std::isfinite(y) && y >= c.y0 && y <= c.y1)
        o << "<circle cx=\"" << num(c.sx(x)) << "\" cy=\"" << num(c.sy(y)) << "\" r=\"1.2\"/>";
    o << "</g>\n";
    return;
  }
  o << "<path fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"1.3\" d=\"";
  bool pen = false;
  for (const auto& [x, y] : s.points) {
    if (!std::isfinite(y)) {
      pen = false;
      continue;
    }
    o << (pen ? "L" : "M") << num(c.sx(x)) << " " << num(c.sy(std::clamp(y, c.y0, c.y1))) << " ";
    pen = true;
  }
  o << "\"/>\n";
}

// The series, each with its legend entry left to right, then the shading's.
void draw_panel_contents(std::ostringstream& o, const Panel& p, const Scale& c) {
  int legend_x = kLeft + 8;
  for (const auto& s : p.series) {
    draw_series(o, s, c);
    o << "<rect x=\"" << legend_x << "\" y=\"" << c.top + 8 << "\" width=\"12\" height=\"4\" fill=\""
      << s.color << "\"/><text x=\"" << legend_x + 16 << "\" y=\"" << c.top + 14 << "\">"
      << util::xml_escape(s.label) << "</text>\n";
    legend_x += 28 + 8 * static_cast<int>(s.label.size());
  }
  if (!p.shaded.empty() && !p.shaded_label.empty())
    o << "<rect x=\"" << legend_x << "\" y=\"" << c.top + 6 << "\" width=\"12\" height=\"8\" fill=\"#2ca02c\" "
      << "fill-opacity=\"0.3\"/><text x=\"" << legend_x + 16 << "\" y=\"" << c.top + 14 << "\">"
      << util::xml_escape(p.shaded_label) << "</text>\n";
}

}  // namespace

std::string to_svg(const Figure& f) {
  const auto [x0, x1] = x_range(f);
  const int plot_w = f.width - kLeft - kRight;
  const int height = kTop + static_cast<int>(f.panels.size()) * (f.panel_height + kGap) + kBottom - kGap;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << f.width << "\" height=\"" << height
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    << "<text x=\"" << f.width / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">"
    << util::xml_escape(f.title) << "</text>\n";
  for (size_t pi = 0; pi < f.panels.size(); ++pi) {
    const Panel& p = f.panels[pi];
    const auto [y0, y1] = y_range(p);
    const int top = kTop + static_cast<int>(pi) * (f.panel_height + kGap);
    const Scale c{x0, x1, y0, y1, plot_w, top, f.panel_height};
    draw_shading(o, p, c);
    draw_axes(o, p, c);
    draw_panel_contents(o, p, c);
  }
  o << "<text x=\"" << kLeft + plot_w / 2 << "\" y=\"" << height - 8 << "\" text-anchor=\"middle\">"
    << util::xml_escape(f.x_label) << "</text>\n</svg>\n";
  return o.str();
}

Status write_svg(const Figure& figure, const std::string& path) {
  std::ofstream out(path);
  if (!out) return make_error(path + ": cannot open for writing");
  out << to_svg(figure);
  out.close();
  if (!out) return make_error(path + ": write failed");
  return Status::Ok();
}

}  // namespace earmag::plot
