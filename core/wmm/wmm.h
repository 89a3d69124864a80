// earmag::wmm — the World Magnetic Model (WMM2025) as a small library.
//
// Why this exists: an earbud magnetometer measures the Earth's field plus the
// hard- and soft-iron distortion of the earbud itself. Calibration needs to know
// what the undistorted field should be where the user is: its strength (total
// intensity F) constrains the radius of the calibrated sphere, and its
// inclination constrains the angle between gravity and the field. This library
// gives that reference from the NOAA/NCEI & BGS World Magnetic Model, with no
// network access and no data files to deploy: the WMM2025 coefficients are
// compiled in.
//
// Usage:
//   const earmag::wmm::Model& wmm = earmag::wmm::Model::wmm2025();
//   double year = earmag::wmm::decimal_year_from_ymd(2026, 7, 4);
//   earmag::Result<earmag::wmm::FieldElements> f =
//       wmm.evaluate({/*latitude_deg=*/47.37, /*longitude_deg=*/8.54, /*altitude_km=*/0.4}, year);
//   if (!f) { std::cerr << f.error().message << "\n"; return; }
//   use(f->total_nt, f->inclination_deg);
//
// Conventions (the WMM technical report's):
//   * Position is WGS-84 geodetic: latitude and longitude in degrees (north and
//     east positive), altitude in kilometres above the ellipsoid (not above mean
//     sea level; the geoid separation is at most ~0.1 km, far below what
//     matters for a field that changes ~0.02 nT per metre of altitude).
//   * Time is a decimal year (2026.5 is about 2 July 2026), see
//     decimal_year_from_ymd().
//   * The field is in the local geodetic frame: north, east, down in nanotesla.
//     Declination is the angle from true north to the horizontal field, positive
//     east; inclination is the angle below the horizontal, positive down.
//
// Errors: evaluate() returns an Error (never throws) for a non-finite input, a
// latitude outside -90..90, an altitude outside -1..850 km (the report's range
// of validity) or a date outside the model's five-year validity window unless
// extrapolation is explicitly allowed. from_cof_text() returns an Error naming
// "source:line" for any malformed coefficient file.
//
// Thread safety: a Model is immutable after construction; evaluate() is const,
// allocates nothing and may be called concurrently. wmm2025() parses the
// embedded file once, on first use, thread-safely.
#pragma once

#include <array>
#include <string>

#include "util/result.h"

namespace earmag::wmm {

// A position on or above the WGS-84 ellipsoid.
struct GeodeticPoint {
  double latitude_deg;   // geodetic latitude, degrees, -90 (south pole) .. +90 (north pole)
  double longitude_deg;  // longitude, degrees, east positive; any finite value (wrapped)
  double altitude_km;    // height above the WGS-84 ellipsoid, kilometres, -1 .. 850
};

// The main field at one place and time, as the WMM report defines its elements.
struct FieldElements {
  double north_nt;         // X: northward component, nT
  double east_nt;          // Y: eastward component, nT
  double down_nt;          // Z: downward component, nT
  double horizontal_nt;    // H = sqrt(X^2 + Y^2), nT
  double total_nt;         // F = sqrt(H^2 + Z^2), nT
  double declination_deg;  // D = atan2(Y, X), degrees, east positive, -180 .. 180
  double inclination_deg;  // I = atan2(Z, H), degrees, down positive, -90 .. 90
  double decimal_year;     // the time the field was evaluated at, decimal year
};

// Maximum spherical-harmonic degree and order of the WMM.
inline constexpr int kMaxDegree = 12;

class Model {
 public:
  // Parses a coefficient file in NOAA's WMM.COF layout: a header line
  // "epoch model-name release-date", then one line "n m g h dg dh" for every
  // degree n = 1..12 and order m = 0..n (g, h in nT; dg, dh in nT/year), then a
  // line of 9s. Every (n, m) must appear exactly once, h and dh must be 0 for
  // m = 0, and every number must parse completely. On failure the Error names
  // "source_name:line: what is wrong". Blank lines and CR-LF line ends are
  // accepted; anything after the line of 9s is ignored.
  static Result<Model> from_cof_text(const std::string& text, const std::string& source_name);

  // WMM2025 from the coefficient file compiled into this library
  // (data/wmm/WMM2025.COF), parsed on first use.
  static const Model& wmm2025();

  double epoch() const { return epoch_; }            // decimal year of the coefficients
  double valid_from() const { return epoch_; }       // decimal year, inclusive
  double valid_until() const { return epoch_ + 5.0; } // decimal year, inclusive
  const std::string& name() const { return name_; }  // e.g. "WMM-2025"
  const std::string& release_date() const { return release_date_; }  // as in the header, e.g. "11/13/2024"

  // The field at `p` at `decimal_year`. Outside [valid_from(), valid_until()]
  // this is an Error unless `allow_extrapolation` is true, in which case the
  // linear secular variation is extended (accuracy degrades quickly: use it for
  // tests and diagnostics, not for calibration).
  //
  // At the geographic poles the field is evaluated exactly (no offset): north
  // and east are taken along the meridian of p.longitude_deg, i.e. the result
  // is the limit reached when approaching the pole along that meridian, so the
  // declination there depends on the longitude given.
  Result<FieldElements> evaluate(const GeodeticPoint& p, double decimal_year,
                                 bool allow_extrapolation = false) const;

 private:
  using Table = std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1>;  // [n][m]

  Model() = default;

  std::string name_;
  std::string release_date_;
  double epoch_ = 0.0;
  Table g_{};   // Gauss coefficients at the epoch, nT
  Table h_{};
  Table dg_{};  // their secular variation, nT/year
  Table dh_{};
};

// Decimal year of 00:00 UTC on a Gregorian calendar date (month 1..12, day
// 1..31), computed as the WMM software does: year + (day_of_year - 1) /
// days_in_year, with 366 days in leap years. 1 January 2026 is 2026.0,
// 2 July 2026 is 2026 + 182/365. Returns NaN for a date that does not exist
// (e.g. 2025-02-29, month 13), which evaluate() then rejects.
double decimal_year_from_ymd(int year, int month, int day);

}  // namespace earmag::wmm
