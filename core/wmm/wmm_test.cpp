// Unit tests for earmag::wmm: the official WMM2025 test values, the pole,
// input validation, coefficient-file validation and decimal_year_from_ymd().
#include "wmm/wmm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace earmag::wmm {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

const Model& wmm() { return Model::wmm2025(); }

FieldElements eval_ok(double lat, double lon, double alt_km, double year) {
  Result<FieldElements> r = wmm().evaluate({lat, lon, alt_km}, year);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? *r : FieldElements{};
}

std::string read_source_cof() {
  std::ifstream in(EARMAG_SOURCE_DIR "/data/wmm/WMM2025.COF", std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string join_lines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

// Index (0-based) of the coefficient line for degree n, order m.
std::size_t line_index_of(const std::vector<std::string>& lines, int n, int m) {
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::istringstream f(lines[i]);
    int ln = -1;
    int lm = -1;
    if (f >> ln >> lm && ln == n && lm == m) return i;
  }
  ADD_FAILURE() << "no line for n=" << n << " m=" << m;
  return 0;
}

std::string parse_error(const std::string& text) {
  Result<Model> r = Model::from_cof_text(text, "test.COF");
  if (r.ok()) return "(parsed without error)";
  return r.error().message;
}

// --- Official test values -------------------------------------------------

// The twelve test points of the WMM2025 technical report, as NOAA/NCEI
// distribute them in WMM2025_TEST_VALUES.txt with WMM2025COF.zip: components
// printed to 0.1 nT, angles to 0.01 deg.
struct OfficialRow {
  double year, alt_km, lat, lon;
  double x, y, z, h, f, incl, decl;
};
const OfficialRow kOfficial[] = {
    {2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5, 6523.2, 55178.5, 83.21, 1.28},
    {2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2, 39677.9, 41064.3, -14.93, -0.16},
    {2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5, 16898.1, 54698.2, -72.00, 68.78},
    {2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8, 6216.7, 52964.9, 83.26, 0.85},
    {2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1, 37688.7, 39032.1, -15.08, -0.15},
    {2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7, 15917.1, 52035.0, -72.19, 68.21},
    {2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4, 6507.5, 55253.9, 83.24, 2.59},
    {2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8, 39702.0, 41036.9, -14.65, -0.24},
    {2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7, 16908.3, 54474.2, -71.92, 68.49},
    {2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5, 6201.1, 53034.3, 83.29, 2.16},
    {2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8, 37711.8, 39007.4, -14.81, -0.23},
    {2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7, 15927.0, 51825.7, -72.10, 67.93},
};

TEST(WmmOfficial, ReportTestValuesToPrintedPrecision) {
  // Half a unit of the printed digit, plus a hair for the binary representation
  // of the printed decimal.
  constexpr double kNt = 0.05 + 1e-9;
  constexpr double kDeg = 0.005 + 1e-9;
  for (const OfficialRow& row : kOfficial) {
    SCOPED_TRACE(::testing::Message() << row.year << " " << row.alt_km << " km " << row.lat
                                      << " " << row.lon);
    const FieldElements f = eval_ok(row.lat, row.lon, row.alt_km, row.year);
    EXPECT_NEAR(f.north_nt, row.x, kNt);
    EXPECT_NEAR(f.east_nt, row.y, kNt);
    EXPECT_NEAR(f.down_nt, row.z, kNt);
    EXPECT_NEAR(f.horizontal_nt, row.h, kNt);
    EXPECT_NEAR(f.total_nt, row.f, kNt);
    EXPECT_NEAR(f.inclination_deg, row.incl, kDeg);
    EXPECT_NEAR(f.declination_deg, row.decl, kDeg);
    EXPECT_EQ(f.decimal_year, row.year);
  }
}

TEST(WmmOfficial, ReportWorkedExampleToTenDecimals) {
  // The report's worked example (2027.5, 100 km, 80 S, 240 E), whose final
  // values it prints to ten decimals (angles in radians). Both sides are
  // double sums of ~90 terms of up to 3e4 nT, so agreement to 1e-8 nT is what
  // is left after rounding: anything larger is a real difference.
  const FieldElements f = eval_ok(-80.0, 240.0, 100.0, 2027.5);
  EXPECT_NEAR(f.north_nt, 5983.9760496518, 1e-8);
  EXPECT_NEAR(f.east_nt, 14760.1359757868, 1e-8);
  EXPECT_NEAR(f.down_nt, -49317.6706154255, 1e-8);
  EXPECT_NEAR(f.horizontal_nt, 15927.0079860130, 1e-8);
  EXPECT_NEAR(f.total_nt, 51825.6907172314, 1e-8);
  EXPECT_NEAR(f.declination_deg / kRadToDeg, 1.1856308407, 1e-10);
  EXPECT_NEAR(f.inclination_deg / kRadToDeg, -1.2584221541, 1e-10);
}

TEST(WmmModel, Metadata) {
  EXPECT_EQ(wmm().name(), "WMM-2025");
  EXPECT_EQ(wmm().release_date(), "11/13/2024");
  EXPECT_DOUBLE_EQ(wmm().epoch(), 2025.0);
  EXPECT_DOUBLE_EQ(wmm().valid_from(), 2025.0);
  EXPECT_DOUBLE_EQ(wmm().valid_until(), 2030.0);
}

TEST(WmmModel, EmbeddedCoefficientsAreTheDataFile) {
  Result<Model> from_file = Model::from_cof_text(read_source_cof(), "WMM2025.COF");
  ASSERT_TRUE(from_file.ok()) << from_file.error().message;
  for (double lat = -90.0; lat <= 90.0; lat += 15.0) {
    for (double lon = -180.0; lon < 180.0; lon += 40.0) {
      const GeodeticPoint p{lat, lon, 3.0};
      Result<FieldElements> a = wmm().evaluate(p, 2028.25);
      Result<FieldElements> b = from_file->evaluate(p, 2028.25);
      ASSERT_TRUE(a.ok() && b.ok());
      EXPECT_EQ(a->north_nt, b->north_nt);
      EXPECT_EQ(a->east_nt, b->east_nt);
      EXPECT_EQ(a->down_nt, b->down_nt);
    }
  }
}

TEST(WmmModel, ConcurrentFirstUseIsSafe) {
  std::vector<std::thread> threads;
  std::vector<double> totals(4, 0.0);
  for (std::size_t i = 0; i < totals.size(); ++i) {
    threads.emplace_back([&totals, i] {
      Result<FieldElements> r = Model::wmm2025().evaluate({45.0, 7.0, 0.0}, 2026.0);
      totals[i] = r.ok() ? r->total_nt : -1.0;
    });
  }
  for (std::thread& t : threads) t.join();
  for (double total : totals) EXPECT_EQ(total, totals[0]);
  EXPECT_GT(totals[0], 40000.0);
}

// --- Geometry: poles, longitude wrap, time -----------------------------------

TEST(WmmGeometry, ElementsAreConsistent) {
  const FieldElements f = eval_ok(47.37, 8.54, 0.4, 2026.5);
  EXPECT_NEAR(f.horizontal_nt, std::hypot(f.north_nt, f.east_nt), 1e-9);
  EXPECT_NEAR(f.total_nt, std::hypot(f.horizontal_nt, f.down_nt), 1e-9);
  EXPECT_NEAR(f.declination_deg, std::atan2(f.east_nt, f.north_nt) * kRadToDeg, 1e-12);
  EXPECT_NEAR(f.inclination_deg, std::atan2(f.down_nt, f.horizontal_nt) * kRadToDeg, 1e-12);
  // Central Europe: small easterly declination, steep downward inclination.
  EXPECT_GT(f.declination_deg, 0.0);
  EXPECT_LT(f.declination_deg, 6.0);
  EXPECT_GT(f.inclination_deg, 60.0);
  EXPECT_LT(f.inclination_deg, 66.0);
}

TEST(WmmGeometry, PoleIsTheLimitAlongTheMeridian) {
  for (double pole : {90.0, -90.0}) {
    for (double lon : {-180.0, -135.0, 0.0, 17.0, 90.0}) {
      SCOPED_TRACE(::testing::Message() << "pole " << pole << " lon " << lon);
      const FieldElements at = eval_ok(pole, lon, 0.0, 2026.0);
      const double nearby_lat = pole > 0 ? pole - 1e-9 : pole + 1e-9;  // ~0.1 mm away
      const FieldElements near = eval_ok(nearby_lat, lon, 0.0, 2026.0);
      EXPECT_TRUE(std::isfinite(at.north_nt) && std::isfinite(at.east_nt) &&
                  std::isfinite(at.down_nt));
      EXPECT_NEAR(at.north_nt, near.north_nt, 1e-3);
      EXPECT_NEAR(at.east_nt, near.east_nt, 1e-3);
      EXPECT_NEAR(at.down_nt, near.down_nt, 1e-3);
    }
  }
}

TEST(WmmGeometry, PoleFieldIsOneVectorSeenFromEachMeridian) {
  // At a pole every meridian sees the same horizontal vector; only the frame
  // turns with the longitude. Looking along meridian lon, "north" points to the
  // north pole and away from the south pole, so D - lon is constant at the
  // north pole and D + lon at the south pole.
  auto wrap = [](double deg) { return std::remainder(deg, 360.0); };
  const FieldElements n0 = eval_ok(90.0, 0.0, 0.0, 2026.0);
  const FieldElements s0 = eval_ok(-90.0, 0.0, 0.0, 2026.0);
  for (double lon : {-170.0, -60.0, 33.0, 120.0, 179.0}) {
    const FieldElements n = eval_ok(90.0, lon, 0.0, 2026.0);
    const FieldElements s = eval_ok(-90.0, lon, 0.0, 2026.0);
    EXPECT_NEAR(n.horizontal_nt, n0.horizontal_nt, 1e-6);
    EXPECT_NEAR(n.down_nt, n0.down_nt, 1e-6);
    EXPECT_NEAR(wrap(n.declination_deg - lon - n0.declination_deg), 0.0, 1e-9);
    EXPECT_NEAR(s.horizontal_nt, s0.horizontal_nt, 1e-6);
    EXPECT_NEAR(s.down_nt, s0.down_nt, 1e-6);
    EXPECT_NEAR(wrap(s.declination_deg + lon - s0.declination_deg), 0.0, 1e-9);
  }
}

TEST(WmmGeometry, LongitudeWraps) {
  const FieldElements a = eval_ok(-80.0, 240.0, 0.0, 2025.0);
  const FieldElements b = eval_ok(-80.0, -120.0, 0.0, 2025.0);
  const FieldElements c = eval_ok(-80.0, 240.0 + 3600.0, 0.0, 2025.0);
  EXPECT_NEAR(a.north_nt, b.north_nt, 1e-8);
  EXPECT_NEAR(a.east_nt, b.east_nt, 1e-8);
  EXPECT_NEAR(a.down_nt, b.down_nt, 1e-8);
  EXPECT_NEAR(a.north_nt, c.north_nt, 1e-8);
  const FieldElements e = eval_ok(10.0, 180.0, 0.0, 2025.0);
  const FieldElements w = eval_ok(10.0, -180.0, 0.0, 2025.0);
  EXPECT_NEAR(e.east_nt, w.east_nt, 1e-8);
}

TEST(WmmGeometry, SecularVariationIsLinearInTime) {
  const GeodeticPoint p{-33.87, 151.21, 0.0};
  Result<FieldElements> t0 = wmm().evaluate(p, 2025.0);
  Result<FieldElements> t1 = wmm().evaluate(p, 2027.5);
  Result<FieldElements> t2 = wmm().evaluate(p, 2030.0);
  ASSERT_TRUE(t0.ok() && t1.ok() && t2.ok());
  // The components are linear in the coefficients, hence in time.
  EXPECT_NEAR(t1->north_nt, 0.5 * (t0->north_nt + t2->north_nt), 1e-8);
  EXPECT_NEAR(t1->east_nt, 0.5 * (t0->east_nt + t2->east_nt), 1e-8);
  EXPECT_NEAR(t1->down_nt, 0.5 * (t0->down_nt + t2->down_nt), 1e-8);
}

// --- Input validation ---------------------------------------------------------

TEST(WmmValidation, DateOutsideValidityIsAnErrorUnlessExtrapolating) {
  const GeodeticPoint p{51.5, -0.13, 0.0};
  for (double year : {2024.999, 2030.001, 1990.0, 2100.0}) {
    Result<FieldElements> r = wmm().evaluate(p, year);
    ASSERT_FALSE(r.ok()) << year;
    EXPECT_NE(r.error().message.find("outside the validity 2025.0..2030.0"), std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find("WMM-2025"), std::string::npos) << r.error().message;
    Result<FieldElements> x = wmm().evaluate(p, year, /*allow_extrapolation=*/true);
    ASSERT_TRUE(x.ok()) << x.error().message;
    EXPECT_EQ(x->decimal_year, year);
  }
  EXPECT_TRUE(wmm().evaluate(p, 2025.0).ok());
  EXPECT_TRUE(wmm().evaluate(p, 2030.0).ok());
  // Extrapolation continues the same straight line.
  Result<FieldElements> a = wmm().evaluate(p, 2029.0);
  Result<FieldElements> b = wmm().evaluate(p, 2030.0);
  Result<FieldElements> c = wmm().evaluate(p, 2031.0, true);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_NEAR(c->down_nt - b->down_nt, b->down_nt - a->down_nt, 1e-8);
}

TEST(WmmValidation, NonFiniteAndOutOfRangeInputsAreErrors) {
  const double nan = std::nan("");
  const double inf = HUGE_VAL;
  struct Case {
    GeodeticPoint p;
    double year;
    const char* expect;
  };
  const Case cases[] = {
      {{nan, 0.0, 0.0}, 2026.0, "latitude nan"},
      {{90.0001, 0.0, 0.0}, 2026.0, "latitude 90.0001 deg is outside -90..90"},
      {{-91.0, 0.0, 0.0}, 2026.0, "latitude -91 deg is outside -90..90"},
      {{inf, 0.0, 0.0}, 2026.0, "latitude inf"},
      {{0.0, nan, 0.0}, 2026.0, "longitude nan deg is not finite"},
      {{0.0, -inf, 0.0}, 2026.0, "longitude -inf deg is not finite"},
      {{0.0, 0.0, nan}, 2026.0, "altitude nan"},
      {{0.0, 0.0, -1.5}, 2026.0, "altitude -1.5 km is outside the model's -1..850 km"},
      {{0.0, 0.0, 850.5}, 2026.0, "altitude 850.5 km is outside"},
      {{0.0, 0.0, 0.0}, nan, "decimal year nan is not finite"},
      {{0.0, 0.0, 0.0}, inf, "decimal year inf is not finite"},
  };
  for (const Case& c : cases) {
    Result<FieldElements> r = wmm().evaluate(c.p, c.year, /*allow_extrapolation=*/true);
    ASSERT_FALSE(r.ok()) << c.expect;
    EXPECT_NE(r.error().message.find(c.expect), std::string::npos)
        << "message: " << r.error().message << "\nexpected to contain: " << c.expect;
  }
  // The edges of the ranges are valid.
  EXPECT_TRUE(wmm().evaluate({-90.0, 0.0, -1.0}, 2026.0).ok());
  EXPECT_TRUE(wmm().evaluate({90.0, 0.0, 850.0}, 2026.0).ok());
}

// --- Coefficient file validation ----------------------------------------------

TEST(WmmCof, SourceFileParses) {
  Result<Model> m = Model::from_cof_text(read_source_cof(), "WMM2025.COF");
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->name(), "WMM-2025");
  EXPECT_DOUBLE_EQ(m->epoch(), 2025.0);
}

TEST(WmmCof, CrLfAndBlankLinesAreAccepted) {
  std::string crlf;
  for (const std::string& l : split_lines(read_source_cof())) crlf += l + "\r\n\r\n";
  Result<Model> m = Model::from_cof_text(crlf, "crlf.COF");
  ASSERT_TRUE(m.ok()) << m.error().message;
  Result<FieldElements> a = m->evaluate({10.0, 20.0, 0.0}, 2026.0);
  Result<FieldElements> b = wmm().evaluate({10.0, 20.0, 0.0}, 2026.0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->total_nt, b->total_nt);
}

TEST(WmmCof, MissingTermNamesTheTerm) {
  std::vector<std::string> lines = split_lines(read_source_cof());
  lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(line_index_of(lines, 5, 3)));
  const std::string msg = parse_error(join_lines(lines));
  EXPECT_NE(msg.find("test.COF:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("coefficient n=5 m=3 is missing"), std::string::npos) << msg;
}

TEST(WmmCof, GarbageNumberNamesTheLine) {
  std::vector<std::string> lines = split_lines(read_source_cof());
  const std::size_t i = line_index_of(lines, 7, 2);
  lines[i] = "  7  2      -8.8      -1.2x      -0.7       -0.1";
  const std::string msg = parse_error(join_lines(lines));
  EXPECT_EQ(msg.rfind("test.COF:" + std::to_string(i + 1) + ": ", 0), 0u) << msg;
  EXPECT_NE(msg.find("h of n=7 m=2 is not a finite number: '-1.2x'"), std::string::npos) << msg;

  lines[i] = "  7  2      -8.8      nan      -0.7       -0.1";
  EXPECT_NE(parse_error(join_lines(lines)).find("not a finite number: 'nan'"),
            std::string::npos);
  lines[i] = "  7  two    -8.8      1.0      -0.7       -0.1";
  EXPECT_NE(parse_error(join_lines(lines)).find("must be integers"), std::string::npos);
}

TEST(WmmCof, TruncatedFileIsAnError) {
  const std::vector<std::string> lines = split_lines(read_source_cof());
  // Cut between lines: terms are missing and the closing 9s are gone.
  std::vector<std::string> head(lines.begin(), lines.begin() + 40);
  std::string msg = parse_error(join_lines(head));
  EXPECT_EQ(msg.rfind("test.COF:40: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("is missing (file truncated?)"), std::string::npos) << msg;

  // Cut in the middle of a line.
  std::string text = join_lines(head) + lines[40].substr(0, 20);
  msg = parse_error(text);
  EXPECT_EQ(msg.rfind("test.COF:41: expected 6 fields", 0), 0u) << msg;

  // All terms present but the closing line missing.
  std::vector<std::string> no_end(lines.begin(), lines.begin() + 91);
  msg = parse_error(join_lines(no_end));
  EXPECT_EQ(msg.rfind("test.COF:91: file ends without the closing line of 9s", 0), 0u) << msg;
}

TEST(WmmCof, HeaderAndStructureErrors) {
  const std::vector<std::string> lines = split_lines(read_source_cof());
  EXPECT_NE(parse_error("").find("test.COF:1: empty file"), std::string::npos);
  EXPECT_NE(parse_error("\n\n  \n").find("empty file"), std::string::npos);

  std::vector<std::string> no_header(lines.begin() + 1, lines.end());
  EXPECT_EQ(parse_error(join_lines(no_header)).rfind("test.COF:1: expected the header", 0), 0u);

  std::vector<std::string> bad_epoch = lines;
  bad_epoch[0] = "    2O25.0            WMM-2025     11/13/2024";
  EXPECT_NE(parse_error(join_lines(bad_epoch)).find("header epoch '2O25.0' is not a number"),
            std::string::npos);

  std::vector<std::string> dup = lines;
  const std::size_t first = line_index_of(dup, 3, 1);
  dup[line_index_of(dup, 3, 2)] = dup[first];
  std::string msg = parse_error(join_lines(dup));
  EXPECT_NE(msg.find("duplicate coefficient n=3 m=1 (first at line " + std::to_string(first + 1) +
                     ")"),
            std::string::npos)
      << msg;

  std::vector<std::string> degree13 = lines;
  degree13[1] = " 13  0     1.0        0.0        0.0        0.0";
  EXPECT_NE(parse_error(join_lines(degree13)).find("test.COF:2: degree n=13 order m=0 is outside"),
            std::string::npos);

  std::vector<std::string> order_gt_degree = lines;
  order_gt_degree[1] = "  1  2     1.0        0.0        0.0        0.0";
  EXPECT_NE(parse_error(join_lines(order_gt_degree)).find("order m=2 is outside"),
            std::string::npos);

  std::vector<std::string> zonal_h = lines;
  zonal_h[1] = "  1  0   -29351.8        5.0       12.0        0.0";
  EXPECT_NE(parse_error(join_lines(zonal_h)).find("test.COF:2: h and dh must be 0 for order m=0"),
            std::string::npos);
}

// --- decimal_year_from_ymd ----------------------------------------------------

TEST(WmmDecimalYear, DayOfYearBased) {
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2025, 1, 1), 2025.0);
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2025, 1, 2), 2025.0 + 1.0 / 365.0);
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2025, 12, 31), 2025.0 + 364.0 / 365.0);
  // 4 July 2026 is day 185 of a common year.
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2026, 7, 4), 2026.0 + 184.0 / 365.0);
  // Leap years have 366 days, and 1 March moves by one.
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2028, 3, 1), 2028.0 + 60.0 / 366.0);
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2028, 12, 31), 2028.0 + 365.0 / 366.0);
  EXPECT_DOUBLE_EQ(decimal_year_from_ymd(2000, 2, 29), 2000.0 + 59.0 / 366.0);
}

TEST(WmmDecimalYear, NonexistentDatesAreNaN) {
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2025, 2, 29)));
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(1900, 2, 29)));  // century, not leap
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2026, 4, 31)));
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2026, 0, 10)));
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2026, 13, 1)));
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2026, 5, 0)));
  EXPECT_TRUE(std::isnan(decimal_year_from_ymd(2026, 5, 32)));
  // ... which evaluate() refuses with a message rather than computing garbage.
  Result<FieldElements> r =
      wmm().evaluate({0.0, 0.0, 0.0}, decimal_year_from_ymd(2026, 2, 30));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("decimal year nan"), std::string::npos);
}

TEST(WmmDecimalYear, FeedsEvaluate) {
  Result<FieldElements> r = wmm().evaluate({0.0, 120.0, 0.0}, decimal_year_from_ymd(2027, 7, 2));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_NEAR(r->decimal_year, 2027.5, 0.002);
  // Near the report's 2027.5 equator point.
  EXPECT_NEAR(r->declination_deg, -0.24, 0.01);
}

}  // namespace
}  // namespace earmag::wmm
