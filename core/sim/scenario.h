// The parameters of one `earmag sim` scenario, the named presets, and YAML files.
//
// Why: evaluating the calibration chain needs many controlled runs (the
// paper's micro benchmarks, walks with music on and off, deliberately bad
// unlocks) whose every number can be traced. A Scenario holds all of those
// numbers in one value: the head's motion, each earbud's sensor and
// distortion model, the Bluetooth/audio interference of paper §III, the
// phone and its unlocks, and calibration drift. Defaults below are the
// model's baseline; every one says where its value comes from (a paper
// section, a datasheet, the WMM, or "chosen:" with the reason).
// docs/simulation.md is the reader's version of this file.
//
// How: presets are functions of the defaults (preset("small-angles")); a YAML
// file names a preset as its `base:` and overrides any parameter with the
// same names as the fields here (load_scenario_file). Parsing is strict: an
// unknown key, a value of the wrong type or out of range is an Error naming
// "file:line". Values drawn at random are Ranges: drawn uniformly in
// [min, max], a constant when min == max. Times are seconds from the start of
// the run; one scenario describes every simulated user (each draws its own
// randomness).
#pragma once

#include "util/result.h"

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace earmag::sim {

// A quantity drawn uniformly in [min, max] (a constant when min == max).
struct Range {
  double min = 0.0;
  double max = 0.0;
};

using Vec3 = std::array<double, 3>;

// ---------------------------------------------------------------- head motion

// One class of head yaw movement (relative to the body), a Poisson process.
struct YawMoves {
  double rate_per_min = 0.0;  // mean moves per minute
  Range amplitude_deg;        // size of the move (small) or |target| (large)
  Range duration_s;           // minimum-jerk move time
};

struct DipParams {  // head dips: look down, hold, look up
  // chosen: about one glance down per minute (reading a sign, the floor).
  double rate_per_min = 1.0;
  // chosen: a glance down tilts the head 15-35 deg (looking at the ground ahead).
  Range depth_deg{15.0, 35.0};
  Range hold_s{1.0, 3.0};      // chosen: a short look
  Range move_s{0.5, 0.9};      // chosen: a deliberate nod, each way
};

struct WanderParams {  // slow involuntary drift, a sum of three sines per axis
  // chosen: a seated/standing head is never perfectly still; a couple of
  // degrees at 0.03-0.3 Hz keeps the gyro quiet enough for reference checks.
  double pitch_deg = 2.0;
  double roll_deg = 1.5;
  double yaw_deg = 0.0;  // chosen: off by default, yaw motion is the explicit moves
};

struct WalkParams {  // alternating walking and standing segments
  Range walk_s{0.0, 0.0};     // walking segment length; 0 disables walking
  Range stand_s{20.0, 60.0};  // standing segment length
  bool start_walking = false;
  // ~1.8 Hz: typical adult walking cadence (~108 steps/min), as the brief asks.
  double step_hz = 1.8;
  double step_hz_sigma = 0.1;  // chosen: cadence varies a little between walks
  // chosen: 2.5 m/s^2 vertical at the step frequency is a ~2 cm head bob
  // (A / (2 pi f)^2), the order of the body's vertical excursion in walking.
  double vertical_accel_mps2 = 2.5;
  double forward_accel_mps2 = 1.0;  // chosen: fore-aft surge, smaller than vertical
  double lateral_accel_mps2 = 0.5;  // chosen: side sway at the stride (half step) frequency
  double bob_pitch_deg = 1.0;       // chosen: slight nodding at the step frequency
  double sway_roll_deg = 1.0;       // chosen: slight roll at the stride frequency
};

struct CornerParams {  // body turns (walking round a corner); only while walking if walking is on
  double rate_per_min = 0.0;
  double angle_deg = 90.0;      // a street corner, as the brief asks
  Range duration_s{2.0, 3.0};   // chosen: a pedestrian turns a corner in a couple of seconds
};

struct HeadParams {
  Range initial_heading_deg{0.0, 360.0};  // chosen: any direction
  // Paper §V-A (Fig. 8): "small movements of a few degrees (both positive and negative)".
  YawMoves small_yaw{6.0, {2.0, 8.0}, {0.3, 0.8}};
  // Paper §V-A (Fig. 9): larger movements; targets up to +-90 deg off the body.
  YawMoves large_yaw{2.0, {30.0, 90.0}, {0.8, 1.6}};
  // chosen: people look back ahead after looking aside; 30 % of large moves
  // return to straight ahead instead of going to a new side.
  double centre_share = 0.3;
  // chosen: +-90 deg is the limit the brief gives for large moves (a full
  // neck rotation is about 70-90 deg each way).
  double max_yaw_deg = 90.0;
  // chosen: at least this long between two yaw moves (a move, then a look).
  double min_hold_s = 0.4;
  DipParams dips;
  WanderParams wander;
  WalkParams walk;
  CornerParams corners;
};

// -------------------------------------------------------------- earbud model

// The parts of one bud (left or right) that differ by side.
struct BudSide {
  // Mounting: the bud's body frame relative to the head frame, applied as
  // Rz(-yaw) Ry(-pitch) Rx(roll) like every rotation here. chosen: a bud sits
  // rolled outwards by ~10 deg and turned/pitched a few degrees, as in the demo.
  Range roll_deg;
  Range pitch_deg{-5.0, 5.0};
  Range yaw_deg{-5.0, 5.0};
  std::optional<Vec3> offset_ut;  // fixed hard-iron offset instead of a random one
  std::optional<Vec3> scale;      // fixed per-axis gains instead of random ones
};

struct BudParams {
  // Hard-iron offset magnitude, random direction. "Tens of uT" from the
  // speaker and docking magnets (paper §II, §III; evaluation protocol).
  Range hard_iron_ut{15.0, 45.0};
  // chosen: x-axis gain within +-3 % of nominal (factory trimmed sensitivity).
  double scale_tolerance = 0.03;
  // y/x and z/x gain ratios within +-5 % (evaluation protocol: R within +-5 %;
  // paper §IV-B assumes R ~ 1 from factory calibration).
  double scale_ratio_max = 0.05;
  // chosen: each off-diagonal sensitivity term within +-1 %, the order of the
  // cross-axis sensitivity consumer MEMS sensors specify; it is also what the
  // truth's per-axis scales cannot express, so it bounds the oracle's error.
  double cross_axis_max = 0.01;
  BudSide left{{-14.0, -6.0}, {-5.0, 5.0}, {-5.0, 5.0}, std::nullopt, std::nullopt};
  BudSide right{{6.0, 14.0}, {-5.0, 5.0}, {-5.0, 5.0}, std::nullopt, std::nullopt};
  // Magnetometer-IMU latency L, drawn per bud and run: the magnetometer
  // sample stamped t measured the field at t - L (the IMU is on time). Why:
  // real buds are not in step; on BROAD earmag's orientation filter (VQF
  // with a latency term) finds the magnetometer 6-15 ms behind its IMU
  // (core/domain/README.md), and a MEMS magnetometer's output-rate filter
  // adds 0-2 samples (0-25 ms at 80 Hz). chosen: 0-20 ms covers both and
  // includes 0 (a bud whose stamps are right).
  Range mag_latency_ms{0.0, 20.0};
};

struct MagParams {
  double rate_hz = 80.0;      // paper §III-B: the MAG3110 sampled at 80 Hz (also its maximum ODR)
  double noise_xy_ut = 0.32;  // LIS3MDL datasheet: RMS noise 3.2 mgauss on x/y (ultra-high-performance mode)
  double noise_z_ut = 0.41;   // LIS3MDL datasheet: 4.1 mgauss on z
  double lsb_ut = 0.1;        // MAG3110 datasheet: sensitivity 0.1 uT/LSB
  double range_ut = 1000.0;   // MAG3110 datasheet: full scale +-1000 uT
};

struct ImuParams {
  double rate_hz = 100.0;  // the brief: IMU at 100 Hz
  // BMI270 datasheet: gyro noise density 0.007 dps/sqrt(Hz) (performance mode).
  double gyro_noise_density_dps_rthz = 0.007;
  // BMI270 datasheet: accelerometer noise density 160 ug/sqrt(Hz).
  double accel_noise_density_ug_rthz = 160.0;
  // chosen: white noise integrated over ODR/2 (the Nyquist band), so
  // sigma = density * sqrt(noise_bandwidth_hz).
  double noise_bandwidth_hz = 50.0;
  // BMI270 datasheet: zero-rate offset +-0.5 dps (typical, i.e. 1 sigma per
  // Bosch's convention); drawn per axis and bud, constant over the run.
  double gyro_bias_dps = 0.5;
  double gyro_lsb_dps = 1.0 / 32.8;  // BMI270: 32.8 LSB/dps at +-1000 dps (16-bit)
  double accel_lsb_mg = 1000.0 / 4096.0;  // BMI270: 4096 LSB/g at +-8 g (16-bit)
};

struct RadioParams {
  // chosen: one 50 ms radio packet per stream carries 4 mag samples (80 Hz)
  // and 5 IMU samples (100 Hz); at most 32 (the IDL's sequence bound).
  int mag_samples_per_packet = 4;
  int imu_samples_per_packet = 5;
  // chosen: BLE delivery 8-25 ms after the last sample of a packet (a
  // connection interval of 7.5-15 ms plus the bridge).
  Range latency_ms{8.0, 25.0};
  double packet_loss = 0.0;  // chosen: lossless by default; the wild and adversarial presets lose 0.5-1 %
  // Each bud's first packet boundary at a random one of its first samples, so
  // many buds' packets spread over the packet period as independent radios'
  // do. Off by default: every bud's packets then end at its 4th (5th) sample
  // and a gateway's arrive within the same quarter of each 50 ms; kept so that
  // the recorded figures reproduce. `earmag bench gateway` turns it on.
  bool spread_packet_phase = false;
};

// --------------------------------------------------------- vehicle vibration

// Riding a bus or a tram: episodes during which the vehicle's vibration
// reaches the head through the body. Why: the accelerometer's tilt and the
// gyro's "head still" checks must cope with a specific force that is not
// gravity plus walking. While an episode lasts the accelerometer gets
//  - a few sinusoids in frequency_hz (engine, wheels, road), shared by both
//    buds (they are on one head), world frame, random per-axis amplitudes
//    and phases;
//  - band-limited noise in the same band, each bud its own (a bud moving in
//    its ear), a sum of many sinusoids of random frequency and phase;
//  - a slow horizontal sway (braking, pulling away, turning), shared;
// and the gyro a small angular vibration at the tones' frequencies, shared.
// rms_mps2 is the RMS of the vibration vector (tones + noise, sway not
// included); noise_share of its power is the per-bud noise. Episodes fade in
// and out over 1 s. Off by default (no episodes): the presets that existed
// before this model are unchanged; `commute` turns it on.
// Not modelled: a phone buzzing in a pocket against the head (150-250 Hz,
// above the IMU's Nyquist rate), the vehicle's own turns changing the
// heading, and the tiny orientation oscillation the angular vibration
// implies (< 0.1 deg at the defaults; the magnetometer and the truth do not
// see it).
struct VibrationParams {
  // Episodes start as a Poisson process of this rate (drawn per user and
  // run) over the time without vibration; 0 disables vibration.
  Range episodes_per_hour{0.0, 0.0};
  Range duration_s{60.0, 300.0};    // chosen: a few stops on a bus or tram
  // chosen: RMS of the vibration vector at the head, drawn per episode, from
  // a smooth ride to a rough one (deliberately on the strong side).
  Range rms_mps2{0.5, 3.0};
  Range frequency_hz{8.0, 30.0};    // chosen: the band of a vehicle body's vibration felt by a rider
  int tones = 3;                    // chosen: sinusoids shared by both buds, per episode
  double noise_share = 0.3;         // chosen: share of rms_mps2's power that is each bud's own noise
  Range sway_mps2{0.0, 1.0};        // chosen: horizontal sway amplitude (peak), per episode
  Range sway_hz{0.5, 2.0};          // chosen: braking, pulling away and turning are slow
  Range gyro_rms_radps{0.01, 0.05}; // chosen: the head rocks a little on the neck, per episode
};

// ---------------------------------------------------------- radio and audio

// Paper §III-B: interference from the Bluetooth radio and the speaker.
struct InterferenceParams {
  // Paper §III-B (Fig. 2a): playing audio introduced an offset of 10 uT. Its
  // direction in the bud frame is random per bud (the paper showed y only).
  double offset_ut = 10.0;
  // chosen: the offset builds up first-order with this time constant once
  // streaming starts (the paper shows a change over seconds, gives no number).
  double build_tau_s = 1.5;
  // chosen: after the audio stops it returns first-order with this time
  // constant ("a gradual return", paper §III-B) ...
  double recover_tau_s = 2.0;
  // ... while the radio keeps sending for this long (paper §III-B: "BT packets
  // continued to be sent for a period after the audio was stopped", matching
  // the recovery). chosen: 6 s = 3 recovery time constants (95 % recovered).
  double radio_tail_s = 6.0;
  // chosen: extra white noise per axis while the radio is active (paper
  // §III-B: "noise across all frequencies"; no magnitude given).
  double wideband_noise_ut = 0.5;
  // chosen: amplitude of the spike at the tone frequency at full volume
  // (paper §III-B, Fig. 3: spikes at the tone frequency with volume).
  double tone_ut = 2.0;
  // chosen: below this volume only wideband noise (paper: "even very low
  // volume produced noise", spikes came with increasing volume); the tone
  // amplitude rises linearly from 0 here to tone_ut at volume 1.
  double tone_volume_threshold = 0.2;
  // What the paper says varies, off by default (one offset per bud, first
  // order, the same constants for every bud):
  // chosen: music players per user, each session playing on one of them
  // (uniformly); each player's protocol gives the bud its own offset vector
  // of size offset_ut (paper §III-B: the radio's part "changes between music
  // players"). Player 0's vector is the bud's radio offset above.
  int players = 1;
  // chosen: a call (another Bluetooth profile) has its own vector too,
  // instead of sharing the music's ("voice calls behave alike": same size).
  bool call_own_offset = false;
  // chosen: the speaker's part on top, per unit volume (random direction per
  // bud), scaling with volume^volume_exponent (1: linear).
  double volume_offset_ut = 0.0;
  double volume_exponent = 1.0;
  // chosen: each bud's build and recovery time constants are the ones above
  // times a factor drawn in [1 - tau_spread, 1 + tau_spread].
  double tau_spread = 0.0;
  // The transient's shape, for the estimator not to lean on our own form:
  // first-order; two time constants (0.6 at tau, 0.4 at 4 tau); or an
  // overshoot (1.3 at tau minus 0.3 at 3 tau: rises above the plateau,
  // then settles).
  enum class Transient { kFirstOrder, kTwoTimeConstants, kOvershoot };
  Transient transient = Transient::kFirstOrder;
};

enum class AudioKind { kMusic, kCall };  // calls interfere alike (paper §III-B)

struct AudioSession {
  double start_s = 0.0;
  double duration_s = 0.0;
  AudioKind kind = AudioKind::kMusic;
  double volume = 0.7;    // 0..1; chosen: a moderate listening level
  double tone_hz = 20.0;  // paper §III-B: e.g. a 20 Hz tone gives a 20 Hz spike
  int player = 0;         // which music player (interference.players); -1: drawn like alternating ones
};

// Streaming switched on and off repeatedly (music on and off in the wild).
struct AlternatingAudio {
  bool enabled = false;
  double first_on_s = 20.0;  // chosen: after the first unlocks, so a calibration can exist first
  Range on_s{30.0, 90.0};   // chosen: a few songs
  Range off_s{30.0, 90.0};
  Range volume{0.3, 0.9};   // chosen: quiet to loud listening
  double tone_hz = 20.0;    // paper §III-B example tone
  double call_share = 0.0;  // share of sessions that are voice calls
};

struct AudioParams {
  AlternatingAudio alternating;
  std::vector<AudioSession> sessions;  // explicit sessions, in addition
};

// --------------------------------------------------------------------- phone

struct PhoneParams {
  double state_rate_hz = 20.0;       // the brief: PhoneState at ~20 Hz
  Range latency_ms{20.0, 60.0};      // chosen: phone bridge delivery delay
  double heading_noise_deg = 1.0;    // chosen: per-sample jitter of the phone's fused heading
  double heading_accuracy_deg = 5.0; // chosen: what the phone reports as its 1-sigma accuracy
  double field_noise_ut = 0.5;       // chosen: residual noise of the phone's calibrated field
  double gravity_noise_mps2 = 0.05;  // chosen: hand tremor on the gravity estimate
  // chosen: N(0, 2 deg) between the phone's heading and where the face points
  // at an unlock (the brief); the paper assumes they coincide (§IV-A).
  double alignment_sigma_deg = 2.0;
  Range tilt_deg{20.0, 50.0};     // chosen: screen tilted back from vertical while read
  Range interaction_s{3.0, 8.0};  // chosen: unlocked and held this long after an unlock
  double screen_lead_s = 0.4;     // chosen: screen on (phone raised) this long before the unlock
};

// The kind of the first unlock, whatever the shares drew for it.
enum class FirstUnlock { kAsDrawn, kLandscape, kAnomaly, kHeadTurn };

struct UnlockParams {
  // chosen: two unlocks a minute gives a calibration within the first minute;
  // real users unlock less often (the paper cites a high daily count, §IV-B).
  double rate_per_min = 2.0;
  double min_spacing_s = 12.0;  // chosen: one interaction ends before the next starts
  double first_s = 5.0;         // chosen: no unlock before the streams have settled
  std::vector<double> times_s;  // explicit unlock times, min_spacing_s apart; when given, rate_per_min is unused
  // Shares of unlocks that are bad references (exact counts, random order):
  double landscape_share = 0.0;  // phone in landscape: its heading is 90 deg off (paper §IV-C)
  double anomaly_share = 0.0;    // phone in a magnetic anomaly (paper §IV-C data check)
  double head_turn_share = 0.0;  // head turns during the unlock (paper §IV-C)
  // A run whose first reference is bad (the first-unlock calibration must
  // not be fooled by it for long); the other unlocks keep their draws.
  FirstUnlock first_kind = FirstUnlock::kAsDrawn;
  double anomaly_field_factor = 1.4;     // the brief: phone |B| x1.4 in an anomaly
  Range anomaly_heading_deg{15.0, 40.0}; // chosen: how far the anomaly turns the phone's north
  Range head_turn_deg{30.0, 70.0};       // chosen: a clear look away
  double head_turn_duration_s = 0.5;     // the brief: head yaw rate high within +-0.5 s
  // chosen: around an ordinary unlock the head holds still (the user faces
  // the phone, paper §IV-A) from this long before to this long after.
  double quiet_before_s = 1.5;
  double quiet_after_s = 1.0;
};

// -------------------------------------------------------------------- drift

enum class DriftKind {
  kJump,    // a step that stays (buds back from the charging case)
  kCreep,   // a linear ramp over duration_s that stays (temperature, slow magnetisation)
  kMagnet,  // a step for duration_s, then gone (a magnet near the head: one bud in an anomaly)
};
enum class DriftDevice { kLeft, kRight, kBoth };

struct DriftEvent {
  std::optional<double> time_s;         // start, s; exactly one of time_s / time_fraction
  std::optional<double> time_fraction;  // start as a fraction of the run's duration
  DriftDevice device = DriftDevice::kLeft;
  DriftKind kind = DriftKind::kJump;
  std::optional<Vec3> offset_ut;  // the change, bud frame; or ...
  double magnitude_ut = 0.0;      // ... its size in a random direction
  double duration_s = 0.0;        // creep ramp time / magnet presence
  double gap_s = 0.0;             // jump only: no packets for this long before it (in the case)
};

// ----------------------------------------------------------------- scenario

struct TruthParams {
  double rate_hz = 20.0;  // the brief: ground truth at ~20 Hz
};

struct Scenario {
  std::string name = "default";
  std::string description;
  HeadParams head;
  BudParams buds;
  MagParams mag;
  ImuParams imu;
  RadioParams radio;
  VibrationParams vibration;
  InterferenceParams interference;
  AudioParams audio;
  PhoneParams phone;
  UnlockParams unlocks;
  std::vector<DriftEvent> drift;
  TruthParams truth;
};

// "static", "small-angles", "large-angles", "wild-indoor", "wild-outdoor",
// "interference", "adversarial", "commute".
const std::vector<std::string>& preset_names();
Result<Scenario> preset(const std::string& name);

// Every parameter within its documented range and the cross-parameter rules
// (a packet fits the IDL bound, unlock spacing covers an interaction, ...).
Status validate(const Scenario& scenario);

// A YAML scenario (see docs/simulation.md). source_name is used in errors.
Result<Scenario> parse_scenario_yaml(const std::string& text, const std::string& source_name);
Result<Scenario> load_scenario_file(const std::string& path);
// The scenario as YAML with every parameter (numbers in shortest round-trip
// form): parse_scenario_yaml reads it back to an identical Scenario, so two
// scenarios are equal exactly when their YAML is.
std::string scenario_to_yaml(const Scenario& scenario);
// A preset name, or a path to a YAML file (anything ending in .yaml/.yml or containing '/').
Result<Scenario> resolve_scenario(const std::string& name_or_path);

}  // namespace earmag::sim
