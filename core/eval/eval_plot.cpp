#include "eval/eval_plot.h"

#include "util/subprocess.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <sstream>

namespace earmag::eval {
namespace {

using Points = std::vector<std::pair<double, double>>;

// Every n-th point, so at most max points remain (NaN breaks are kept).
Points thin(const Points& p, size_t max) {
  if (max == 0 || p.size() <= max) return p;
  const size_t stride = (p.size() + max - 1) / max;
  Points out;
  out.reserve(max + 1);
  for (size_t i = 0; i < p.size(); ++i)
    if (i % stride == 0 || !std::isfinite(p[i].second)) out.push_back(p[i]);
  return out;
}

// Rolling mean of |error| over the last window_s; a NaN point where samples
// stop for longer than the window, so the line breaks instead of bridging.
Points rolling(const std::vector<std::pair<double, double>>& abs_err, double window_s) {
  Points out;
  out.reserve(abs_err.size());
  std::deque<std::pair<double, double>> win;
  double sum = 0;
  double last_t = -INFINITY;
  for (const auto& [t, e] : abs_err) {
    if (t - last_t > window_s && !out.empty()) out.emplace_back(0.5 * (t + last_t), NAN);
    last_t = t;
    win.emplace_back(t, e);
    sum += e;
    while (win.front().first < t - window_s) {
      sum -= win.front().second;
      win.pop_front();
    }
    out.emplace_back(t, sum / static_cast<double>(win.size()));
  }
  return out;
}

// Intervals (s) where the pipeline's heading was invalid, merged when closer
// than min_gap_s so an hour of flicker stays a few hundred rectangles.
std::vector<std::pair<double, double>> invalid_stretches(const std::vector<EntityTrace::Point>& pts, double t0,
                                                         double min_gap_s) {
  std::vector<std::pair<double, double>> out;
  bool open = false;
  double since = 0, last = 0;
  for (const auto& p : pts) {
    const double t = static_cast<double>(p.t_ns) * 1e-9 - t0;
    if (!p.valid && !open) {
      open = true;
      since = t;
    }
    if (p.valid && open) {
      out.emplace_back(since, t);
      open = false;
    }
    last = t;
  }
  if (open) out.emplace_back(since, last);
  std::vector<std::pair<double, double>> merged;
  for (const auto& iv : out) {
    if (!merged.empty() && iv.first - merged.back().second < min_gap_s) merged.back().second = iv.second;
    else merged.push_back(iv);
  }
  return merged;
}

void add_entity(plot::Figure& f, const std::string& label, const EntityMetrics& m, double t0,
                const PlotOptions& o) {
  const auto& pts = m.trace.estimates;
  double span = 1;
  if (!pts.empty()) span = std::max(1e-3, static_cast<double>(pts.back().t_ns - pts.front().t_ns) * 1e-9);
  const auto invalid = invalid_stretches(pts, t0, span / 1000.0);

  plot::Panel headings;
  headings.y_label = label + " heading (deg)";
  headings.y_min = 0;
  headings.y_max = 360;
  // Invalid headings are not drawn: their value means nothing (a fused one is
  // 0), the shading shows where they are.
  plot::Series truth{"ground truth", "#000000", {}, true};
  plot::Series valid{"heading (valid)", "#1f77b4", {}, true};
  std::vector<std::pair<double, double>> abs_err;
  for (const auto& p : pts) {
    const double t = static_cast<double>(p.t_ns) * 1e-9 - t0;
    truth.points.emplace_back(t, p.truth_deg);
    if (p.valid && std::isfinite(p.estimate_deg)) valid.points.emplace_back(t, p.estimate_deg);
    if (p.counted && p.valid)
      abs_err.emplace_back(t, std::abs(std::remainder(static_cast<double>(p.estimate_deg) - p.truth_deg, 360.0)));
  }
  for (auto* s : {&truth, &valid}) s->points = thin(s->points, o.max_points_per_series);
  headings.series = {truth, valid};
  headings.shaded = invalid;
  headings.shaded_label = "heading invalid";

  auto baseline = [&](const std::vector<std::pair<int64_t, float>>& e) {
    std::vector<std::pair<double, double>> v;
    v.reserve(e.size());
    for (const auto& [t, err] : e) v.emplace_back(static_cast<double>(t) * 1e-9 - t0, err);
    return thin(rolling(v, o.rolling_window_s), o.max_points_per_series);
  };
  char window[32];
  std::snprintf(window, sizeof window, "%.0f s", o.rolling_window_s);
  plot::Panel errors;
  errors.y_label = label + " rolling mean |error| (deg)";
  errors.series = {{std::string("pipeline ") + window, "#1f77b4",
                    thin(rolling(abs_err, o.rolling_window_s), o.max_points_per_series), false},
                   {"oracle", "#9467bd", baseline(m.trace.oracle_abs_error), false},
                   {"uncalibrated (clipped)", "#d62728", baseline(m.trace.uncalibrated_abs_error), false}};
  // Scaled to the pipeline and the oracle, so a few degrees stay visible next
  // to an uncalibrated error of tens (which the chart clips at the top).
  double top = 0;
  for (size_t i = 0; i < 2; ++i)
    for (const auto& [t, e] : errors.series[i].points)
      if (std::isfinite(e)) top = std::max(top, e);
  errors.y_min = 0;
  errors.y_max = std::clamp(1.25 * top, 10.0, 180.0);
  errors.shaded = invalid;
  errors.shaded_label = "heading invalid";
  f.panels.push_back(std::move(headings));
  f.panels.push_back(std::move(errors));
}

std::string extension_of(const std::string& path) {
  const auto dot = path.rfind('.');
  if (dot == std::string::npos || path.find('/', dot) != std::string::npos) return "";
  std::string e = path.substr(dot + 1);
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

Result<std::string> converter_for(const std::string& path, const PlotOptions& o) {
  auto converter = find_on_path(o.rsvg_convert.empty() ? std::string("rsvg-convert") : o.rsvg_convert);
  if (!converter)
    return make_error("cannot write " + path + ": PNG needs rsvg-convert (" + converter.error().message +
                      "; install the Debian package librsvg2-bin, or write a .svg)");
  return converter;
}

}  // namespace

plot::Figure make_figure(const RecordingMetrics& m, const PlotOptions& o) {
  plot::Figure f;
  f.title = "earmag eval: " + m.recording + (m.damage ? " (damaged: complete prefix)" : "");
  f.x_label = "time since the first ground truth sample (s)";
  f.panel_height = 200;
  const double t0 = m.t0_ns ? static_cast<double>(*m.t0_ns) * 1e-9 : 0.0;
  for (const auto& [id, e] : m.devices) add_entity(f, id, e, t0, o);
  for (const auto& [id, e] : m.fused) add_entity(f, id + " fused", e, t0, o);
  return f;
}

Status check_plot_target(const std::string& path, const PlotOptions& o) {
  const std::string ext = extension_of(path);
  if (ext == "svg") return Status::Ok();
  if (ext != "png") return make_error(path + ": the plot must be a .svg or .png file");
  auto converter = converter_for(path, o);
  if (!converter) return converter.error();
  return Status::Ok();
}

Status write_plot(const RecordingMetrics& m, const std::string& path, const PlotOptions& o) {
  if (Status s = check_plot_target(path, o); !s) return s;
  const plot::Figure figure = make_figure(m, o);
  if (extension_of(path) == "svg") return plot::write_svg(figure, path);

  auto converter = converter_for(path, o);
  if (!converter) return converter.error();
  const std::string svg = path + ".tmp.svg";
  if (Status s = plot::write_svg(figure, svg); !s) return s;
  auto child = Subprocess::start({{*converter, "-f", "png", "-o", path, svg}, "", ""});
  if (!child) {
    std::remove(svg.c_str());
    return make_error("cannot write " + path + ": " + child.error().message);
  }
  const int rc = child->wait(300);
  std::remove(svg.c_str());
  if (rc != 0)
    return make_error("cannot write " + path + ": rsvg-convert " +
                      (rc < 0 ? std::string("timed out") : "exited with code " + std::to_string(rc)));
  return Status::Ok();
}

}  // namespace earmag::eval
