// When one simulated user unlocks the phone, and which unlocks are bad.
//
// Why a plan made first: an unlock shapes the head motion (the user holds
// still facing the phone, or turns away while it is still in hand), so the
// unlock times and kinds must exist before the head trajectory is built, and
// the phone model then reads the same plan. The plan is drawn from its own
// random stream: exact shares of landscape, anomaly and head-turn unlocks
// (paper §IV-C: the data check must reject these), assigned in random order.
#pragma once

#include "sim/head_motion.h"
#include "sim/rng.h"
#include "sim/scenario.h"

#include <vector>

namespace earmag::sim {

enum class UnlockKind {
  kNormal,     // portrait, undisturbed field, head still: a good reference
  kLandscape,  // phone held sideways: its heading is 90 deg off
  kAnomaly,    // phone in a magnetic anomaly: |B| x factor, north turned
  kHeadTurn,   // the head turns away within +-head_turn_duration_s/2 of the unlock
};

struct PlannedUnlock {
  double time_s = 0.0;       // the PHONE_UNLOCK event
  double screen_on_s = 0.0;  // phone raised, screen on (interaction begins)
  double end_s = 0.0;        // locked, screen off (interaction ends)
  UnlockKind kind = UnlockKind::kNormal;
  double alignment_error_deg = 0.0;  // phone heading minus head heading, N(0, alignment_sigma)
  double tilt_deg = 0.0;             // screen tilted back from vertical
  double landscape_sign = 1.0;       // landscape: +1 turned clockwise (heading +90), -1 the other way
  double anomaly_turn_deg = 0.0;     // anomaly: the apparent north is this far east of magnetic north
  double turn_start_s = 0.0;         // head turn: start of the forced yaw move
  double turn_delta_deg = 0.0;       // head turn: its size, signed
};

std::vector<PlannedUnlock> plan_unlocks(const UnlockParams& unlocks, const PhoneParams& phone,
                                        double duration_s, Rng rng);

// What the plan asks of the head: quiet windows around every unlock, and the
// forced turns of head-turn unlocks.
MotionConstraints motion_constraints(const std::vector<PlannedUnlock>& plan, const UnlockParams& unlocks);

}  // namespace earmag::sim
