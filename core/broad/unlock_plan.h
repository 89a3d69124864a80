// When the synthetic phone is unlocked on a BROAD trial, which unlocks are
// bad, and what the phone reports at each (the protocol's item 3).
//
// Slots: t = first, first + every, ... (trial time t_s), every slot whose
// search interval [slot, slot + every) overlaps the data. Each slot gets at
// most one unlock, at the first row instant t in its interval where
//   - good, landscape, anomaly: the window [t − 0.25 s, t + 0.25 s] has ground
//     truth on every row and |gyro| < 0.3 rad/s on every row (a still moment);
//   - head turn: |gyro| >= 1 rad/s at t and ground truth on every row of the
//     window (the gyro shows a turn instead of a still moment);
// and in both cases the window lies inside the data, without a hole in it
// (kMaxRowGapS), and starts after the previous unlock's window ended. The
// window is centred on the unlock because the unlock_events plugin averages
// the phone over [unlock − before_s, unlock + after_s] (0.25 s each by
// default), so the plugin's window is exactly the one checked here. A slot
// whose interval has no such instant gets no unlock and is reported: searching
// past the next slot would pile several slots' unlocks onto one moment.
//
// Bad unlocks (--bad-phone P): round(P · slots) of the slots, chosen by a
// seeded shuffle, split into thirds (the remainder going to kinds picked by
// a seeded shuffle of the three): landscape, magnetic anomaly, head turn. The
// choice is made before any search, so it does not depend on the data.
//
// What the phone reports (constant over the interaction: the phone is held
// still in front of the face, as the simulator's):
//   heading: the ground-truth heading the phone faces — the circular mean of
//     the truth heading over the window; for a head turn the truth heading at
//     the window's start (the phone stays where the head was before it
//     turned) — plus N(0, phone_noise), one draw per slot; in landscape the
//     device's top points to the side, so its compass reads 90° more or less
//     (seeded side), as in core/sim/phone_model.cpp;
//   field magnitude: the trial's median |mag| + N(0, 1 µT), x1.4 in an anomaly.
// Every slot takes the same draws in the same order whatever its kind and
// whether it was placed, so changing --bad-phone or the data around one slot
// does not change another slot's numbers.
#pragma once

#include "broad/import_options.h"
#include "broad/trial_csv.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace earmag::broad {

enum class UnlockKind { kGood, kLandscape, kAnomaly, kHeadTurn };
const char* kind_name(UnlockKind k);  // "good", "landscape", "anomaly", "head-turn"

struct Unlock {
  size_t slot = 0;             // index into UnlockPlan::slots
  UnlockKind kind = UnlockKind::kGood;
  size_t row = 0;              // the unlock instant's row
  size_t first_row = 0;        // rows inside the window, inclusive
  size_t last_row = 0;
  int64_t t_ns = 0;            // unlock instant, trial time (ns since t_s = 0)
  int64_t window_start_ns = 0; // t_ns − 0.25 s
  int64_t window_end_ns = 0;   // t_ns + 0.25 s
  double truth_heading_deg = 0;   // where the phone faces, from ground truth
  double facing_deg = 0;          // where the phone's screen faces: truth + N(0, phone_noise), [0, 360)
  double phone_heading_deg = 0;   // what its compass reports (landscape: facing ± 90°), [0, 360)
  double phone_field_ut = 0;      // |B| it reports
  double tilt_deg = 0;            // screen tilted back from vertical
  double landscape_sign = 1.0;    // landscape: +1 top to the right (heading +90°), −1 to the left
  double max_gyro_radps = 0;      // the sensor's largest |gyro| in the window
};

struct Slot {
  double t_s = 0;              // first + k · every
  UnlockKind kind = UnlockKind::kGood;
  int unlock = -1;             // index into UnlockPlan::unlocks; −1: no qualifying instant
};

struct UnlockPlan {
  std::vector<Slot> slots;
  std::vector<Unlock> unlocks;  // in time order
};

// median_field_ut: the trial's median |mag| (trial_stats).
UnlockPlan plan_unlocks(const Trial& trial, const ImportOptions& o, double median_field_ut);

// Trial time of a row in ns, as every stream computes it.
int64_t row_ns(const TrialRow& r);

}  // namespace earmag::broad
