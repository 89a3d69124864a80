// The parameters of the phone window that unlock_events and glance_events
// share, declared once (earmag/params.hpp): a detector's schema takes them
// with .group("", EARMAG_FIELD(limits), domain::phone_limit_params()) and
// .group("", EARMAG_FIELD(history), domain::phone_history_params()).
// Defaults are the detector's own (its options struct).
#pragma once

#include "earmag/domain/phone_window.h"
#include "earmag/params.hpp"

namespace earmag::domain {

inline sdk::ParamSchema<Limits> phone_limit_params() {
  return sdk::ParamSchema<Limits>()
      .number("max_field_ut", EARMAG_FIELD(max_field_ut), 10.0, 100000.0, "uT",
              "Phone states with a field component beyond this are rejected as not a reading.")
      .number("max_gravity_mps2", EARMAG_FIELD(max_gravity_mps2), 10.0, 10000.0, "m/s^2",
              "Phone states with a gravity vector longer than this are rejected.")
      .number("max_clock_skew_s", EARMAG_FIELD(max_clock_skew_s), 1.0, 1e9, "s",
              "States and events whose time is further than this from the host clock are rejected.");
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
