// The picture of an evaluation, like the paper's Fig. 8–10: for every device
// and every user's fused heading, the heading against ground truth over time,
// and the rolling mean absolute error of the pipeline beside the uncalibrated
// and oracle baselines. Stretches where the pipeline said "invalid" are shaded
// in both panels (and the pipeline's error line breaks there), so a pipeline
// that is wrong but says so looks different from one that is silently wrong.
//
// Why: a table gives the totals; the plot shows when an error happens (before
// the second reference, while the radio streams, after a drift) and whether
// validity followed it.
//
// How: evaluate with EvalOptions::keep_traces, then
//   Status s = write_plot(metrics, "run.svg");   // or "run.png"
// A .png is rendered from the SVG by rsvg-convert (Debian package
// librsvg2-bin), found on PATH unless PlotOptions::rsvg_convert names it; a
// missing converter is an error saying so, and nothing is written. Series are
// thinned to at most max_points_per_series points so an hour stays a small file.
//
// Units: x axis seconds from the recording's first truth sample, headings and
// errors degrees.
#pragma once

#include "eval/recording_metrics.h"
#include "plot/svg_plot.h"
#include "util/result.h"

#include <cstddef>
#include <string>

namespace earmag::eval {

struct PlotOptions {
  double rolling_window_s = 5.0;
  size_t max_points_per_series = 4000;
  std::string rsvg_convert;  // path of the converter; empty: look on PATH
};

// Whether write_plot can write this path (.svg, or .png with a converter), so
// a command can refuse before a long evaluation rather than after it.
Status check_plot_target(const std::string& path, const PlotOptions& options = {});

plot::Figure make_figure(const RecordingMetrics& metrics, const PlotOptions& options = {});
// Writes .svg, or .png through rsvg-convert; any other extension is an error.
Status write_plot(const RecordingMetrics& metrics, const std::string& path, const PlotOptions& options = {});

}  // namespace earmag::eval
