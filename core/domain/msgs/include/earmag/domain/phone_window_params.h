// The parameters of the phone window that unlock_events and glance_events
// share, declared once (earmag/params.hpp): a detector's schema takes them
// with .group("", EARMAG_FIELD(limits), domain::phone_limit_params()) and
// .group("", EARMAG_FIELD(history), domain::phone_history_params()).
// Defaults are the detector's own (its options struct); the field and clock
// limits are the host's limits: block's (earmag/domain/host_settings.h).
#pragma once

#include "earmag/domain/host_settings.h"
#include "earmag/domain/phone_window.h"
#include "earmag/params.hpp"

namespace earmag::domain {

inline sdk::ParamSchema<Limits> phone_limit_params() {
  return sdk::ParamSchema<Limits>()
      .host_group(kLimitsBlock, EARMAG_WHOLE, field_limit_params<Limits>())
      .host_group(kLimitsBlock, EARMAG_WHOLE, clock_limit_params<Limits>())
      .number("max_gravity_mps2", EARMAG_FIELD(max_gravity_mps2), 10.0, 10000.0, "m/s^2",
              "Phone states with a gravity vector longer than this are rejected.");
}

// The bounds of the per-user history (its length, buffer_s, is each detector's: it depends on its window).
inline sdk::ParamSchema<History::Options> phone_history_params() {
  return sdk::ParamSchema<History::Options>()
      .integer("max_buffer_samples", EARMAG_FIELD(max_samples), 16, 1000000, "",
               "Hard bound on the phone states kept per user, whatever the rate.")
      .integer("time_reset_after", EARMAG_FIELD(time_reset_after), 2, 100000, "",
               "After this many phone states in a row going backwards, the phone's clock is taken as reset.");
}

}  // namespace earmag::domain
