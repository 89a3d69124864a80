// offset_fit's judgement of one fit of a set of references, in the order
// OffsetFitStage::judge runs it (fit_judgement.cpp):
//  1. the plan: what the references can determine (heading span, tilts, the
//     field to expect, a committed calibration as the prior);
//  2. the free parameters, and the solve that fixes the worst-determined
//     optional one (R, z) while its sigma is beyond its limit;
//  3. the magnitude policy: the field magnitude constrains the fit only if
//     the fit's horizontal (or total) field agrees with it, else it refits
//     without it;
//  4. the commit checks, a list of named checks: the first that fails is the
//     verdict.
#pragma once

#include "offset_fit_stage.h"

#include <string>

namespace earmag::offset_fit {

// Why the device's references did not make a calibration.
enum class Failure { kNone, kNotObservable, kSanity, kResidual, kFitFailed };

// One fit of a set of references and the verdict on it, before anything is published.
struct OffsetFitStage::Judgement {
  SolveResult res;
  SolveOptions so;
  Failure failure = Failure::kNone;
  std::string why;      // the failure, for a person
  std::string summary;  // what was fitted
  double spread = 0;    // heading span of the references, deg
  bool magnitude_trusted = false;  // the field magnitude constrained the fit (it agreed with the headings)
};

// What is decided before solving.
struct OffsetFitStage::FitPlan {
  size_t n = 0;                 // references
  double spread = 0;            // their heading span, deg
  double gravity_spread = 0;    // the largest angle between their up directions, deg
  bool narrow = false;          // spread below min_heading_spread_deg
  bool hold_phi = false;        // narrow and narrow_arc_commit: φ held, the field fixes the offsets
  bool committed = false;       // a committed calibration is the prior
  domain::ExpectedField field;     // WMM at the site, at the newest reference
  SolveOptions base;            // the solver options with the prior
  double magnitude_ut = 0;      // the |B| to fit to (WMM's, or the phones' median over a narrow arc)
  double vertical_ut = 0;       // its vertical component (NaN: none)
  bool phone_magnitude = false; // magnitude_ut is the phones'
};

// One solve with its free parameters.
struct OffsetFitStage::FitAttempt {
  SolveOptions so;
  SolveResult res;
  std::string fixed_note;  // " (fixed R,z)" when parameters were fixed for their sigma
};

}  // namespace earmag::offset_fit
