#include "earmag/domain/expected_field.h"

#include <cmath>
#include <ctime>

namespace earmag::domain {

double decimal_year_from_unix_ns(int64_t t_ns) {
  // Floor division, so times before 1970 land on the right day too.
  int64_t secs = t_ns / 1000000000;
  if (t_ns % 1000000000 < 0) --secs;
  const std::time_t t = static_cast<std::time_t>(secs);
  std::tm tm{};
  if (gmtime_r(&t, &tm) == nullptr) return std::nan("");
  const int year = tm.tm_year + 1900;
  const double day_start = wmm::decimal_year_from_ymd(year, tm.tm_mon + 1, tm.tm_mday);
  const bool leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
  const double seconds_into_day = tm.tm_hour * 3600.0 + tm.tm_min * 60.0 + tm.tm_sec;
  return day_start + seconds_into_day / 86400.0 / (leap ? 366.0 : 365.0);
}

Result<ExpectedField> wmm_field(const FieldSource& source, int64_t t_ns) {
  const double year = source.decimal_year > 0 ? source.decimal_year : decimal_year_from_unix_ns(t_ns);
  auto f = wmm::Model::wmm2025().evaluate(source.location, year);
  if (!f) return f.error();
  ExpectedField e;
  e.horizontal_ut = f->horizontal_nt * 1e-3;
  e.down_ut = f->down_nt * 1e-3;
  e.total_ut = f->total_nt * 1e-3;
  return e;
}

}  // namespace earmag::domain
