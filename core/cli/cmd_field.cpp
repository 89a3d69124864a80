// `earmag field`: the Earth's field from WMM2025 at a place and date.
#include "cli/commands.h"
#include "cli/exit_codes.h"
#include "wmm/wmm.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <iostream>

namespace earmag::cli {
namespace {

struct FieldOptions {
  double lat = 0, lon = 0, alt_km = 0;
  double date = 0;  // 0: today
  bool json = false;
  bool extrapolate = false;
};

double today_decimal_year() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  return wmm::decimal_year_from_ymd(tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
}

int field(const FieldOptions& o) {
  const double year = o.date > 0 ? o.date : today_decimal_year();
  const auto& model = wmm::Model::wmm2025();
  auto f = model.evaluate({o.lat, o.lon, o.alt_km}, year, o.extrapolate);
  if (!f) {
    std::cerr << "earmag field: " << f.error().message << "\n";
    return kExitUsage;
  }
  if (o.json) {
    nlohmann::json j = {{"model", model.name()},        {"latitude_deg", o.lat},
                        {"longitude_deg", o.lon},       {"altitude_km", o.alt_km},
                        {"decimal_year", year},         {"north_nt", f->north_nt},
                        {"east_nt", f->east_nt},        {"down_nt", f->down_nt},
                        {"horizontal_nt", f->horizontal_nt}, {"total_nt", f->total_nt},
                        {"declination_deg", f->declination_deg},
                        {"inclination_deg", f->inclination_deg}};
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
  std::printf("%s at %.4f, %.4f, %.3f km, %.3f\n", model.name().c_str(), o.lat, o.lon, o.alt_km, year);
  std::printf("  north       %10.1f nT\n  east        %10.1f nT\n  down        %10.1f nT\n",
              f->north_nt, f->east_nt, f->down_nt);
  std::printf("  horizontal  %10.1f nT\n  total       %10.1f nT\n", f->horizontal_nt, f->total_nt);
  std::printf("  declination %10.2f deg (east positive)\n  inclination %10.2f deg (down positive)\n",
              f->declination_deg, f->inclination_deg);
  return kExitOk;
}

}  // namespace

void add_field_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<FieldOptions>();
  CLI::App* cmd = app.add_subcommand("field", "Print the World Magnetic Model 2025 field at a location");
  cmd->add_option("--lat", opts->lat, "geodetic latitude, degrees north")->required()->check(CLI::Range(-90.0, 90.0));
  cmd->add_option("--lon", opts->lon, "longitude, degrees east")->required()->check(CLI::Range(-180.0, 360.0));
  cmd->add_option("--alt-km", opts->alt_km, "altitude above the WGS-84 ellipsoid, km");
  cmd->add_option("--date", opts->date, "decimal year, e.g. 2026.5 (default: today)");
  cmd->add_flag("--extrapolate", opts->extrapolate, "allow dates outside 2025.0-2030.0");
  cmd->add_flag("--json", opts->json, "machine-readable output");
  cmd->callback([opts, exit_code] { *exit_code = field(*opts); });
}

}  // namespace earmag::cli
