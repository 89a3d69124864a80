// earmag::wmm against an independent WMM2025 implementation: the npm package
// magvar (its author's JavaScript port, tested against NOAA's test values).
//
// The test installs magvar into the build tree with npm (once; later runs reuse
// it), runs core/wmm/magvar_grid.js to print magvar's field on a fixed grid of
// a few hundred points, and requires every point to agree: declination and
// inclination within 0.05 deg, X/Y/Z/H/F within 1 nT, after rounding ours the
// way magvar rounds (Math.round to 0.01 deg and 0.1 nT).
//
// It skips only when node or npm is not on PATH. With npm present, a failed
// install is a failure, with npm's output: a broken registry or a yanked
// version must not turn into a silent pass.
#include "wmm/wmm.h"

#include "support/shell_command.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#ifndef EARMAG_WMM_MAGVAR_VERSION
#define EARMAG_WMM_MAGVAR_VERSION "2.2.0"
#endif
#ifndef EARMAG_WMM_MAGVAR_PREFIX
#define EARMAG_WMM_MAGVAR_PREFIX EARMAG_BINARY_DIR "/core/wmm/npm-magvar"
#endif
#ifndef EARMAG_WMM_MAGVAR_GRID_JS
#define EARMAG_WMM_MAGVAR_GRID_JS EARMAG_SOURCE_DIR "/core/wmm/magvar_grid.js"
#endif

namespace earmag::wmm {
namespace {

using test::CommandResult;
using test::on_path;
using test::run_command;
using test::shell_quote;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The installed magvar's version, or "" when it is not installed.
std::string installed_version(const std::string& package_dir) {
  const std::string text = read_file(package_dir + "/package.json");
  if (text.empty()) return "";
  const nlohmann::json pkg = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!pkg.is_object() || !pkg.contains("version")) return "";
  const nlohmann::json& version = pkg.at("version");
  return version.is_string() ? version.get_ref<const std::string&>() : std::string();
}

// JavaScript's Math.round: the nearest integer, halves toward +infinity.
// (floor(x + 0.5) differs for 0.49999999999999994, so it is not used.)
double js_round(double x) {
  const double r = std::floor(x);
  return (x - r >= 0.5) ? r + 1.0 : r;
}

double round_like_magvar(double value, int decimals) {
  const double factor = std::pow(10.0, decimals);
  return js_round(value * factor) / factor;
}

double angle_diff_deg(double a, double b) { return std::fabs(std::remainder(a - b, 360.0)); }

struct Worst {
  const char* name;
  double limit;      // allowed |ours rounded - magvar|
  double rounded;    // max |ours rounded - magvar|
  double unrounded;  // max |ours - magvar|
  std::string where;
};

TEST(WmmMagvar, AgreesWithMagvarOnAGlobalGrid) {
  if (!on_path("node") || !on_path("npm")) {
    GTEST_SKIP() << "node and npm are needed to install and run the npm package magvar "
                    "(the independent WMM2025 implementation this test compares against), "
                    "and at least one of them is not on PATH";
  }

  const std::string prefix = EARMAG_WMM_MAGVAR_PREFIX;
  const std::string package_dir = prefix + "/node_modules/magvar";
  const std::string wanted = EARMAG_WMM_MAGVAR_VERSION;

  if (installed_version(package_dir) != wanted) {
    const CommandResult install =
        run_command("npm install --no-audit --no-fund --prefix " + shell_quote(prefix) + " " +
            shell_quote("magvar@" + wanted) + " 2>&1");
    ASSERT_EQ(install.exit_code, 0) << "npm install magvar@" << wanted << " into " << prefix
                                    << " failed:\n"
                                    << install.output;
    ASSERT_EQ(installed_version(package_dir), wanted)
        << "npm install reported success but " << package_dir
        << "/package.json does not hold version " << wanted << "; npm said:\n"
        << install.output;
  }

  const std::string stderr_path = prefix + "/magvar_grid.stderr";
  const CommandResult grid = run_command("node " + shell_quote(EARMAG_WMM_MAGVAR_GRID_JS) + " " +
                                 shell_quote(package_dir) + " 2>" + shell_quote(stderr_path));
  ASSERT_EQ(grid.exit_code, 0) << "node magvar_grid.js failed:\n" << read_file(stderr_path);

  const nlohmann::json doc = nlohmann::json::parse(grid.output, nullptr, false);
  ASSERT_FALSE(doc.is_discarded()) << "magvar_grid.js printed something that is not JSON:\n"
                                   << grid.output.substr(0, 2000);
  ASSERT_TRUE(doc.is_object() && doc.contains("magvar_version") && doc.contains("points"))
      << grid.output.substr(0, 2000);
  ASSERT_EQ(doc.at("magvar_version"), wanted);
  const nlohmann::json& points = doc.at("points");
  ASSERT_GE(points.size(), 200u);

  Worst worst[] = {
      {"declination_deg", 0.05, 0, 0, ""}, {"inclination_deg", 0.05, 0, 0, ""},
      {"x_nt", 1.0, 0, 0, ""},             {"y_nt", 1.0, 0, 0, ""},
      {"z_nt", 1.0, 0, 0, ""},             {"h_nt", 1.0, 0, 0, ""},
      {"f_nt", 1.0, 0, 0, ""},
  };
  const Model& model = Model::wmm2025();
  for (const nlohmann::json& pt : points) {
    const double lat = pt.at("lat").get<double>();
    const double lon = pt.at("lon").get<double>();
    const double alt = pt.at("alt_km").get<double>();
    const double year = pt.at("year").get<double>();
    std::ostringstream where;
    where.precision(17);
    where << "lat " << lat << " lon " << lon << " alt " << alt << " km year " << year;

    Result<FieldElements> r = model.evaluate({lat, lon, alt}, year);
    ASSERT_TRUE(r.ok()) << where.str() << ": " << r.error().message;
    const FieldElements& f = *r;

    const double ours[7] = {f.declination_deg, f.inclination_deg, f.north_nt, f.east_nt,
                            f.down_nt,         f.horizontal_nt,   f.total_nt};
    const double theirs[7] = {
        pt.at("declination").get<double>(), pt.at("inclination").get<double>(),
        pt.at("x").get<double>(),           pt.at("y").get<double>(),
        pt.at("z").get<double>(),           pt.at("h").get<double>(),
        pt.at("f").get<double>()};
    for (int k = 0; k < 7; ++k) {
      const bool angle = k < 2;
      const double rounded = round_like_magvar(ours[k], angle ? 2 : 1);
      const double d_rounded =
          angle ? angle_diff_deg(rounded, theirs[k]) : std::fabs(rounded - theirs[k]);
      const double d_unrounded =
          angle ? angle_diff_deg(ours[k], theirs[k]) : std::fabs(ours[k] - theirs[k]);
      EXPECT_LE(d_rounded, worst[k].limit)
          << worst[k].name << " at " << where.str() << ": ours " << ours[k] << " (rounded "
          << rounded << "), magvar " << theirs[k];
      if (d_rounded > worst[k].rounded) {
        worst[k].rounded = d_rounded;
        worst[k].where = where.str();
      }
      worst[k].unrounded = std::max(worst[k].unrounded, d_unrounded);
    }
  }

  std::printf("compared %zu points against magvar %s\n", points.size(), wanted.c_str());
  for (const Worst& w : worst) {
    std::printf("  %-16s max |ours rounded - magvar| %.3g (limit %g)%s%s; unrounded %.3g\n",
                w.name, w.rounded, w.limit, w.where.empty() ? "" : " at ", w.where.c_str(),
                w.unrounded);
    ::testing::Test::RecordProperty(std::string("max_diff_") + w.name, std::to_string(w.rounded));
  }
}

}  // namespace
}  // namespace earmag::wmm
