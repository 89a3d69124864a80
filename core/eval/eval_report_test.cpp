// What `earmag eval` prints: JSON key names and values, the table, the
// comparison of two runs, and the plot.
#include "eval/eval_plot.h"
#include "eval/eval_report.h"

#include "eval/eval_test_support.h"
#include "util/subprocess.h"

#include <gtest/gtest.h>

#include <fstream>
#include <regex>

namespace earmag::eval {
namespace {

using nlohmann::json;
using testing::at;
using testing::SyntheticRecording;
using testing::temp_path;
using testing::times_80hz;

double ramp(double t) { return 300.0 + 20.0 * t; }

// u0/left: constant error after a commit at 4 s (headings invalid over [8, 10));
// u0/right: headings but never committed; u0 fused: constant error.
std::string write_run(const std::string& name, double error_deg) {
  SyntheticRecording r(temp_path(name));
  r.scramble = true;  // file order is not sample order
  testing::truth_track(r, "u0/left", 0.0, 20.0, ramp);
  testing::truth_track(r, "u0/right", 0.0, 20.0, ramp);
  testing::truth_track(r, "u0/head", 0.0, 20.0, ramp);
  for (double t : times_80hz(0.0, 20.0)) {
    const bool valid = t >= 4.0 - 1e-9 && !(t >= 8.0 && t < 10.0);
    r.heading("u0/left", at(t), ramp(t) + error_deg, valid, msg::HEADING_HEALTH_INVALID);
    r.heading("u0/right", at(t), ramp(t), false, msg::HEADING_NO_CALIBRATION);
    r.fused("u0", at(t), ramp(t) + error_deg, t >= 4.0 - 1e-9);
  }
  for (int i = 1; i <= 3; ++i) r.reference("u0/left", at(i + 1), static_cast<uint64_t>(i), true);
  r.reference("u0/left", at(2.5), 9, false, msg::REJECT_LANDSCAPE);
  r.calibration("u0/left", at(4.0), msg::CALIBRATION_COMMITTED, 1);
  EXPECT_TRUE(r.close());
  return r.path();
}

RecordingMetrics run(const std::string& path, bool traces = false) {
  EvalOptions o;
  o.keep_traces = traces;
  auto m = evaluate_file(path, o);
  EXPECT_TRUE(m.ok()) << (m ? "" : m.error().message);
  return m ? *m : RecordingMetrics{};
}

TEST(EvalReport, JsonHasTheDocumentedKeysAndValues) {
  const std::string path = write_run("json.mcap", 2.0);
  const json j = to_json(run(path));
  for (const char* key : {"recording", "complete", "damage", "messages", "ignored_messages", "undecodable",
                          "rejected_truth", "warnings", "k", "nothing_to_score", "devices", "fused"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["recording"], path);
  EXPECT_EQ(j["complete"], true);
  EXPECT_TRUE(j["damage"].is_null());
  EXPECT_TRUE(j["nothing_to_score"].is_null());

  const json& d = j["devices"]["u0/left"];
  for (const char* key :
       {"calibrated", "estimates", "samples", "valid_fraction", "rmse_deg", "mean_abs_deg", "p95_deg", "max_deg",
        "silent_error_fraction", "streaming", "quiet", "refs_to_first", "first_commit_s", "refs_to_first_valid",
        "first_valid_s", "after_k", "after_k_oracle", "uncalibrated_rmse_deg",
        "uncalibrated_mean_abs_deg", "uncalibrated_p95_deg", "oracle_rmse_deg", "oracle_mean_abs_deg",
        "oracle_p95_deg", "oracle_ratio", "compass_oracle_rmse_deg", "compass_oracle_mean_abs_deg", "filter_gain",
        "references", "rejected_headings", "unmatched", "unscored",
        "invalid_reasons"})
    EXPECT_TRUE(d.contains(key)) << key;
  EXPECT_EQ(d.size(), 32u);  // nothing undocumented
  // The split by radio/audio state has the keys of the whole, and adds up to it.
  for (const char* part : {"streaming", "quiet"})
    for (const char* key :
         {"samples", "valid_fraction", "rmse_deg", "mean_abs_deg", "p95_deg", "max_deg", "silent_error_fraction"})
      EXPECT_TRUE(d[part].contains(key)) << part << "." << key;
  EXPECT_EQ(d["streaming"]["samples"].get<uint64_t>() + d["quiet"]["samples"].get<uint64_t>(),
            d["samples"].get<uint64_t>());
  EXPECT_EQ(d["calibrated"], true);
  EXPECT_EQ(d["samples"], 1280);
  EXPECT_NEAR(d["rmse_deg"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(d["mean_abs_deg"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(d["valid_fraction"].get<double>(), 1120.0 / 1280.0, 1e-12);
  EXPECT_EQ(d["silent_error_fraction"], 0.0);
  EXPECT_EQ(d["refs_to_first"], 3);
  EXPECT_EQ(d["refs_to_first_valid"], 3);
  EXPECT_NEAR(d["first_valid_s"].get<double>(), 4.0, 1e-9);
  EXPECT_NEAR(d["first_commit_s"].get<double>(), 4.0, 1e-9);
  EXPECT_EQ(d["after_k"].size(), 3u);
  EXPECT_NEAR(d["after_k"]["2"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(d["after_k"]["3"].get<double>(), 2.0, 1e-3);
  EXPECT_TRUE(d["after_k"]["5"].is_null());  // 3 accepted
  EXPECT_EQ(d["references"], (json{{"accepted", 3}, {"REJECT_LANDSCAPE", 1}}));
  EXPECT_EQ(d["invalid_reasons"], (json{{"HEADING_HEALTH_INVALID", 160}}));
  EXPECT_TRUE(d["oracle_rmse_deg"].is_null());  // no raw data in this recording

  const json& never = j["devices"]["u0/right"];
  EXPECT_EQ(never["calibrated"], false);
  for (const char* key : {"rmse_deg", "mean_abs_deg", "p95_deg", "max_deg", "valid_fraction",
                          "silent_error_fraction", "refs_to_first", "first_commit_s", "uncalibrated_rmse_deg",
                          "oracle_rmse_deg", "oracle_ratio"})
    EXPECT_TRUE(never[key].is_null()) << key;
  EXPECT_TRUE(never["after_k"]["2"].is_null());
  EXPECT_EQ(never["estimates"], 1600);

  const json& f = j["fused"]["u0"];
  EXPECT_EQ(f["calibrated"], true);
  EXPECT_NEAR(f["rmse_deg"].get<double>(), 2.0, 1e-3);
  EXPECT_EQ(f["refs_to_first"], 3);
}

TEST(EvalReport, EveryJsonKeyCarriesItsOwnMetric) {
  // Distinct values everywhere, so a key wired to the wrong field shows.
  EntityMetrics m;
  m.first_commit_ns = 1;
  m.estimates = 100;
  m.errors.samples = 80;
  m.errors.rmse_deg = 1.5;
  m.errors.mean_abs_deg = 2.5;
  m.errors.p95_deg = 3.5;
  m.errors.max_deg = 4.5;
  m.errors.valid_fraction = 0.5;
  m.errors.silent_error_fraction = 0.25;
  m.refs_to_first = 7;
  m.first_commit_s = 8.5;
  m.after_k_rmse_deg = {{2, 9.5}, {3, std::nullopt}};
  m.uncalibrated.rmse_deg = 10.5;
  m.uncalibrated.mean_abs_deg = 11.5;
  m.uncalibrated.p95_deg = 12.5;
  m.oracle.rmse_deg = 0.75;
  m.oracle.mean_abs_deg = 0.625;
  m.oracle.p95_deg = 0.875;
  m.references = {{"accepted", 4}, {"REJECT_STALE", 2}};
  m.rejected_headings = 3;
  m.unmatched = 5;
  m.unscored = 6;
  m.invalid_reasons = {{"HEADING_NO_GRAVITY", 9}};
  const json j = to_json(m, {2, 3});
  EXPECT_EQ(j["calibrated"], true);
  EXPECT_EQ(j["estimates"], 100);
  EXPECT_EQ(j["samples"], 80);
  EXPECT_EQ(j["rmse_deg"], 1.5);
  EXPECT_EQ(j["mean_abs_deg"], 2.5);
  EXPECT_EQ(j["p95_deg"], 3.5);
  EXPECT_EQ(j["max_deg"], 4.5);
  EXPECT_EQ(j["valid_fraction"], 0.5);
  EXPECT_EQ(j["silent_error_fraction"], 0.25);
  EXPECT_EQ(j["refs_to_first"], 7);
  EXPECT_EQ(j["first_commit_s"], 8.5);
  EXPECT_EQ(j["after_k"], (json{{"2", 9.5}, {"3", nullptr}}));
  EXPECT_EQ(j["uncalibrated_rmse_deg"], 10.5);
  EXPECT_EQ(j["uncalibrated_mean_abs_deg"], 11.5);
  EXPECT_EQ(j["uncalibrated_p95_deg"], 12.5);
  EXPECT_EQ(j["oracle_rmse_deg"], 0.75);
  EXPECT_EQ(j["oracle_mean_abs_deg"], 0.625);
  EXPECT_EQ(j["oracle_p95_deg"], 0.875);
  EXPECT_EQ(j["oracle_ratio"], 2.0);  // 1.5 / 0.75
  EXPECT_EQ(j["references"], (json{{"accepted", 4}, {"REJECT_STALE", 2}}));
  EXPECT_EQ(j["rejected_headings"], 3);
  EXPECT_EQ(j["unmatched"], 5);
  EXPECT_EQ(j["unscored"], 6);
  EXPECT_EQ(j["invalid_reasons"], (json{{"HEADING_NO_GRAVITY", 9}}));
  m.errors.rmse_deg = NAN;  // never printed as a number JSON cannot hold
  EXPECT_TRUE(to_json(m, {2})["rmse_deg"].is_null());
}

TEST(EvalReport, KeysOfAfterKFollowTheRequestedK) {
  EvalOptions o;
  o.k = {1, 4};
  auto m = evaluate_file(write_run("k.mcap", 2.0), o);
  ASSERT_TRUE(m.ok());
  const json after = to_json(*m)["devices"]["u0/left"]["after_k"];
  EXPECT_EQ(after.size(), 2u);
  EXPECT_TRUE(after.contains("1") && after.contains("4"));
  EXPECT_EQ(to_json(*m)["k"], (json{1, 4}));
}

TEST(EvalReport, TableShowsEveryDeviceAndFusedRow) {
  const std::string table = format_table(run(write_run("table.mcap", 2.0)));
  EXPECT_TRUE(std::regex_search(table, std::regex(R"(u0/left\s+1280\s+87\.5\s+2\.00\s+2\.00\s+2\.00\s+0\.00\s+3\s+3\s+2\.00\s+2\.00\s+-)")))
      << table;
  EXPECT_NE(table.find("u0/right"), std::string::npos);
  EXPECT_NE(table.find("never calibrated"), std::string::npos);
  EXPECT_TRUE(std::regex_search(table, std::regex(R"(u0 fused\s+1280\s+100\.0\s+2\.00)"))) << table;
  EXPECT_NE(table.find("REJECT_LANDSCAPE 1"), std::string::npos);
}

TEST(EvalReport, ComparisonPutsTwoRunsSideBySide) {
  const RecordingMetrics a = run(write_run("a.mcap", 2.0));
  const RecordingMetrics b = run(write_run("b.mcap", 3.0));
  const json j = compare_json(a, b);
  EXPECT_EQ(j.size(), 2u);
  EXPECT_NEAR(j["a"]["devices"]["u0/left"]["rmse_deg"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(j["b"]["devices"]["u0/left"]["rmse_deg"].get<double>(), 3.0, 1e-3);
  EXPECT_EQ(j["a"]["recording"], a.recording);
  EXPECT_EQ(j["b"]["recording"], b.recording);
  const std::string text = format_comparison(a, b);
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(u0/left\n\s+A\s+B\s+B-A\n\s+samples\s+1280\s+1280\s+\+0)"))) << text;
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(rmse \(deg\)\s+2\.00\s+3\.00\s+\+1\.00)"))) << text;
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(u0 fused\n(.*\n)*?\s+mean \|e\| \(deg\)\s+2\.00\s+3\.00\s+\+1\.00)")))
      << text;
  EXPECT_NE(text.find("A: " + a.recording), std::string::npos);
}

TEST(EvalPlot, FigureHasTwoPanelsPerEntityAndShadesInvalidStretches) {
  const plot::Figure f = make_figure(run(write_run("plot.mcap", 2.0), true));
  ASSERT_EQ(f.panels.size(), 6u);  // left, right, fused: heading + rolling error each
  const plot::Panel& left = f.panels[0];
  // Invalid before the commit at 4 s, and over [8, 10).
  ASSERT_EQ(left.shaded.size(), 2u);
  EXPECT_NEAR(left.shaded[0].second, 4.0, 0.02);
  EXPECT_NEAR(left.shaded[1].first, 8.0, 1e-6);
  EXPECT_NEAR(left.shaded[1].second, 10.0, 1e-6);
  // The rolling error of the pipeline: 2 deg wherever it is defined.
  const plot::Series& err = f.panels[1].series.at(0);
  ASSERT_FALSE(err.points.empty());
  for (const auto& [t, e] : err.points) {
    if (!std::isfinite(e)) continue;
    EXPECT_NEAR(e, 2.0, 1e-3) << t;
  }
  // The right bud was invalid throughout.
  ASSERT_EQ(f.panels[2].shaded.size(), 1u);
  EXPECT_NEAR(f.panels[2].shaded[0].first, 0.0, 1e-6);
}

TEST(EvalPlot, WritesSvgAndPngAndSaysWhenTheConverterIsMissing) {
  const RecordingMetrics m = run(write_run("plotfile.mcap", 2.0), true);
  const std::string svg = temp_path("plot.svg");
  ASSERT_TRUE(write_plot(m, svg).ok());
  std::ifstream in(svg);
  std::string head(4, '\0');
  in.read(head.data(), 4);
  EXPECT_EQ(head, "<svg");

  PlotOptions missing;
  missing.rsvg_convert = "/nonexistent/rsvg-convert";
  const std::string png = temp_path("plot.png");
  const Status s = write_plot(m, png, missing);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("librsvg2-bin"), std::string::npos) << s.message();
  EXPECT_FALSE(std::ifstream(png).good());

  EXPECT_FALSE(write_plot(m, temp_path("plot.jpg")).ok());
  EXPECT_FALSE(check_plot_target("plot.jpg").ok());
  EXPECT_FALSE(check_plot_target("plot", {}).ok());
  EXPECT_TRUE(check_plot_target("dir.png/plot.SVG").ok());
  EXPECT_FALSE(check_plot_target("plot.png", missing).ok());

  // scripts/test.sh installs librsvg2-bin (scripts/deps.txt): the PNG path always runs.
  ASSERT_TRUE(find_on_path("rsvg-convert")) << "rsvg-convert missing: install librsvg2-bin (scripts/deps.txt)";
  ASSERT_TRUE(write_plot(m, png).ok());
  std::ifstream p(png, std::ios::binary);
  std::string magic(4, '\0');
  p.read(magic.data(), 4);
  EXPECT_EQ(magic, "\x89PNG");
  EXPECT_FALSE(std::ifstream(png + ".tmp.svg").good());  // the intermediate SVG is removed
}

}  // namespace
}  // namespace earmag::eval
