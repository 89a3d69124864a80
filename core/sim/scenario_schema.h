// The one description of every scenario parameter: its YAML key, its
// allowed range, and the rules between parameters.
//
// Why a schema: the YAML reader, the validator of presets and programmatic
// scenarios, and the YAML writer must agree on every name and bound. Writing
// them once here, as a walk over the Scenario that a visitor interprets,
// makes a parameter that can be set but not checked (or checked but not
// written) impossible.
//
// A visitor V provides:
//   section(key, body)                  a nested map; body() visits its fields
//   number(key, double&, min, max)      integer(key, int&, min, max)
//   number(key, std::optional<double>&, min, max)   absent (null) or a number
//   boolean(key, bool&)                 text(key, std::string&)
//   range(key, Range&, min, max)        min <= max, both within [min, max]
//   vec3(key, std::optional<Vec3>&, min, max)
//   numbers(key, std::vector<double>&, min, max)
//   choice(key, E&, {{"name", E::k...}, ...})
//   list(key, std::vector<T>&, item)    item(T&) visits one element (a map)
//   check(bool, message)                a rule between fields already visited
// Bounds are sanity limits (a typo such as 800 Hz or a 5000 uT offset is an
// error), not the model's defaults: those are in scenario.h.
#pragma once

#include "sim/scenario.h"

#include <algorithm>
#include <string>
#include <vector>

namespace earmag::sim {

// True when the values, in any order, are pairwise at least `spacing` apart.
inline bool spaced_at_least(std::vector<double> values, double spacing) {
  std::sort(values.begin(), values.end());
  for (size_t i = 1; i < values.size(); ++i)
    if (values[i] - values[i - 1] < spacing) return false;
  return true;
}

template <class V, class M>
void describe_yaw_moves(V& v, M& m) {
  v.number("rate_per_min", m.rate_per_min, 0.0, 120.0);
  v.range("amplitude_deg", m.amplitude_deg, 0.0, 180.0);
  v.range("duration_s", m.duration_s, 0.05, 10.0);
}

template <class V, class B>
void describe_bud_side(V& v, B& b) {
  v.range("roll_deg", b.roll_deg, -45.0, 45.0);
  v.range("pitch_deg", b.pitch_deg, -45.0, 45.0);
  v.range("yaw_deg", b.yaw_deg, -45.0, 45.0);
  v.vec3("offset_ut", b.offset_ut, -500.0, 500.0);
  v.vec3("scale", b.scale, 0.5, 1.5);
}

// S is Scenario (the reader fills it) or const Scenario (validator, writer).
template <class V, class S>
void describe(V& v, S& s) {
  v.text("name", s.name);
  v.text("description", s.description);

  v.section("head", [&] {
    auto& h = s.head;
    v.range("initial_heading_deg", h.initial_heading_deg, -360.0, 720.0);
    v.section("small_yaw", [&] { describe_yaw_moves(v, h.small_yaw); });
    v.section("large_yaw", [&] { describe_yaw_moves(v, h.large_yaw); });
    v.number("centre_share", h.centre_share, 0.0, 1.0);
    v.number("max_yaw_deg", h.max_yaw_deg, 0.0, 180.0);
    v.number("min_hold_s", h.min_hold_s, 0.0, 60.0);
    v.section("dips", [&] {
      v.number("rate_per_min", h.dips.rate_per_min, 0.0, 60.0);
      v.range("depth_deg", h.dips.depth_deg, 0.0, 80.0);
      v.range("hold_s", h.dips.hold_s, 0.0, 60.0);
      v.range("move_s", h.dips.move_s, 0.05, 10.0);
    });
    v.section("wander", [&] {
      v.number("pitch_deg", h.wander.pitch_deg, 0.0, 20.0);
      v.number("roll_deg", h.wander.roll_deg, 0.0, 20.0);
      v.number("yaw_deg", h.wander.yaw_deg, 0.0, 20.0);
    });
    v.section("walk", [&] {
      auto& w = h.walk;
      v.range("walk_s", w.walk_s, 0.0, 3600.0);
      v.range("stand_s", w.stand_s, 0.5, 3600.0);
      v.boolean("start_walking", w.start_walking);
      v.number("step_hz", w.step_hz, 0.5, 4.0);
      v.number("step_hz_sigma", w.step_hz_sigma, 0.0, 0.5);
      v.number("vertical_accel_mps2", w.vertical_accel_mps2, 0.0, 20.0);
      v.number("forward_accel_mps2", w.forward_accel_mps2, 0.0, 20.0);
      v.number("lateral_accel_mps2", w.lateral_accel_mps2, 0.0, 20.0);
      v.number("bob_pitch_deg", w.bob_pitch_deg, 0.0, 10.0);
      v.number("sway_roll_deg", w.sway_roll_deg, 0.0, 10.0);
    });
    v.section("corners", [&] {
      v.number("rate_per_min", h.corners.rate_per_min, 0.0, 30.0);
      v.number("angle_deg", h.corners.angle_deg, 0.0, 180.0);
      v.range("duration_s", h.corners.duration_s, 0.2, 20.0);
    });
  });

  v.section("buds", [&] {
    auto& b = s.buds;
    v.range("hard_iron_ut", b.hard_iron_ut, 0.0, 500.0);
    v.number("scale_tolerance", b.scale_tolerance, 0.0, 0.3);
    v.number("scale_ratio_max", b.scale_ratio_max, 0.0, 0.3);
    v.number("cross_axis_max", b.cross_axis_max, 0.0, 0.1);
    v.section("left", [&] { describe_bud_side(v, b.left); });
    v.section("right", [&] { describe_bud_side(v, b.right); });
    // Negative latencies (a magnetometer ahead of its IMU) are not modelled.
    v.range("mag_latency_ms", b.mag_latency_ms, 0.0, 200.0);
  });

  v.section("mag", [&] {
    auto& m = s.mag;
    v.number("rate_hz", m.rate_hz, 1.0, 400.0);
    v.number("noise_xy_ut", m.noise_xy_ut, 0.0, 20.0);
    v.number("noise_z_ut", m.noise_z_ut, 0.0, 20.0);
    v.number("lsb_ut", m.lsb_ut, 0.0, 5.0);
    v.number("range_ut", m.range_ut, 100.0, 10000.0);
  });

  v.section("imu", [&] {
    auto& m = s.imu;
    v.number("rate_hz", m.rate_hz, 1.0, 2000.0);
    v.number("gyro_noise_density_dps_rthz", m.gyro_noise_density_dps_rthz, 0.0, 1.0);
    v.number("accel_noise_density_ug_rthz", m.accel_noise_density_ug_rthz, 0.0, 5000.0);
    v.number("noise_bandwidth_hz", m.noise_bandwidth_hz, 0.1, 1000.0);
    v.number("gyro_bias_dps", m.gyro_bias_dps, 0.0, 20.0);
    v.number("gyro_lsb_dps", m.gyro_lsb_dps, 0.0, 1.0);
    v.number("accel_lsb_mg", m.accel_lsb_mg, 0.0, 10.0);
  });

  v.section("radio", [&] {
    auto& r = s.radio;
    // 32: the bound of MagBatch.samples and ImuBatch.samples in idl/sensors.idl.
    v.integer("mag_samples_per_packet", r.mag_samples_per_packet, 1, 32);
    v.integer("imu_samples_per_packet", r.imu_samples_per_packet, 1, 32);
    v.range("latency_ms", r.latency_ms, 0.0, 2000.0);
    v.number("packet_loss", r.packet_loss, 0.0, 0.9);
    v.boolean("spread_packet_phase", r.spread_packet_phase);
  });

  v.section("vibration", [&] {
    auto& m = s.vibration;
    v.range("episodes_per_hour", m.episodes_per_hour, 0.0, 120.0);
    // At least 5 s: an episode fades in and out over 1 s each way.
    v.range("duration_s", m.duration_s, 5.0, 7200.0);
    v.range("rms_mps2", m.rms_mps2, 0.0, 20.0);
    v.range("frequency_hz", m.frequency_hz, 0.5, 500.0);
    v.integer("tones", m.tones, 1, 8);
    v.number("noise_share", m.noise_share, 0.0, 1.0);
    v.range("sway_mps2", m.sway_mps2, 0.0, 5.0);
    v.range("sway_hz", m.sway_hz, 0.1, 5.0);
    v.range("gyro_rms_radps", m.gyro_rms_radps, 0.0, 1.0);
    // The sinusoids are evaluated at the IMU's sample times: above half its
    // rate they would alias to a frequency the scenario did not ask for.
    v.check(m.episodes_per_hour.max == 0.0 || m.frequency_hz.max < 0.5 * s.imu.rate_hz,
            "frequency_hz max must be below half of imu.rate_hz (no aliasing) while episodes_per_hour is above 0");
  });

  v.section("interference", [&] {
    auto& i = s.interference;
    v.number("offset_ut", i.offset_ut, 0.0, 200.0);
    v.number("build_tau_s", i.build_tau_s, 0.01, 120.0);
    v.number("recover_tau_s", i.recover_tau_s, 0.01, 120.0);
    v.number("radio_tail_s", i.radio_tail_s, 0.0, 120.0);
    v.number("wideband_noise_ut", i.wideband_noise_ut, 0.0, 20.0);
    v.number("tone_ut", i.tone_ut, 0.0, 50.0);
    v.number("tone_volume_threshold", i.tone_volume_threshold, 0.0, 0.99);
    v.integer("players", i.players, 1, 16);
    v.boolean("call_own_offset", i.call_own_offset);
    v.number("volume_offset_ut", i.volume_offset_ut, 0.0, 200.0);
    v.number("volume_exponent", i.volume_exponent, 0.1, 10.0);
    v.number("tau_spread", i.tau_spread, 0.0, 0.9);
    v.choice("transient", i.transient,
             {{"first-order", InterferenceParams::Transient::kFirstOrder},
              {"two-time-constants", InterferenceParams::Transient::kTwoTimeConstants},
              {"overshoot", InterferenceParams::Transient::kOvershoot}});
  });

  v.section("audio", [&] {
    auto& a = s.audio;
    v.section("alternating", [&] {
      auto& al = a.alternating;
      v.boolean("enabled", al.enabled);
      v.number("first_on_s", al.first_on_s, 0.0, 1e6);
      v.range("on_s", al.on_s, 0.5, 1e5);
      v.range("off_s", al.off_s, 0.5, 1e5);
      v.range("volume", al.volume, 0.0, 1.0);
      v.number("tone_hz", al.tone_hz, 0.0, 1000.0);
      v.number("call_share", al.call_share, 0.0, 1.0);
    });
    v.list("sessions", a.sessions, [&](auto& e) {
      v.number("start_s", e.start_s, 0.0, 1e6);
      v.number("duration_s", e.duration_s, 0.1, 1e6);
      v.choice("kind", e.kind, {{"music", AudioKind::kMusic}, {"call", AudioKind::kCall}});
      v.number("volume", e.volume, 0.0, 1.0);
      v.number("tone_hz", e.tone_hz, 0.0, 1000.0);
      v.integer("player", e.player, -1, 15);
    });
  });

  v.section("phone", [&] {
    auto& p = s.phone;
    v.number("state_rate_hz", p.state_rate_hz, 0.5, 200.0);
    v.range("latency_ms", p.latency_ms, 0.0, 5000.0);
    v.number("heading_noise_deg", p.heading_noise_deg, 0.0, 30.0);
    v.number("heading_accuracy_deg", p.heading_accuracy_deg, -1.0, 180.0);
    v.number("field_noise_ut", p.field_noise_ut, 0.0, 20.0);
    v.number("gravity_noise_mps2", p.gravity_noise_mps2, 0.0, 5.0);
    v.number("alignment_sigma_deg", p.alignment_sigma_deg, 0.0, 30.0);
    v.range("tilt_deg", p.tilt_deg, 0.0, 89.0);
    v.range("interaction_s", p.interaction_s, 0.5, 600.0);
    v.number("screen_lead_s", p.screen_lead_s, 0.0, 10.0);
  });

  v.section("unlocks", [&] {
    auto& u = s.unlocks;
    v.number("rate_per_min", u.rate_per_min, 0.0, 30.0);
    v.number("min_spacing_s", u.min_spacing_s, 1.0, 3600.0);
    v.number("first_s", u.first_s, 0.0, 1e6);
    v.numbers("times_s", u.times_s, 0.0, 1e7);
    v.number("landscape_share", u.landscape_share, 0.0, 1.0);
    v.number("anomaly_share", u.anomaly_share, 0.0, 1.0);
    v.number("head_turn_share", u.head_turn_share, 0.0, 1.0);
    v.number("anomaly_field_factor", u.anomaly_field_factor, 0.1, 10.0);
    v.choice("first_kind", u.first_kind,
             {{"as-drawn", FirstUnlock::kAsDrawn}, {"landscape", FirstUnlock::kLandscape},
              {"anomaly", FirstUnlock::kAnomaly}, {"head-turn", FirstUnlock::kHeadTurn}});
    v.range("anomaly_heading_deg", u.anomaly_heading_deg, 0.0, 180.0);
    v.range("head_turn_deg", u.head_turn_deg, 0.0, 180.0);
    v.number("head_turn_duration_s", u.head_turn_duration_s, 0.1, 1.0);
    v.number("quiet_before_s", u.quiet_before_s, 0.0, 30.0);
    v.number("quiet_after_s", u.quiet_after_s, 0.0, 30.0);
    v.check(u.landscape_share + u.anomaly_share + u.head_turn_share <= 1.0 + 1e-9,
            "landscape_share + anomaly_share + head_turn_share must not exceed 1");
    // Interactions must not overlap, and a head turn (which starts half its
    // duration before the unlock) must fit inside the quiet window.
    v.check(u.min_spacing_s >= s.phone.interaction_s.max + s.phone.screen_lead_s + u.quiet_before_s,
            "min_spacing_s must be at least phone.interaction_s max + phone.screen_lead_s + "
            "quiet_before_s, so that one interaction ends before the next begins");
    v.check(u.quiet_before_s >= 0.5 * u.head_turn_duration_s && u.quiet_after_s >= 0.5 * u.head_turn_duration_s,
            "quiet_before_s and quiet_after_s must each cover half of head_turn_duration_s");
    v.check(spaced_at_least(u.times_s, u.min_spacing_s), "times_s must be at least min_spacing_s apart");
  });

  v.list("drift", s.drift, [&](auto& e) {
    v.number("time_s", e.time_s, 0.0, 1e7);
    v.number("time_fraction", e.time_fraction, 0.0, 1.0);
    v.choice("device", e.device,
             {{"left", DriftDevice::kLeft}, {"right", DriftDevice::kRight}, {"both", DriftDevice::kBoth}});
    v.choice("kind", e.kind,
             {{"jump", DriftKind::kJump}, {"creep", DriftKind::kCreep}, {"magnet", DriftKind::kMagnet}});
    v.vec3("offset_ut", e.offset_ut, -500.0, 500.0);
    v.number("magnitude_ut", e.magnitude_ut, 0.0, 500.0);
    v.number("duration_s", e.duration_s, 0.0, 1e6);
    v.number("gap_s", e.gap_s, 0.0, 1e5);
    v.check(e.time_s.has_value() != e.time_fraction.has_value(),
            "a drift event needs exactly one of time_s and time_fraction");
    v.check(e.offset_ut.has_value() != (e.magnitude_ut > 0.0),
            "a drift event needs exactly one of offset_ut and magnitude_ut (> 0)");
    v.check(e.kind == DriftKind::kJump || e.duration_s > 0.0,
            "creep and magnet drift events need duration_s > 0");
    v.check(e.kind == DriftKind::kJump || e.gap_s == 0.0, "gap_s applies to jump events only");
  });

  v.section("truth", [&] { v.number("rate_hz", s.truth.rate_hz, 0.1, 1000.0); });
}

}  // namespace earmag::sim
