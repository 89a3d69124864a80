// Numbers as people read them in configs, docs and parameter tables: the
// shortest text that reads back as the same value, whole numbers without an
// exponent ("1000", not "1e+03"; "0.0125", not "0.012500000000000001").
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace earmag::sdk {

// T: float or double; the text reads back as the same T.
template <typename T>
std::string shortest_text(T v) {
  char buf[40];
  const double d = static_cast<double>(v);
  if (d == std::floor(d) && std::fabs(d) < 1e15) {
    std::snprintf(buf, sizeof buf, "%.0f", d);
    return buf;
  }
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, d);
    if (static_cast<T>(std::strtod(buf, nullptr)) == v) break;
  }
  return buf;
}

}  // namespace earmag::sdk
