// World Magnetic Model synthesis, following "The US/UK World Magnetic Model for
// 2025-2030: Technical Report" (NOAA NCEI & BGS), section 1.2 (equations cited
// by their meaning rather than number, since numbering shifts between report
// editions).
#include "wmm/wmm.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace earmag::wmm {

namespace detail {
// Defined in the source generated at configure time from data/wmm/WMM2025.COF.
std::string_view embedded_wmm2025_cof();
}  // namespace detail

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kRadToDeg = 180.0 / kPi;

// WGS-84 ellipsoid and the geomagnetic reference radius, km (report §1.2).
constexpr double kWgs84SemiMajorKm = 6378.137;
constexpr double kWgs84Flattening = 1.0 / 298.257223563;
constexpr double kWgs84E2 = kWgs84Flattening * (2.0 - kWgs84Flattening);
constexpr double kReferenceRadiusKm = 6371.2;

// The report specifies the model from 1 km below to 850 km above the
// ellipsoid and makes no accuracy claim outside; refusing is better than
// returning a number nobody has validated.
constexpr double kMinAltitudeKm = -1.0;
constexpr double kMaxAltitudeKm = 850.0;

constexpr int N = kMaxDegree;

// "<model>: <what><value><suffix>", the value printed so a person recognises
// what they passed (nan, inf, 90.0001) rather than a rounded neighbour.
std::string format_error(const char* what, const std::string& model, double value,
                         const char* suffix) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", value);
  return model + ": " + what + buf + suffix;
}

// ---------------------------------------------------------------------------
// Coefficient file parsing

std::string_view trim(std::string_view s) {
  const auto is_space = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
  };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) fields.push_back(line.substr(start, i - start));
  }
  return fields;
}

// std::from_chars, unlike strtod, ignores the C locale, so a process that set
// a comma-decimal locale still reads "2025.0" correctly.
bool parse_double(std::string_view s, double& out) {
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end && std::isfinite(out);
}

bool parse_int(std::string_view s, int& out) {
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

bool is_end_marker(std::string_view line) {
  // NOAA closes the table with lines of 9s (48 of them in WMM2025.COF).
  if (line.size() < 6) return false;
  for (char c : line) {
    if (c != '9') return false;
  }
  return true;
}

std::string at_line(const std::string& source, std::size_t line) {
  return source + ":" + std::to_string(line) + ": ";
}

std::string quoted(std::string_view s) {
  constexpr std::size_t kMax = 40;  // keep the message to one readable line
  std::string out = "'";
  out += s.substr(0, kMax);
  if (s.size() > kMax) out += "...";
  out += "'";
  return out;
}

// The text's lines one at a time, trimmed, numbered from 1.
class LineCursor {
 public:
  explicit LineCursor(const std::string& text) : text_(text) {}
  bool next(std::string_view& line) {
    if (pos_ > text_.size()) return false;
    std::size_t nl = text_.find('\n', pos_);
    if (nl == std::string::npos) nl = text_.size();
    line = trim(std::string_view(text_).substr(pos_, nl - pos_));
    pos_ = nl + 1;
    ++line_no_;
    return true;
  }
  std::size_t line_no() const { return line_no_; }

 private:
  const std::string& text_;
  std::size_t pos_ = 0;
  std::size_t line_no_ = 0;
};

struct CofHeader {
  double epoch = 0.0;
  std::string name, release_date;
};

// "epoch model-name release-date"; `where` is "source:line: ".
Result<CofHeader> parse_header(const std::vector<std::string_view>& f, std::string_view line,
                               const std::string& where) {
  if (f.size() != 3) {
    return make_error(where + "expected the header 'epoch model-name release-date', got " +
                      quoted(line));
  }
  CofHeader h;
  if (!parse_double(f[0], h.epoch)) {
    return make_error(where + "header epoch " + quoted(f[0]) + " is not a number");
  }
  h.name = std::string(f[1]);
  h.release_date = std::string(f[2]);
  return h;
}

struct CoefficientLine {
  int n = 0;
  int m = 0;
  double values[4] = {};  // g, h, dg, dh
};

// "n m g h dg dh", checked on its own (not against the lines before it).
Result<CoefficientLine> parse_coefficient(const std::vector<std::string_view>& f,
                                          std::string_view line, const std::string& where) {
  if (f.size() != 6) {
    return make_error(where + "expected 6 fields 'n m g h dg dh', got " +
                      std::to_string(f.size()) + " in " + quoted(line));
  }
  CoefficientLine c;
  if (!parse_int(f[0], c.n) || !parse_int(f[1], c.m)) {
    return make_error(where + "degree and order must be integers, got " + quoted(f[0]) +
                      " " + quoted(f[1]));
  }
  if (c.n < 1 || c.n > N || c.m < 0 || c.m > c.n) {
    return make_error(where + "degree n=" + std::to_string(c.n) + " order m=" +
                      std::to_string(c.m) + " is outside 1 <= n <= 12, 0 <= m <= n");
  }
  static const char* const kNames[4] = {"g", "h", "dg", "dh"};
  for (int i = 0; i < 4; ++i) {
    if (!parse_double(f[2 + i], c.values[i])) {
      return make_error(where + kNames[i] + " of n=" + std::to_string(c.n) + " m=" +
                        std::to_string(c.m) + " is not a finite number: " + quoted(f[2 + i]));
    }
  }
  if (c.m == 0 && (c.values[1] != 0.0 || c.values[3] != 0.0)) {
    return make_error(where + "h and dh must be 0 for order m=0 (n=" + std::to_string(c.n) +
                      ")");
  }
  return c;
}

// Line (1-based) at which each (n, m) was read; 0 = not yet seen.
using SeenAt = std::size_t[N + 1][N + 1];

// Every (n, m) read, and the closing line of 9s; `end_where` names the last line read.
Status check_complete(const SeenAt& seen_at, const std::string& end_where, bool have_end) {
  for (int n = 1; n <= N; ++n) {
    for (int m = 0; m <= n; ++m) {
      if (seen_at[n][m] == 0) {
        return make_error(end_where + "coefficient n=" + std::to_string(n) + " m=" +
                          std::to_string(m) + " is missing" +
                          (have_end ? "" : " (file truncated?)"));
      }
    }
  }
  if (!have_end) {
    return make_error(end_where + "file ends without the closing line of 9s (truncated?)");
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Schmidt semi-normalised associated Legendre functions

// Recursion constants, independent of position, computed once.
struct LegendreConstants {
  // P_n^m = ((2n-1) x P_{n-1}^m - a[n][m] P_{n-2}^m) * inv_b[n][m], for n > m
  double a[N + 1][N + 1] = {};
  double inv_b[N + 1][N + 1] = {};
  // P_n^n = diag[n] * cos(phi') * P_{n-1}^{n-1}, for n >= 2
  double diag[N + 1] = {};

  LegendreConstants() {
    for (int m = 0; m <= N; ++m) {
      for (int n = m + 1; n <= N; ++n) {
        a[n][m] = std::sqrt(static_cast<double>((n - 1) * (n - 1) - m * m));
        inv_b[n][m] = 1.0 / std::sqrt(static_cast<double>(n * n - m * m));
      }
    }
    for (int n = 2; n <= N; ++n) {
      diag[n] = std::sqrt((2.0 * n - 1.0) / (2.0 * n));
    }
  }
};

const LegendreConstants& legendre_constants() {
  static const LegendreConstants constants;
  return constants;
}

// P_n^m(sin phi'), its derivative with respect to phi', and
// Q_n^m = P_n^m / cos(phi') for m >= 1.
//
// The report computes dP/dphi' with a formula containing tan(phi') and
// sec(phi') and then divides the east component by cos(phi'); both are
// singular at the poles, where the report switches to a special summation for
// the east component. Instead, the derivative here comes from differentiating
// the recursion itself, and Q is carried by the same recursion started one
// power of cos(phi') lower (Q_1^1 = 1 instead of P_1^1 = cos phi'). That is
// the same mathematics, exact at the poles (Q_n^1(+-1) is the limit the
// report's special case computes), so no latitude is nudged and no branch is
// needed.
struct Legendre {
  double p[N + 1][N + 1] = {};
  double dp[N + 1][N + 1] = {};
  double q[N + 1][N + 1] = {};

  Legendre(double x, double s) {  // x = sin(phi'), s = cos(phi') >= 0
    const LegendreConstants& k = legendre_constants();
    p[0][0] = 1.0;
    dp[0][0] = 0.0;
    p[1][1] = s;
    dp[1][1] = -x;
    q[1][1] = 1.0;
    for (int n = 2; n <= N; ++n) {
      p[n][n] = k.diag[n] * s * p[n - 1][n - 1];
      dp[n][n] = k.diag[n] * (s * dp[n - 1][n - 1] - x * p[n - 1][n - 1]);
      q[n][n] = k.diag[n] * s * q[n - 1][n - 1];
    }
    for (int m = 0; m <= N; ++m) {
      for (int n = m + 1; n <= N; ++n) {
        const double c = 2.0 * n - 1.0;
        // For n == m + 1 the a[n][m] term is zero, so the n-2 entry (which
        // would be below the diagonal) is never needed; guard the index.
        const double p2 = n >= m + 2 ? p[n - 2][m] : 0.0;
        const double dp2 = n >= m + 2 ? dp[n - 2][m] : 0.0;
        p[n][m] = (c * x * p[n - 1][m] - k.a[n][m] * p2) * k.inv_b[n][m];
        dp[n][m] = (c * (s * p[n - 1][m] + x * dp[n - 1][m]) - k.a[n][m] * dp2) * k.inv_b[n][m];
        if (m >= 1) {
          const double q2 = n >= m + 2 ? q[n - 2][m] : 0.0;
          q[n][m] = (c * x * q[n - 1][m] - k.a[n][m] * q2) * k.inv_b[n][m];
        }
      }
    }
  }
};

}  // namespace

// ---------------------------------------------------------------------------

Result<Model> Model::from_cof_text(const std::string& text, const std::string& source_name) {
  Model model;
  SeenAt seen_at = {};
  bool have_header = false;
  bool have_end = false;
  std::size_t last_line_no = 0;
  LineCursor lines(text);
  std::string_view line;
  while (!have_end && lines.next(line)) {
    if (line.empty()) continue;
    last_line_no = lines.line_no();
    const std::string where = at_line(source_name, last_line_no);
    const std::vector<std::string_view> f = split_fields(line);
    if (!have_header) {
      Result<CofHeader> h = parse_header(f, line, where);
      if (!h) return h.error();
      model.epoch_ = h->epoch;
      model.name_ = std::move(h->name);
      model.release_date_ = std::move(h->release_date);
      have_header = true;
      continue;
    }
    if (is_end_marker(line)) {
      have_end = true;
      continue;
    }
    Result<CoefficientLine> c = parse_coefficient(f, line, where);
    if (!c) return c.error();
    const int n = c->n, m = c->m;
    if (seen_at[n][m] != 0) {
      return make_error(where + "duplicate coefficient n=" + std::to_string(n) + " m=" +
                        std::to_string(m) + " (first at line " +
                        std::to_string(seen_at[n][m]) + ")");
    }
    seen_at[n][m] = last_line_no;
    model.g_[n][m] = c->values[0];
    model.h_[n][m] = c->values[1];
    model.dg_[n][m] = c->values[2];
    model.dh_[n][m] = c->values[3];
  }

  if (!have_header) {
    return make_error(at_line(source_name, lines.line_no() == 0 ? 1 : lines.line_no()) +
                      "empty file, expected the header 'epoch model-name release-date'");
  }
  if (Status s = check_complete(seen_at, at_line(source_name, last_line_no), have_end); !s) {
    return s.error();
  }
  return model;
}

const Model& Model::wmm2025() {
  static const Model model = [] {
    const std::string_view text = detail::embedded_wmm2025_cof();
    Result<Model> parsed = from_cof_text(std::string(text), "WMM2025.COF (embedded)");
    if (!parsed) {
      // The file is checked in and compiled in; failing here means the build
      // embedded something broken, which no caller can recover from.
      std::fprintf(stderr, "earmag: embedded WMM coefficients are invalid: %s\n",
                   parsed.error().message.c_str());
      std::abort();
    }
    return std::move(parsed).value();
  }();
  return model;
}

Result<FieldElements> Model::evaluate(const GeodeticPoint& p, double decimal_year,
                                      bool allow_extrapolation) const {
  if (!std::isfinite(p.latitude_deg) || std::fabs(p.latitude_deg) > 90.0) {
    return make_error(format_error("latitude ", name_, p.latitude_deg,
                                   " deg is outside -90..90"));
  }
  if (!std::isfinite(p.longitude_deg)) {
    return make_error(format_error("longitude ", name_, p.longitude_deg, " deg is not finite"));
  }
  if (!std::isfinite(p.altitude_km) || p.altitude_km < kMinAltitudeKm ||
      p.altitude_km > kMaxAltitudeKm) {
    return make_error(format_error("altitude ", name_, p.altitude_km,
                                   " km is outside the model's -1..850 km"));
  }
  if (!std::isfinite(decimal_year)) {
    return make_error(format_error("decimal year ", name_, decimal_year, " is not finite"));
  }
  if (!allow_extrapolation && (decimal_year < valid_from() || decimal_year > valid_until())) {
    char range[64];
    std::snprintf(range, sizeof range, " is outside the validity %.1f..%.1f", valid_from(),
                  valid_until());
    return make_error(format_error("decimal year ", name_, decimal_year, range));
  }

  // Geodetic -> geocentric spherical (report §1.2): radius of curvature in the
  // prime vertical, then the point's distance from the Earth's axis (p_xy) and
  // from the equatorial plane (z).
  double sin_lat = 0.0;
  double cos_lat = 0.0;
  if (std::fabs(p.latitude_deg) == 90.0) {
    // cos(pi/2) in floating point is 6e-17, not 0; use the exact values so the
    // pole is the pole.
    sin_lat = p.latitude_deg > 0.0 ? 1.0 : -1.0;
    cos_lat = 0.0;
  } else {
    const double lat = p.latitude_deg * kDegToRad;
    sin_lat = std::sin(lat);
    cos_lat = std::cos(lat);
  }
  const double rc = kWgs84SemiMajorKm / std::sqrt(1.0 - kWgs84E2 * sin_lat * sin_lat);
  const double p_xy = (rc + p.altitude_km) * cos_lat;
  const double z = (rc * (1.0 - kWgs84E2) + p.altitude_km) * sin_lat;
  const double r = std::hypot(p_xy, z);
  // sin and cos of the geocentric latitude phi' taken as ratios, which is
  // exact where asin() followed by cos() would round.
  const double sin_gc = z / r;
  const double cos_gc = p_xy / r;

  // Remainder first so that huge longitudes keep their precision in m*lambda.
  const double lon = std::remainder(p.longitude_deg, 360.0) * kDegToRad;
  double cos_ml[N + 1];
  double sin_ml[N + 1];
  for (int m = 0; m <= N; ++m) {
    cos_ml[m] = std::cos(m * lon);
    sin_ml[m] = std::sin(m * lon);
  }

  // Time-adjusted Gauss coefficients: linear secular variation from the epoch.
  const double dt = decimal_year - epoch_;

  const Legendre leg(sin_gc, cos_gc);

  // Field in geocentric spherical components (report: X', Y', Z').
  double x_gc = 0.0;
  double y_gc = 0.0;
  double z_gc = 0.0;
  const double ratio = kReferenceRadiusKm / r;
  double ratio_pow = ratio * ratio;  // (a/r)^(n+2), starting one power short for n = 1
  for (int n = 1; n <= N; ++n) {
    ratio_pow *= ratio;
    double sum_x = 0.0;
    double sum_y = 0.0;
    double sum_z = 0.0;
    for (int m = 0; m <= n; ++m) {
      const double g = g_[n][m] + dt * dg_[n][m];
      const double h = h_[n][m] + dt * dh_[n][m];
      const double cos_term = g * cos_ml[m] + h * sin_ml[m];
      sum_x += cos_term * leg.dp[n][m];
      sum_z += cos_term * leg.p[n][m];
      if (m >= 1) {
        sum_y += m * (g * sin_ml[m] - h * cos_ml[m]) * leg.q[n][m];
      }
    }
    x_gc -= ratio_pow * sum_x;
    y_gc += ratio_pow * sum_y;
    z_gc -= (n + 1) * ratio_pow * sum_z;
  }

  // Rotate from the geocentric to the geodetic frame by (phi' - phi) about the
  // east axis; sin and cos of the difference are built from the ratios above.
  const double sin_d = sin_gc * cos_lat - cos_gc * sin_lat;
  const double cos_d = cos_gc * cos_lat + sin_gc * sin_lat;

  FieldElements e{};
  e.north_nt = x_gc * cos_d - z_gc * sin_d;
  e.east_nt = y_gc;
  e.down_nt = x_gc * sin_d + z_gc * cos_d;
  e.horizontal_nt = std::hypot(e.north_nt, e.east_nt);
  e.total_nt = std::hypot(e.horizontal_nt, e.down_nt);
  e.declination_deg = std::atan2(e.east_nt, e.north_nt) * kRadToDeg;
  e.inclination_deg = std::atan2(e.down_nt, e.horizontal_nt) * kRadToDeg;
  e.decimal_year = decimal_year;
  return e;
}

double decimal_year_from_ymd(int year, int month, int day) {
  const bool leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
  static const int kDaysInMonth[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (month < 1 || month > 12) return std::nan("");
  const int month_days = kDaysInMonth[month - 1] + (month == 2 && leap ? 1 : 0);
  if (day < 1 || day > month_days) return std::nan("");
  int day_of_year = day;
  for (int i = 0; i + 1 < month; ++i) {
    day_of_year += kDaysInMonth[i] + (i == 1 && leap ? 1 : 0);
  }
  return year + (day_of_year - 1) / (leap ? 366.0 : 365.0);
}

}  // namespace earmag::wmm
