// The host-wide settings: what every plugin of one host shares (where the
// users are, and the input limits every stage applies), set once in the host
// config's site: and limits: blocks and given to each plugin through its
// context (earmag_host_api.host_setting), not through its parameters.
//
// Each setting is declared here once (name, type, range, unit, description),
// as a schema over whichever struct of a plugin's options holds it; a plugin
// binds it with ParamSchema::host_group, and the host validates its config
// against host_setting_params(), made of the same declarations:
//
//   kSchema = sdk::ParamSchema<Options>()
//       .host_group(domain::kSiteBlock, EARMAG_FIELD(site), wmm::site_params())
//       .host_group(domain::kLimitsBlock, EARMAG_FIELD(reference_limits),
//                   domain::field_limit_params<fit::ReferenceLimits>())
//       .host_group(domain::kLimitsBlock, EARMAG_WHOLE, domain::clock_limit_params<Options>())
//       ...;
//
// The host passes every setting, its declared default where the config is
// silent, so a plugin runs with the host's value whatever its own struct's
// default (the stage harness passes only what a test sets).
#pragma once

#include "earmag/params.hpp"
#include "wmm/site.h"
#include "wmm/site_params.h"

namespace earmag::domain {

inline constexpr char kSiteBlock[] = "site";
inline constexpr char kLimitsBlock[] = "limits";

// limits.max_field_ut, into L's max_field_ut (uT, per component).
template <typename L>
sdk::ParamSchema<L> field_limit_params() {
  return sdk::ParamSchema<L>().number(
      "max_field_ut", EARMAG_FIELD(max_field_ut), 10.0, 100000.0, "uT",
      "A magnetometer component (earbud, phone or reference) beyond this is not a reading: rejected.");
}

// limits.max_clock_skew_s, into L's max_clock_skew_s (s).
template <typename L>
sdk::ParamSchema<L> clock_limit_params() {
  return sdk::ParamSchema<L>().number(
      "max_clock_skew_s", EARMAG_FIELD(max_clock_skew_s), 1.0, 1e9, "s",
      "A sample, event or reference whose time is further than this from the host clock is rejected "
      "(implausible).");
}

// Every host-wide setting with its default: what the host validates site: and
// limits: against, and what `earmag plugins --markdown` documents.
struct InputLimits {
  double max_field_ut = 1000.0;
  double max_clock_skew_s = 600.0;
};
struct HostSettings {
  wmm::Site site;
  InputLimits limits;
};

inline const sdk::ParamSchema<HostSettings>& host_setting_params() {
  static const sdk::ParamSchema<HostSettings> schema =
      sdk::ParamSchema<HostSettings>()
          .group(std::string(kSiteBlock) + ".", EARMAG_FIELD(site), wmm::site_params())
          .group(std::string(kLimitsBlock) + ".", EARMAG_FIELD(limits), field_limit_params<InputLimits>())
          .group(std::string(kLimitsBlock) + ".", EARMAG_FIELD(limits), clock_limit_params<InputLimits>());
  return schema;
}

}  // namespace earmag::domain
