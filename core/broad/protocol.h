// The numbers of the BROAD protocol (shared/design/evaluation-protocol.md,
// "Real data: the BROAD protocol"), and the ones the importer had to choose
// where the protocol is silent (docs/broad-import.md gives the reasons).
//
// Each is marked: "protocol" (written there), "sim" (the simulator's value,
// core/sim/scenario.h, so the pipeline sees the same kind of input from both
// sources) or "chosen" (decided here; nothing depends on the shared trials).
#pragma once

#include <cstddef>
#include <cstdint>

namespace earmag::broad::protocol {

// ---- phone unlocks
inline constexpr double kWindowS = 0.5;              // protocol: ground truth and stillness over 0.5 s
inline constexpr double kStillGyroRadps = 0.3;       // protocol: |gyro| < 0.3 rad/s throughout the window
// chosen: a head-turn unlock is placed where |gyro| >= 1 rad/s at the unlock
// instant (57 °/s: over the ±0.25 s window up to ~30° of rotation; 3x the
// still limit, 2x reference_checks' default max_gyro_radps).
inline constexpr double kTurnGyroRadps = 1.0;
// chosen: a window must be covered by data: no two consecutive rows in or at
// its edges further apart than this (BROAD rows are 3.5 ms apart).
inline constexpr double kMaxRowGapS = 0.1;
inline constexpr double kFieldNoiseUt = 1.0;         // protocol: phone |B| = median |mag| + N(0, 1 µT)
inline constexpr double kAnomalyFieldFactor = 1.4;   // protocol: magnetic anomaly, magnitude x1.4
inline constexpr double kPhoneRateHz = 20.0;         // sim (PhoneParams::state_rate_hz)
inline constexpr double kInteractionBeforeS = 1.0;   // chosen: phone states from 1 s before the unlock
inline constexpr double kInteractionAfterS = 1.5;    // chosen: ... to 1.5 s after it
inline constexpr double kPhoneTiltMinDeg = 20.0;     // sim (PhoneParams::tilt_deg): screen tilted back
inline constexpr double kPhoneTiltMaxDeg = 50.0;     //   from vertical while read, uniform

// ---- earbud streams
inline constexpr double kPacketS = 0.05;             // chosen: ~50 ms of samples per radio packet
inline constexpr size_t kMaxPacketSamples = 32;      // idl/sensors.idl sequence bound
inline constexpr int64_t kBudLatencyNs = 10'000'000;    // chosen: packet received 10 ms after its last sample
inline constexpr int64_t kPhoneLatencyNs = 30'000'000;  // chosen: phone bridge delivery, inside sim's 20-60 ms
inline constexpr double kGtTiltGravityMps2 = 9.81;   // protocol: --gt-tilt accelerometer = up x 9.81 m/s²

// ---- ground truth
inline constexpr double kTruthRateHz = 50.0;         // chosen: truth decimated to the nearest whole row step
inline constexpr double kMaxScoredElevationDeg = 45.0;  // protocol: x axis within 45° of horizontal

}  // namespace earmag::broad::protocol
