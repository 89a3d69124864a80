// phone/state and phone/event around each synthesized unlock (protocol item 3),
// in the simulator's conventions so the unlock_events plugin builds the same
// candidate from them as from `earmag sim`.
//
// Per unlock at t (trial time), one interaction: PhoneState at 20 Hz on the
// grid t + k·50 ms from t − 1 s to before t + 1.5 s (cut at the midpoint
// between two unlocks closer than that, so interactions never overlap), screen
// on, locked before t and unlocked from t; events PHONE_SCREEN_ON at the
// interaction's first state, PHONE_UNLOCK at t, PHONE_LOCK and
// PHONE_SCREEN_OFF at its end; event ids 1, 2, ... Outside interactions the
// phone says nothing (the protocol only needs the unlocks; nothing consumes a
// pocketed phone).
//
// The phone's attitude and readings, as core/sim/phone_model.cpp: held in front
// of the face, screen towards the user, tilted back from vertical by the
// unlock's tilt, facing the unlock's facing heading; landscape: turned a
// quarter in the screen plane, so gravity lies along the phone's x axis and
// its heading is 90° off. Phone frame: x right, y up the screen, z out of it.
// Field: magnitude the unlock's phone_field_ut, direction magnetic north
// dipping by the trial's inclination; gravity 9.80665 m/s² up; both rotated
// into the phone frame, noise-free (the phone is held still; the protocol's
// noise is on heading and magnitude, drawn per unlock). Reported heading
// accuracy: --phone-noise, the phone's actual 1-sigma.
// sample_time = start + trial time; receive_time = sample + 30 ms; log time =
// sample time.
#pragma once

#include "broad/import_options.h"
#include "broad/out_message.h"
#include "broad/unlock_plan.h"

#include <Eigen/Core>

#include <vector>

namespace earmag::broad {

// The phone's rotation phone frame -> earmag world (north, west, up) at an unlock.
Eigen::Matrix3d phone_to_world(const Unlock& u);

// The PhoneState fields of an unlock, noise-free and constant over its interaction.
struct PhoneReading {
  Eigen::Vector3d field_ut;      // phone frame
  Eigen::Vector3d gravity_mps2;  // phone frame, pointing up
};
PhoneReading phone_reading(const Unlock& u, double inclination_deg);

// Appends every interaction's states and events (in time order per topic).
void append_phone_streams(const UnlockPlan& plan, const ImportOptions& o, double inclination_deg,
                          std::vector<OutMessage>* out);

}  // namespace earmag::broad
