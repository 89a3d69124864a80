// The site's settings, declared once (earmag/params.hpp): host-wide, set in
// the host config's site: block and read by a plugin through its context:
// .host_group(domain::kSiteBlock, EARMAG_FIELD(site), wmm::site_params())
// (earmag/domain/host_settings.h; docs/configuration.md).
#pragma once

#include "earmag/params.hpp"
#include "wmm/site.h"

namespace earmag::wmm {

inline sdk::ParamSchema<Site> site_params() {
  return sdk::ParamSchema<Site>()
      .number("latitude_deg", EARMAG_FIELD(location.latitude_deg), -90, 90, "deg",
              "Site latitude (WGS-84, north positive) for the World Magnetic Model field "
              "(default: Cambridge UK, the simulator's; set it for the gateway's site).")
      .number("longitude_deg", EARMAG_FIELD(location.longitude_deg), -180, 180, "deg",
              "Site longitude (east positive).")
      .number("altitude_km", EARMAG_FIELD(location.altitude_km), -1, 850, "km",
              "Site height above the WGS-84 ellipsoid.")
      .number("decimal_year", EARMAG_FIELD(decimal_year), 0, 2100, "year",
              "Date for the WMM (e.g. 2026.5); 0 uses each sample's own time. A fixed date must lie "
              "within the model's validity (WMM2025: 2025.0-2030.0).")
      // A date outside the model would refuse every reference: say so at configure.
      .rule("decimal_year: a fixed date must lie within WMM2025's validity (2025.0-2030.0)",
            [](const Site& s) {
              return s.decimal_year == 0 || Model::wmm2025().evaluate(s.location, s.decimal_year).ok();
            });
}

}  // namespace earmag::wmm
