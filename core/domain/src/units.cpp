#include "earmag/domain/units.h"

namespace earmag::domain {

double wrap_360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0) w += 360.0;
  // fmod of a tiny negative plus 360 can round to exactly 360; and a float
  // conversion of 359.99999999 would too: keep [0, 360) in both.
  if (w >= 360.0 || static_cast<float>(w) >= 360.0f) w = 0.0;
  return w;
}

double angle_diff_deg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

}  // namespace earmag::domain
