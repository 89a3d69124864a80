// Where and when the users are: the site whose World Magnetic Model field the
// stages expect. One definition for the host config's `site:` block and every
// plugin that declares the site (reference_checks, offset_fit, fixed_heading_fit).
#pragma once

#include "wmm/wmm.h"

namespace earmag::wmm {

struct Site {
  GeodeticPoint location{52.2, 0.12, 0.0};  // Cambridge UK, the simulator's default
  double decimal_year = 0;                  // 0: the year of each sample's time
};

}  // namespace earmag::wmm
