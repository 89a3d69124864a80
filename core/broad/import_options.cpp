#include "broad/import_options.h"

#include "broad/protocol.h"
#include "earmag/domain/ids.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <string_view>

namespace earmag::broad {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's
// days_from_civil): no time zone database, no timegm.
int64_t days_from_civil(int64_t y, int64_t m, int64_t d) {
  y -= m <= 2 ? 1 : 0;
  const int64_t era = (y >= 0 ? y : y - 399) / 400;
  const int64_t yoe = y - era * 400;
  const int64_t doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const int64_t doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + doe - 719468;
}

void civil_from_days(int64_t z, int64_t* y, int64_t* m, int64_t* d) {
  z += 719468;
  const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const int64_t doe = z - era * 146097;
  const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const int64_t mp = (5 * doy + 2) / 153;
  *d = doy - (153 * mp + 2) / 5 + 1;
  *m = mp + (mp < 10 ? 3 : -9);
  *y = yoe + era * 400 + (*m <= 2 ? 1 : 0);
}

bool leap(int64_t y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }

// Exactly `n` decimal digits at `s[pos]`.
bool digits(std::string_view s, size_t pos, size_t n, int64_t* out) {
  if (pos + n > s.size()) return false;
  int64_t v = 0;
  for (size_t i = pos; i < pos + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    v = v * 10 + (s[i] - '0');
  }
  *out = v;
  return true;
}

}  // namespace

Eigen::Vector3d soft_scale() { return Eigen::Vector3d(1.04, 0.97, 1.00); }

Status validate(const ImportOptions& o) {
  if (!o.offset_ut.allFinite()) return make_error("--offset must be three finite numbers (µT)");
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(o.scale[k]) || o.scale[k] <= 0.0)
      return make_error("--scale must be three positive numbers, got " + num(o.scale[0]) + "," + num(o.scale[1]) +
                        "," + num(o.scale[2]));
  if (!std::isfinite(o.every_s) || o.every_s <= 0.0)
    return make_error("--every must be a positive number of seconds, got " + num(o.every_s));
  if (o.every_s < protocol::kWindowS)
    return make_error("--every " + num(o.every_s) + " is shorter than the " + num(protocol::kWindowS) +
                      " s unlock window: consecutive unlock windows cannot overlap");
  if (!std::isfinite(o.first_s) || o.first_s < 0.0)
    return make_error("--first must be a number of seconds >= 0, got " + num(o.first_s));
  if (!std::isfinite(o.phone_noise_deg) || o.phone_noise_deg < 0.0 || o.phone_noise_deg > 180.0)
    return make_error("--phone-noise must be a 1-sigma in degrees within 0..180, got " + num(o.phone_noise_deg));
  if (!std::isfinite(o.bad_phone) || o.bad_phone < 0.0 || o.bad_phone > 1.0)
    return make_error("--bad-phone must be a share within 0..1, got " + num(o.bad_phone));
  if (!domain::is_valid_user_id(o.user))
    return make_error("--user '" + o.user + "' is not a user id (1-64 printable characters, no '/' or blanks)");
  if (o.side != "left" && o.side != "right")
    return make_error("--device-side must be left or right, got '" + o.side + "'");
  if (o.device_id().size() > 64)
    return make_error("device id '" + o.device_id() + "' is longer than 64 characters: shorten --user");
  if (o.start_ns < 0) return make_error("--start must not be before 1970");
  return Status::Ok();
}

Result<Eigen::Vector3d> parse_vector3(const std::string& text, const std::string& option) {
  Eigen::Vector3d v;
  std::string_view rest(text);
  for (int k = 0; k < 3; ++k) {
    const size_t comma = rest.find(',');
    const std::string_view field = rest.substr(0, comma);
    const char* end = field.data() + field.size();
    double x = 0.0;
    const auto r = std::from_chars(field.data(), end, x);
    if (field.empty() || r.ec != std::errc() || r.ptr != end || !std::isfinite(x))
      return make_error(option + " wants X,Y,Z (three finite numbers), got '" + text + "'");
    v[k] = x;
    if (k < 2) {
      if (comma == std::string_view::npos)
        return make_error(option + " wants X,Y,Z (three finite numbers), got '" + text + "'");
      rest.remove_prefix(comma + 1);
    } else if (comma != std::string_view::npos) {
      return make_error(option + " wants X,Y,Z (three finite numbers), got '" + text + "'");
    }
  }
  return v;
}

Result<int64_t> parse_utc_ns(const std::string& text) {
  const std::string_view s(text);
  const Error bad = make_error("--start wants a UTC time YYYY-MM-DDTHH:MM:SS[.fraction]Z, got '" + text + "'");
  int64_t y, mo, d, h, mi, sec;
  if (s.size() < 20 || !digits(s, 0, 4, &y) || s[4] != '-' || !digits(s, 5, 2, &mo) || s[7] != '-' ||
      !digits(s, 8, 2, &d) || s[10] != 'T' || !digits(s, 11, 2, &h) || s[13] != ':' || !digits(s, 14, 2, &mi) ||
      s[16] != ':' || !digits(s, 17, 2, &sec) || s.back() != 'Z')
    return bad;
  int64_t frac_ns = 0;
  if (s.size() > 20) {
    // ".f" to ".fffffffff" between the seconds and the Z.
    const size_t n = s.size() - 21;
    int64_t f = 0;
    if (s[19] != '.' || n < 1 || n > 9 || !digits(s, 20, n, &f)) return bad;
    for (size_t i = n; i < 9; ++i) f *= 10;
    frac_ns = f;
  } else if (s.size() != 20) {
    return bad;
  }
  static const int kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (y < 1970 || y > 2200) return make_error("--start year " + std::to_string(y) + " is outside 1970-2200");
  if (mo < 1 || mo > 12 || d < 1 || d > kDays[mo - 1] + (mo == 2 && leap(y) ? 1 : 0) || h > 23 || mi > 59 ||
      sec > 59)
    return make_error("--start '" + text + "' is not a valid date and time");
  const int64_t secs = days_from_civil(y, mo, d) * 86400 + h * 3600 + mi * 60 + sec;
  return secs * 1'000'000'000LL + frac_ns;
}

std::string format_utc(int64_t unix_ns) {
  const int64_t secs = unix_ns >= 0 ? unix_ns / 1'000'000'000LL : -((-unix_ns + 999'999'999LL) / 1'000'000'000LL);
  const int64_t frac = unix_ns - secs * 1'000'000'000LL;
  int64_t days = secs / 86400, rem = secs % 86400;
  if (rem < 0) {
    rem += 86400;
    --days;
  }
  int64_t y, m, d;
  civil_from_days(days, &y, &m, &d);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04lld-%02lld-%02lldT%02lld:%02lld:%02lld", static_cast<long long>(y),
                static_cast<long long>(m), static_cast<long long>(d), static_cast<long long>(rem / 3600),
                static_cast<long long>(rem / 60 % 60), static_cast<long long>(rem % 60));
  std::string out = buf;
  if (frac != 0) {
    std::snprintf(buf, sizeof buf, ".%09lld", static_cast<long long>(frac));
    out += buf;
  }
  return out + "Z";
}

}  // namespace earmag::broad
