// Tests of the simulator's output: determinism, ordering, and that the
// physics shows what the paper measured (uncalibrated error, interference
// build-up and recovery, unlock alignment, bad-unlock shares, drift).
#include "sim/drift.h"
#include "sim/frames.h"
#include "sim/rng.h"
#include "sim/sensor_model.h"
#include "sim/simulator.h"
#include "sim/user_world.h"
#include "sim/vibration.h"

#include "earmag/messages.hpp"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <memory>
#include <numeric>
#include <set>

namespace earmag::sim {
namespace {

std::vector<OutMessage> run(const Scenario& scenario, double duration_s, uint64_t seed = 1, int users = 1) {
  SimOptions o;
  o.seed = seed;
  o.duration_s = duration_s;
  o.users = users;
  auto sim = Simulator::create(scenario, o);
  EXPECT_TRUE(sim.ok()) << (sim ? "" : sim.error().message);
  std::vector<OutMessage> out;
  if (!sim) return out;
  OutMessage m;
  while (sim->next(&m)) out.push_back(m);
  return out;
}

std::vector<OutMessage> run(const std::string& preset_name, double duration_s, uint64_t seed = 1, int users = 1) {
  auto scenario = preset(preset_name);
  EXPECT_TRUE(scenario.ok());
  return run(*scenario, duration_s, seed, users);
}

template <class T>
std::vector<T> decode_all(const std::vector<OutMessage>& msgs, const std::string& topic) {
  std::vector<T> out;
  for (const auto& m : msgs) {
    if (m.topic != topic) continue;
    T v;
    EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), v));
    out.push_back(v);
  }
  return out;
}

double seconds(int64_t ns) { return static_cast<double>(ns - kDefaultStartTimeNs) * 1e-9; }

// Ground truth of one entity, by time.
struct TruthTrack {
  std::vector<msg::GroundTruth> samples;
  const msg::GroundTruth& nearest(int64_t ns) const {
    auto it = std::lower_bound(samples.begin(), samples.end(), ns,
                               [](const msg::GroundTruth& g, int64_t t) { return g.sample_time_ns() < t; });
    if (it == samples.end()) return samples.back();
    if (it != samples.begin() && ns - (it - 1)->sample_time_ns() < it->sample_time_ns() - ns) return *(it - 1);
    return *it;
  }
};
std::map<std::string, TruthTrack> truth_by_entity(const std::vector<OutMessage>& msgs) {
  std::map<std::string, TruthTrack> out;
  for (const auto& g : decode_all<msg::GroundTruth>(msgs, "truth")) out[g.entity_id().to_string()].samples.push_back(g);
  return out;
}

Eigen::Matrix3d rotation(const msg::GroundTruth& g) {
  return Eigen::Quaterniond(g.qw(), g.qx(), g.qy(), g.qz()).normalized().toRotationMatrix();
}

// Tilt-compensated heading of a body-frame field m, tilt from the truth:
// the horizontal field's angle from the projected x axis, towards the left.
double tilt_compensated_heading_deg(const Eigen::Vector3d& m, const Eigen::Matrix3d& body_to_world) {
  const Eigen::Vector3d up = body_to_world.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d f = (Eigen::Vector3d::UnitX() - up.x() * up).normalized();
  const Eigen::Vector3d l = up.cross(f);
  const Eigen::Vector3d h = m - m.dot(up) * up;
  return wrap360(std::atan2(h.dot(l), h.dot(f)) * kRadToDeg);
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); }
double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))];
}

TEST(Simulator, SameSeedGivesIdenticalBytesAndADifferentSeedDoesNot) {
  const auto a = run("adversarial", 90.0, 42, 2);
  const auto b = run("adversarial", 90.0, 42, 2);
  const auto c = run("adversarial", 90.0, 43, 2);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].topic, b[i].topic) << i;
    ASSERT_EQ(a[i].log_time_ns, b[i].log_time_ns) << i;
    ASSERT_EQ(a[i].cdr, b[i].cdr) << i << " " << a[i].topic;
  }
  size_t differing = 0;
  for (size_t i = 0; i < std::min(a.size(), c.size()); ++i) differing += a[i].cdr != c[i].cdr;
  EXPECT_GT(differing, a.size() / 2);
}

TEST(Simulator, MessagesComeInNonDecreasingLogTimeAndStreamsAreConsistent) {
  for (const auto& name : preset_names()) {
    SCOPED_TRACE(name);
    const auto msgs = run(name, 120.0, 3, 2);
    ASSERT_FALSE(msgs.empty());
    for (size_t i = 1; i < msgs.size(); ++i) ASSERT_LE(msgs[i - 1].log_time_ns, msgs[i].log_time_ns) << i;
    // Per device: sample times strictly increase across packets, packets are
    // received after their last sample, sequence numbers increase.
    std::map<std::string, int64_t> last_sample;
    std::map<std::string, int64_t> last_sequence;
    for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag")) {
      ASSERT_EQ(b.samples().size(), 4u);
      const std::string id = b.device_id().to_string();
      for (const auto& s : b.samples()) {
        auto it = last_sample.find(id);
        if (it != last_sample.end()) {
          ASSERT_GT(s.sample_time_ns(), it->second);
        }
        last_sample[id] = s.sample_time_ns();
      }
      EXPECT_GT(b.receive_time_ns(), b.samples().back().sample_time_ns());
      auto it = last_sequence.find(id);
      if (it != last_sequence.end()) {
        ASSERT_GT(static_cast<int64_t>(b.packet_sequence()), it->second);
      }
      last_sequence[id] = b.packet_sequence();
    }
    for (const auto& b : decode_all<msg::ImuBatch>(msgs, "raw/imu")) ASSERT_EQ(b.samples().size(), 5u);
    const auto truth = truth_by_entity(msgs);
    EXPECT_EQ(truth.size(), 6u);  // two users: head, left, right each
    EXPECT_TRUE(truth.count("u1/head") && truth.count("u1/left") && truth.count("u1/right"));
  }
}

TEST(Simulator, RatesAndPacketsAreAsConfigured) {
  const auto msgs = run("static", 60.0);
  const auto mags = decode_all<msg::MagBatch>(msgs, "raw/mag");
  const auto imus = decode_all<msg::ImuBatch>(msgs, "raw/imu");
  EXPECT_EQ(mags.size(), 2u * 60 * 20);   // 80 Hz / 4 per packet, two buds
  EXPECT_EQ(imus.size(), 2u * 60 * 20);   // 100 Hz / 5 per packet
  EXPECT_EQ(decode_all<msg::PhoneState>(msgs, "phone/state").size(), 60u * 20);
  EXPECT_EQ(decode_all<msg::GroundTruth>(msgs, "truth").size(), 3u * 60 * 20);
  const auto& s = mags[0].samples();
  EXPECT_EQ(s[1].sample_time_ns() - s[0].sample_time_ns(), 12500000);
}

// Where in the 50 ms packet period each bud's packets end, over 40 buds:
// bunched within one sample period (12.5 ms) by default, spread over the whole
// period with radio.spread_packet_phase; the samples themselves are the same.
TEST(Simulator, SpreadPacketPhaseSpreadsPacketsOverThePeriodAndKeepsTheSamples) {
  auto scenario = preset("static");
  ASSERT_TRUE(scenario.ok());
  scenario->radio.latency_ms = Range{0.0, 0.0};
  auto phases_ms = [](const std::vector<OutMessage>& msgs) {
    std::vector<double> out;
    std::map<std::string, bool> seen;
    for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag"))
      if (!seen[b.device_id().to_string()]) {
        seen[b.device_id().to_string()] = true;
        out.push_back(static_cast<double>(b.samples().back().sample_time_ns() % 50'000'000) * 1e-6);
      }
    return out;
  };
  auto span_ms = [](std::vector<double> v) {
    // The shortest arc of the 50 ms circle holding every phase.
    std::sort(v.begin(), v.end());
    double widest_gap = v.front() + 50.0 - v.back();
    for (size_t i = 1; i < v.size(); ++i) widest_gap = std::max(widest_gap, v[i] - v[i - 1]);
    return 50.0 - widest_gap;
  };
  const auto bunched = run(*scenario, 5.0, 1, 20);
  scenario->radio.spread_packet_phase = true;
  const auto spread = run(*scenario, 5.0, 1, 20);
  ASSERT_EQ(phases_ms(bunched).size(), 40u);
  EXPECT_LT(span_ms(phases_ms(bunched)), 12.5);
  EXPECT_GT(span_ms(phases_ms(spread)), 30.0);
  std::map<std::string, std::set<int64_t>> a, b;
  for (const auto& m : decode_all<msg::MagBatch>(bunched, "raw/mag"))
    for (const auto& x : m.samples()) a[m.device_id().to_string()].insert(x.sample_time_ns());
  for (const auto& m : decode_all<msg::MagBatch>(spread, "raw/mag"))
    for (const auto& x : m.samples()) b[m.device_id().to_string()].insert(x.sample_time_ns());
  for (const auto& [id, times] : b)
    for (int64_t t : times) ASSERT_TRUE(a[id].count(t)) << id << ": a sample time the default run does not have";
}

TEST(Simulator, AccelerometerReadsGravityAndGyroMatchesTheTruth) {
  const auto msgs = run("large-angles", 120.0, 5);
  const auto truth = truth_by_entity(msgs);
  std::vector<double> accel_norm, gyro_err;
  for (const auto& b : decode_all<msg::ImuBatch>(msgs, "raw/imu")) {
    if (b.device_id() != "u0/left") continue;
    for (const auto& s : b.samples()) {
      accel_norm.push_back(Eigen::Vector3d(s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2()).norm());
      // The rate about world up, from the gyro, against the truth heading's rate.
      const TruthTrack& t = truth.at("u0/left");
      const auto& g0 = t.nearest(s.sample_time_ns() - 25000000);
      const auto& g1 = t.nearest(s.sample_time_ns() + 25000000);
      if (g1.sample_time_ns() - g0.sample_time_ns() != 50000000) continue;
      const Eigen::Matrix3d r = rotation(t.nearest(s.sample_time_ns()));
      const Eigen::Vector3d w_world = r * Eigen::Vector3d(s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps());
      const double truth_rate = -wrap180(g1.heading_deg() - g0.heading_deg()) / 0.05;  // heading is clockwise
      gyro_err.push_back(std::abs(w_world.z() * kRadToDeg - truth_rate));
    }
  }
  EXPECT_NEAR(mean(accel_norm), kStandardGravityMps2, 0.05);
  // Finite differences over 50 ms smear fast moves; the median is the check.
  EXPECT_LT(percentile(gyro_err, 0.5), 1.5);
}

// Paper §V-A, Fig. 8: without calibration the heading is tens of degrees off
// (about 30, between 10 and 45); removing the true offsets and scales brings
// it within a few degrees.
TEST(Simulator, SmallAnglesUncalibratedErrorIsTheFigure8sAndTheOracleIsAccurate) {
  const auto msgs = run("small-angles", 300.0, 11);
  const auto truth = truth_by_entity(msgs);
  std::map<std::string, std::vector<double>> uncal, oracle;
  for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag")) {
    const TruthTrack& track = truth.at(b.device_id().to_string());
    for (const auto& s : b.samples()) {
      const msg::GroundTruth& g = track.nearest(s.sample_time_ns());
      const Eigen::Matrix3d r = rotation(g);
      const Eigen::Vector3d raw(s.x_ut(), s.y_ut(), s.z_ut());
      const Eigen::Vector3d cal((raw.x() - g.offset_x_ut()) / g.scale_x(), (raw.y() - g.offset_y_ut()) / g.scale_y(),
                                (raw.z() - g.offset_z_ut()) / g.scale_z());
      uncal[b.device_id().to_string()].push_back(std::abs(wrap180(tilt_compensated_heading_deg(raw, r) - g.heading_deg())));
      oracle[b.device_id().to_string()].push_back(std::abs(wrap180(tilt_compensated_heading_deg(cal, r) - g.heading_deg())));
    }
  }
  ASSERT_EQ(uncal.size(), 2u);
  for (const auto& [device, errors] : uncal) {
    SCOPED_TRACE(device);
    EXPECT_GT(mean(errors), 20.0);
    EXPECT_LT(mean(errors), 40.0);
    EXPECT_GT(percentile(errors, 0.02), 5.0);
    EXPECT_LT(percentile(errors, 0.98), 55.0);
    EXPECT_LT(mean(oracle.at(device)), 1.5);
    EXPECT_LT(percentile(oracle.at(device), 0.99), 4.0);
  }
}

// Paper §III-B: the offset builds up while streaming and returns gradually
// while the radio keeps sending after the audio stops.
TEST(Simulator, InterferenceOffsetBuildsUpWhileStreamingAndRecoversGradually) {
  auto scenario = *preset("interference");
  // One source (the preset varies players, calls and volume: the next test).
  scenario.interference.players = 1;
  scenario.interference.call_own_offset = false;
  scenario.interference.volume_offset_ut = 0.0;
  scenario.interference.tau_spread = 0.0;
  const InterferenceParams& ip = scenario.interference;
  const auto msgs = run(scenario, 200.0, 2);
  const TruthTrack left = truth_by_entity(msgs).at("u0/left");
  // The preset streams from 20 s for 30 s, then 40 s off, and so on.
  const double start = scenario.audio.alternating.first_on_s, stop = start + 30.0;
  const auto offset_at = [&](double t) {
    const auto& g = left.nearest(kDefaultStartTimeNs + static_cast<int64_t>(t * 1e9));
    return Eigen::Vector3d(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut());
  };
  const Eigen::Vector3d base = offset_at(start - 1.0);
  const auto size_at = [&](double t) { return (offset_at(t) - base).norm(); };
  const double plateau = size_at(stop - 0.05);
  EXPECT_NEAR(plateau, ip.offset_ut, 0.05 * ip.offset_ut);  // about 10 uT (paper Fig. 2a)
  EXPECT_LT(size_at(start + 0.2), 0.3 * plateau);           // not a step
  EXPECT_GT(size_at(start + 3.0), 0.8 * plateau);           // first-order, seconds
  EXPECT_GT(size_at(stop + 1.0), 0.2 * plateau);            // still there a second after the stop
  EXPECT_LT(size_at(stop + ip.radio_tail_s), 0.1 * plateau);  // recovered by the end of the radio tail
  // The flags: audio while the session plays, the radio for its tail too.
  for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag")) {
    const double t = seconds(b.samples().back().sample_time_ns());
    if (t < start - 0.1 || (t > stop + 0.1 && t < stop + ip.radio_tail_s - 0.1)) {
      EXPECT_EQ(b.radio_active(), t >= start) << t;
      EXPECT_EQ(b.audio_active(), false) << t;
    }
    if (t > start + 0.1 && t < stop - 0.1) {
      EXPECT_TRUE(b.radio_active() && b.audio_active()) << t;
      EXPECT_GT(b.audio_volume(), 0.29f);
    }
    if (t > stop + ip.radio_tail_s + 0.1 && t < stop + 39.0) {
      EXPECT_FALSE(b.radio_active()) << t;
    }
  }
}

// Paper §III-B: wideband noise while the radio is active, and a spike at the
// tone frequency while audio plays.
TEST(Simulator, PlayersCallsAndVolumeEachMoveThePlateau) {
  // Paper §III-B: the radio's part changes between music players, calls are
  // another profile, the speaker's part grows with the volume.
  Scenario s = *preset("interference");
  s.audio.alternating.enabled = false;
  s.interference.players = 2;
  s.interference.call_own_offset = true;
  s.interference.volume_offset_ut = 4.0;
  s.interference.tau_spread = 0.0;
  const auto session = [](double start, int player, AudioKind kind, double volume) {
    AudioSession a;
    a.start_s = start;
    a.duration_s = 20;
    a.player = player;
    a.kind = kind;
    a.volume = volume;
    return a;
  };
  s.audio.sessions = {session(20, 0, AudioKind::kMusic, 0.5), session(60, 1, AudioKind::kMusic, 0.5),
                      session(100, 0, AudioKind::kCall, 0.5), session(140, 0, AudioKind::kMusic, 1.0)};
  const auto msgs = run(s, 180.0, 3);
  const TruthTrack left = truth_by_entity(msgs).at("u0/left");
  const auto offset_at = [&](double t) {
    const auto& g = left.nearest(kDefaultStartTimeNs + static_cast<int64_t>(t * 1e9));
    return Eigen::Vector3d(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut());
  };
  const Eigen::Vector3d base = offset_at(15.0);
  const Eigen::Vector3d music0 = offset_at(38.0) - base, music1 = offset_at(78.0) - base,
                        call = offset_at(118.0) - base, loud0 = offset_at(158.0) - base;
  EXPECT_GT((music0 - music1).norm(), 3.0) << "another player, another vector";
  EXPECT_GT((music0 - call).norm(), 3.0) << "a call, another vector";
  EXPECT_NEAR((loud0 - music0).norm(), 4.0 * 0.5, 0.2) << "the speaker's part: 4 uT per unit volume, +0.5";
}

TEST(Simulator, TransientShapesKeepThePlateau) {
  // The shapes the estimator does not model still settle at the same plateau.
  for (auto shape : {InterferenceParams::Transient::kTwoTimeConstants, InterferenceParams::Transient::kOvershoot}) {
    Scenario s = *preset("interference");
    s.interference.players = 1;
    s.interference.call_own_offset = false;
    s.interference.volume_offset_ut = 0.0;
    s.interference.tau_spread = 0.0;
    s.interference.transient = shape;
    s.audio.alternating.enabled = false;
    AudioSession a;
    a.start_s = 20;
    a.duration_s = 60;
    s.audio.sessions = {a};
    const auto msgs = run(s, 100.0, 4);
    const TruthTrack left = truth_by_entity(msgs).at("u0/left");
    const auto size_at = [&](double t) {
      const auto& g = left.nearest(kDefaultStartTimeNs + static_cast<int64_t>(t * 1e9));
      const auto& b = left.nearest(kDefaultStartTimeNs + static_cast<int64_t>(15e9));
      return (Eigen::Vector3d(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut()) -
              Eigen::Vector3d(b.offset_x_ut(), b.offset_y_ut(), b.offset_z_ut()))
          .norm();
    };
    EXPECT_NEAR(size_at(79.0), s.interference.offset_ut, 0.05 * s.interference.offset_ut);
    if (shape == InterferenceParams::Transient::kOvershoot)
      EXPECT_GT(size_at(26.0), 1.03 * size_at(79.0)) << "an overshoot rises above its plateau (+5 % at 4 tau)";
    else
      EXPECT_LT(size_at(26.0), 0.9 * size_at(79.0)) << "the slow part is still building after 6 s";
  }
}

TEST(Simulator, RadioAddsWidebandNoiseAndAudioASpikeAtTheToneFrequency) {
  Scenario scenario = *preset("interference");
  scenario.head.small_yaw.rate_per_min = 0.0;  // a still head: what varies is interference
  scenario.head.large_yaw.rate_per_min = 0.0;
  scenario.head.wander = WanderParams{0.0, 0.0, 0.0};
  scenario.unlocks.rate_per_min = 0.0;
  scenario.audio.alternating.enabled = false;
  scenario.buds.mag_latency_ms = Range{0.0, 0.0};  // the spectra as measured, not shifted by a lag
  const double start = 20.0, stop = 50.0;
  scenario.audio.sessions = {AudioSession{start, stop - start, AudioKind::kMusic, 1.0, 20.0}};
  const auto msgs = run(scenario, 70.0);
  std::vector<Eigen::Vector3d> quiet, playing, tail;  // the left bud's samples, 80 Hz
  for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag")) {
    if (b.device_id() != "u0/left") continue;
    for (const auto& s : b.samples()) {
      const double t = seconds(s.sample_time_ns());
      const Eigen::Vector3d v(s.x_ut(), s.y_ut(), s.z_ut());
      if (t >= 5.0 && t < 15.0) quiet.push_back(v);
      if (t >= 35.0 && t < 45.0) playing.push_back(v);  // offset at its plateau
      if (t >= stop + 0.5 && t < stop + 5.0) tail.push_back(v);  // radio on, audio off
    }
  }
  // Noise from first differences (blind to the slow offset), x axis.
  const auto noise_x = [](const std::vector<Eigen::Vector3d>& v) {
    double ss = 0.0;
    for (size_t i = 1; i < v.size(); ++i) ss += std::pow(v[i].x() - v[i - 1].x(), 2);
    return std::sqrt(ss / static_cast<double>(v.size() - 1) / 2.0);
  };
  // Amplitude of the 20 Hz component of the field vector.
  const auto tone = [](const std::vector<Eigen::Vector3d>& v) {
    double power = 0.0;
    for (int axis = 0; axis < 3; ++axis) {
      std::complex<double> acc = 0.0;
      for (size_t i = 0; i < v.size(); ++i)
        acc += v[i][axis] * std::polar(1.0, -2.0 * M_PI * 20.0 * static_cast<double>(i) / 80.0);
      power += std::pow(2.0 * std::abs(acc) / static_cast<double>(v.size()), 2);
    }
    return std::sqrt(power);
  };
  const InterferenceParams& ip = scenario.interference;
  const double expected_wide = std::hypot(scenario.mag.noise_xy_ut, ip.wideband_noise_ut);
  EXPECT_NEAR(noise_x(quiet), scenario.mag.noise_xy_ut, 0.05);
  EXPECT_NEAR(noise_x(tail), expected_wide, 0.08);
  EXPECT_LT(tone(quiet), 0.1);
  EXPECT_NEAR(tone(playing), ip.tone_ut, 0.15);  // full volume: the whole tone amplitude
  EXPECT_LT(tone(tail), 0.15);
}

// Paper §IV-A: at an ordinary unlock the phone's heading is the head's, up to
// the alignment error (N(0, 2 deg)) and the phone's noise.
TEST(Simulator, UnlockPhoneHeadingsTrackTheHeadHeading) {
  const auto msgs = run("large-angles", 1200.0, 9);
  const TruthTrack head = truth_by_entity(msgs).at("u0/head");
  const auto states = decode_all<msg::PhoneState>(msgs, "phone/state");
  std::vector<double> errors;
  for (const auto& e : decode_all<msg::PhoneEvent>(msgs, "phone/event")) {
    if (e.kind() != msg::PHONE_UNLOCK) continue;
    std::vector<double> d;
    for (const auto& s : states) {
      const int64_t dt = s.sample_time_ns() - e.sample_time_ns();
      if (dt >= 0 && dt < 300000000) {
        EXPECT_TRUE(s.screen_on());
        EXPECT_FALSE(s.locked());
        d.push_back(wrap180(s.heading_deg() - head.nearest(e.sample_time_ns()).heading_deg()));
        const double b = Eigen::Vector3d(s.field_x_ut(), s.field_y_ut(), s.field_z_ut()).norm();
        EXPECT_NEAR(b, 49.3, 2.0);  // WMM2025 total intensity at Cambridge
        EXPECT_GT(s.gravity_y_mps2(), std::abs(s.gravity_x_mps2()));  // portrait
      }
    }
    ASSERT_FALSE(d.empty());
    errors.push_back(mean(d));
  }
  ASSERT_GE(errors.size(), 30u);
  double ss = 0.0;
  for (double x : errors) {
    EXPECT_LT(std::abs(x), 4.0 * 2.0 + 1.0);
    ss += x * x;
  }
  const double rms = std::sqrt(ss / static_cast<double>(errors.size()));
  EXPECT_GT(rms, 1.0);
  EXPECT_LT(rms, 3.2);
}

// The adversarial preset's bad unlocks, recognised from the data as the
// reference checks would see them, occur at the configured shares.
TEST(Simulator, AdversarialBadUnlocksOccurAtTheConfiguredShares) {
  const Scenario scenario = *preset("adversarial");
  const UnlockParams& u = scenario.unlocks;
  SimOptions o;
  o.seed = 4;
  o.duration_s = 3600.0;
  auto sim = Simulator::create(scenario, o);
  ASSERT_TRUE(sim.ok());
  std::vector<OutMessage> msgs;
  for (OutMessage m; sim->next(&m);) msgs.push_back(m);
  const std::vector<UnlockTruth> answers = sim->unlock_truth();
  const TruthTrack head = truth_by_entity(msgs).at("u0/head");
  const auto states = decode_all<msg::PhoneState>(msgs, "phone/state");
  size_t n = 0, landscape = 0, anomaly = 0, turning = 0, state_i = 0;
  for (const auto& e : decode_all<msg::PhoneEvent>(msgs, "phone/event")) {
    if (e.kind() != msg::PHONE_UNLOCK) continue;
    ++n;
    while (state_i < states.size() && states[state_i].sample_time_ns() < e.sample_time_ns()) ++state_i;
    ASSERT_LT(state_i, states.size());
    const msg::PhoneState& s = states[state_i];
    const double b = Eigen::Vector3d(s.field_x_ut(), s.field_y_ut(), s.field_z_ut()).norm();
    const bool is_landscape = std::abs(s.gravity_x_mps2()) > std::abs(s.gravity_y_mps2());
    const bool is_anomaly = b > 1.25 * 49.3;
    double max_rate = 0.0;
    for (int k = -10; k < 10; ++k) {
      const int64_t t = e.sample_time_ns() + k * 50000000;
      max_rate = std::max(max_rate, std::abs(wrap180(head.nearest(t + 50000000).heading_deg() -
                                                     head.nearest(t).heading_deg())) / 0.05);
    }
    const bool is_turning = max_rate > 60.0;  // deg/s within +-0.5 s
    landscape += is_landscape;
    anomaly += is_anomaly;
    turning += is_turning;
    EXPECT_LE(is_landscape + is_anomaly + is_turning, 1);
    // The answer key agrees with what the data shows.
    ASSERT_LT(n - 1, answers.size());
    const UnlockTruth& a = answers[n - 1];
    EXPECT_EQ(a.time_ns, e.sample_time_ns());
    const UnlockKind seen = is_landscape ? UnlockKind::kLandscape
                            : is_anomaly ? UnlockKind::kAnomaly
                            : is_turning ? UnlockKind::kHeadTurn
                                         : UnlockKind::kNormal;
    EXPECT_EQ(a.kind, seen) << seconds(a.time_ns);
  }
  EXPECT_EQ(answers.size(), n);
  ASSERT_GT(n, 150u);  // 3 a minute for an hour
  const double tolerance = 1.0 / static_cast<double>(n) + 1e-9;
  EXPECT_NEAR(static_cast<double>(landscape) / static_cast<double>(n), u.landscape_share, tolerance);
  EXPECT_NEAR(static_cast<double>(anomaly) / static_cast<double>(n), u.anomaly_share, tolerance);
  EXPECT_NEAR(static_cast<double>(turning) / static_cast<double>(n), u.head_turn_share, tolerance);
}

// Calibration drift: the buds go into the case (no packets) and come back
// with a new offset; the right bud creeps; the left meets a magnet and
// recovers. Audio is off so that the truth offsets change by drift alone.
TEST(Simulator, AdversarialDriftJumpsCreepsAndComesBack) {
  Scenario scenario = *preset("adversarial");
  scenario.audio.alternating.enabled = false;
  const double duration = 600.0;
  const auto msgs = run(scenario, duration, 6);
  const auto truth = truth_by_entity(msgs);
  const auto offset = [&](const std::string& id, double t) {
    const auto& g = truth.at(id).nearest(kDefaultStartTimeNs + static_cast<int64_t>(t * 1e9));
    return Eigen::Vector3d(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut());
  };
  const double jump = 0.35 * duration;
  for (const auto& b : decode_all<msg::MagBatch>(msgs, "raw/mag")) {  // in the case for 20 s
    const double t = seconds(b.samples().front().sample_time_ns());
    EXPECT_FALSE(t > jump - 19.9 && t < jump - 0.1) << t;
  }
  for (const auto& g : decode_all<msg::GroundTruth>(msgs, "truth")) {
    const double t = seconds(g.sample_time_ns());
    if (g.entity_id() != "u0/head") {
      EXPECT_FALSE(t > jump - 19.9 && t < jump - 0.1) << t;
    }
  }
  for (const char* id : {"u0/left", "u0/right"})
    EXPECT_NEAR((offset(id, jump + 0.5) - offset(id, jump - 20.5)).norm(), 25.0, 0.01) << id;

  const double creep = 0.55 * duration;
  EXPECT_NEAR((offset("u0/right", creep + 30.0) - offset("u0/right", creep)).norm(), 6.0, 0.01);
  EXPECT_NEAR((offset("u0/right", creep + 90.0) - offset("u0/right", creep)).norm(), 12.0, 0.01);
  EXPECT_NEAR((offset("u0/left", creep + 90.0) - offset("u0/left", creep)).norm(), 0.0, 0.01);

  const double magnet = 0.75 * duration;
  const Eigen::Vector3d before = offset("u0/left", magnet - 0.5);
  EXPECT_NEAR((offset("u0/left", magnet + 0.5) - before).norm(), 30.0, 0.01);
  EXPECT_NEAR((offset("u0/left", magnet + 40.5) - before).norm(), 0.0, 0.01);
}

// ------------------------------------------------ latency and vibration

// Sensors that add nothing random or rounded, and a world without
// interference or drift, so a sample is exactly the model's value.
Scenario noiseless(Scenario s) {
  s.mag.noise_xy_ut = 0.0;
  s.mag.noise_z_ut = 0.0;
  s.mag.lsb_ut = 0.0;
  s.imu.gyro_noise_density_dps_rthz = 0.0;
  s.imu.accel_noise_density_ug_rthz = 0.0;
  s.imu.gyro_lsb_dps = 0.0;
  s.imu.accel_lsb_mg = 0.0;
  s.audio.alternating.enabled = false;
  s.audio.sessions.clear();
  s.drift.clear();
  return s;
}

// WMM2025 at Cambridge, north-west-up (the simulator's default place).
const Eigen::Vector3d kCambridgeFieldUt(19.17, 0.0, -45.43);

int64_t stamp_ns(double t_s) { return kDefaultStartTimeNs + std::llround(t_s * 1e9); }
Eigen::Vector3d mag_of(const msg::MagSample& m) { return Eigen::Vector3d(m.x_ut(), m.y_ut(), m.z_ut()); }
Eigen::Vector3d accel_of(const msg::ImuSample& m) {
  return Eigen::Vector3d(m.accel_x_mps2(), m.accel_y_mps2(), m.accel_z_mps2());
}
Eigen::Vector3d gyro_of(const msg::ImuSample& m) {
  return Eigen::Vector3d(m.gyro_x_radps(), m.gyro_y_radps(), m.gyro_z_radps());
}

// What the left bud's magnetometer reads, noise-free, when the head is where it is at t_s.
Eigen::Vector3d left_field_model_ut(const UserWorld& u, double t_s) {
  const BudSensor& bud = *u.buds[0];
  const Eigen::Matrix3d r = bud.bud_to_world(u.head->pose(t_s));
  return bud.spec().gain * (r.transpose() * kCambridgeFieldUt) + bud.spec().hard_iron_ut;
}

// A magnetometer 20 ms late: the sample stamped t is the field of the pose
// at t - 20 ms (at 0 before 20 ms); with no latency it is the pose at t.
TEST(SensorModel, TheMagnetometerSampleStampedTMeasuredTheFieldAtTMinusItsLatency) {
  Scenario s = noiseless(*preset("large-angles"));  // yaw moves of up to 180 deg in about a second
  const double duration = 300.0;
  s.buds.mag_latency_ms = Range{20.0, 20.0};
  const auto late = build_user(s, 3, 0, duration, kCambridgeFieldUt);
  s.buds.mag_latency_ms = Range{0.0, 0.0};
  const auto prompt = build_user(s, 3, 0, duration, kCambridgeFieldUt);
  ASSERT_NEAR(late->buds[0]->spec().mag_latency_s, 0.020, 1e-15);
  ASSERT_EQ(prompt->buds[0]->spec().mag_latency_s, 0.0);
  EXPECT_EQ(late->buds[0]->spec().hard_iron_ut, prompt->buds[0]->spec().hard_iron_ut);  // the same buds

  Rng noise(1, "test/mag-noise");
  double late_error = 0.0, prompt_error = 0.0, lag_shows = 0.0, fastest_degps = 0.0;
  for (int n = 0; n < static_cast<int>(duration * 80.0); ++n) {
    const double t = n / 80.0;
    const msg::MagSample m = late->buds[0]->mag_sample(t, stamp_ns(t), noise);
    ASSERT_EQ(m.sample_time_ns(), stamp_ns(t));  // the stamp is kept
    const Eigen::Vector3d v = mag_of(m);
    late_error = std::max(late_error, (v - left_field_model_ut(*late, std::max(0.0, t - 0.020))).norm());
    lag_shows = std::max(lag_shows, (v - left_field_model_ut(*late, t)).norm());
    const Eigen::Vector3d p = mag_of(prompt->buds[0]->mag_sample(t, stamp_ns(t), noise));
    prompt_error = std::max(prompt_error, (p - left_field_model_ut(*prompt, t)).norm());
    fastest_degps = std::max(fastest_degps, late->head->pose(t).rate_body_radps.norm() * kRadToDeg);
  }
  EXPECT_LT(late_error, 1e-3);    // float rounding of ~80 uT only
  EXPECT_LT(prompt_error, 1e-3);  // L = 0: the behaviour before the latency existed
  // The head turned fast enough for 20 ms to matter: at 100 deg/s the
  // horizontal field (19 uT) turns 2 deg, about 0.7 uT, in 20 ms.
  ASSERT_GT(fastest_degps, 100.0);
  EXPECT_GT(lag_shows, 0.4);
}

// The latency is the last draw of a bud: a seed's mounting, hard iron, gains
// and gyro bias are those of the draws before it existed, taken here in
// their order, and whatever the latency range.
TEST(SensorModel, TheLatencyIsDrawnAfterEveryOlderBudPropertySoASeedKeepsItsBuds) {
  const Scenario s{};  // defaults: latency 0-20 ms
  const BudSide& side = s.buds.left;
  Rng rng(11, "u0/left/spec");
  const BudSpec spec = draw_bud_spec(s.buds, side, s.interference, s.imu, rng);

  Rng old(11, "u0/left/spec");
  const double roll = old.uniform(side.roll_deg.min, side.roll_deg.max);
  const double pitch = old.uniform(side.pitch_deg.min, side.pitch_deg.max);
  const double yaw = old.uniform(side.yaw_deg.min, side.yaw_deg.max);
  const Eigen::Vector3d direction = random_unit_vector(old);
  const double size = old.uniform(s.buds.hard_iron_ut.min, s.buds.hard_iron_ut.max);
  const double sx = 1.0 + old.uniform(-s.buds.scale_tolerance, s.buds.scale_tolerance);
  const double ry = 1.0 + old.uniform(-s.buds.scale_ratio_max, s.buds.scale_ratio_max);
  const double rz = 1.0 + old.uniform(-s.buds.scale_ratio_max, s.buds.scale_ratio_max);
  for (int k = 0; k < 6; ++k) old.uniform();  // the cross-axis terms
  const Eigen::Vector3d radio_direction = random_unit_vector(old);
  const Eigen::Vector3d tone_direction = random_unit_vector(old);
  const double tone_phase = old.uniform(0.0, 2.0 * M_PI);
  Eigen::Vector3d bias;
  for (int i = 0; i < 3; ++i) bias[i] = old.normal(s.imu.gyro_bias_dps) * kDegToRad;

  EXPECT_EQ(spec.mount, rotation_hpr(yaw, pitch, roll));
  EXPECT_EQ(spec.hard_iron_ut, Eigen::Vector3d(size * direction));
  EXPECT_EQ(spec.scale, Eigen::Vector3d(sx, sx * ry, sx * rz));
  EXPECT_EQ(spec.radio_offset_ut, Eigen::Vector3d(s.interference.offset_ut * radio_direction));
  EXPECT_EQ(spec.tone_direction, tone_direction);
  EXPECT_EQ(spec.tone_phase_rad, tone_phase);
  EXPECT_EQ(spec.gyro_bias_radps, bias);
  // ... and the latency is the draw after them.
  EXPECT_EQ(spec.mag_latency_s, old.uniform(s.buds.mag_latency_ms.min, s.buds.mag_latency_ms.max) * 1e-3);
  EXPECT_GT(spec.mag_latency_s, 0.0);
  EXPECT_LT(spec.mag_latency_s, 0.020);

  // A different latency range changes the latency only.
  BudParams fixed = s.buds;
  fixed.mag_latency_ms = Range{0.0, 0.0};
  Rng again(11, "u0/left/spec");
  const BudSpec zero = draw_bud_spec(fixed, fixed.left, s.interference, s.imu, again);
  EXPECT_EQ(zero.mag_latency_s, 0.0);
  EXPECT_EQ(zero.mount, spec.mount);
  EXPECT_EQ(zero.hard_iron_ut, spec.hard_iron_ut);
  EXPECT_EQ(zero.scale, spec.scale);
  EXPECT_EQ(zero.gain, spec.gain);
  EXPECT_EQ(zero.gyro_bias_radps, spec.gyro_bias_radps);
}

// During an episode the accelerometer's deviation from the same run without
// vibration has the configured RMS, the gyro's too; outside episodes both
// are exactly zero, and the magnetometer never changes. Both buds share the
// vehicle's part; only their own noise (noise_share of the power each) differs.
TEST(SensorModel, VibrationShakesTheImuAtItsRmsDuringEpisodesAndNowhereElse) {
  const Scenario calm = noiseless(*preset("wild-indoor"));  // walking: vibration comes on top of the gait
  Scenario shaky = calm;
  VibrationParams& v = shaky.vibration;
  v.episodes_per_hour = Range{20.0, 20.0};
  v.duration_s = Range{60.0, 60.0};
  v.rms_mps2 = Range{2.0, 2.0};
  v.sway_mps2 = Range{0.0, 0.0};  // sway is not part of rms_mps2
  v.gyro_rms_radps = Range{0.04, 0.04};
  ASSERT_TRUE(validate(shaky).ok()) << validate(shaky).message();
  const double duration = 2400.0;
  const auto still = build_user(calm, 5, 0, duration, kCambridgeFieldUt);
  const auto shaken = build_user(shaky, 5, 0, duration, kCambridgeFieldUt);
  EXPECT_TRUE(still->vibration->episodes().empty());
  const auto& episodes = shaken->vibration->episodes();
  ASSERT_GE(episodes.size(), 3u);  // about 10 expected: a 60 s ride after a mean gap of 180 s
  EXPECT_EQ(still->buds[1]->spec().hard_iron_ut, shaken->buds[1]->spec().hard_iron_ut);

  std::vector<double> accel_ss(episodes.size(), 0.0), accel_n(episodes.size(), 0.0);
  double gyro_ss = 0.0, apart_ss = 0.0, steady_n = 0.0, outside_max = 0.0;
  size_t mag_changed = 0;
  Rng imu_a(1, "test/imu-noise"), imu_b(1, "test/imu-noise"), mag_a(1, "test/mag-noise"), mag_b(1, "test/mag-noise");
  size_t e = 0;
  for (int64_t k = 0; k < static_cast<int64_t>(duration * 100.0); ++k) {
    const double t = static_cast<double>(k) * 0.01;
    while (e < episodes.size() && t >= episodes[e].stop_s) ++e;
    const bool inside = e < episodes.size() && t >= episodes[e].start_s;
    const bool steady =
        inside && t >= episodes[e].start_s + kVibrationFadeS && t < episodes[e].stop_s - kVibrationFadeS;
    const HeadPose pose = shaken->head->pose(t);
    Eigen::Vector3d world[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    for (size_t b = 0; b < 2; ++b) {
      const msg::ImuSample x = still->buds[b]->imu_sample(t, stamp_ns(t), imu_a);
      const msg::ImuSample y = shaken->buds[b]->imu_sample(t, stamp_ns(t), imu_b);
      const Eigen::Vector3d da = accel_of(y) - accel_of(x);
      const Eigen::Vector3d dg = gyro_of(y) - gyro_of(x);
      if (!inside) outside_max = std::max({outside_max, da.norm(), dg.norm()});
      world[b] = shaken->buds[b]->bud_to_world(pose) * da;
      if (steady && b == 0) {
        accel_ss[e] += da.squaredNorm();
        accel_n[e] += 1.0;
        gyro_ss += dg.squaredNorm();
        steady_n += 1.0;
      }
      if (k % 5 == 0) {
        const double tm = static_cast<double>(k / 5) / 20.0;  // a 20 Hz subset of the magnetometer
        mag_changed += mag_of(still->buds[b]->mag_sample(tm, stamp_ns(tm), mag_a)) !=
                       mag_of(shaken->buds[b]->mag_sample(tm, stamp_ns(tm), mag_b));
      }
    }
    if (steady) apart_ss += (world[0] - world[1]).squaredNorm();
  }
  EXPECT_EQ(outside_max, 0.0);
  EXPECT_EQ(mag_changed, 0u);
  size_t checked = 0;
  for (size_t i = 0; i < episodes.size(); ++i) {
    if (accel_n[i] < 30.0 * 100.0) continue;  // cut short by the end of the run
    SCOPED_TRACE(i);
    ++checked;
    EXPECT_NEAR(std::sqrt(accel_ss[i] / accel_n[i]), 2.0, 0.2 * 2.0);
  }
  EXPECT_GE(checked, 2u);
  ASSERT_GT(steady_n, 0.0);
  EXPECT_NEAR(std::sqrt(gyro_ss / steady_n), 0.04, 0.2 * 0.04);
  const double apart_expected = 2.0 * v.noise_share * 2.0 * 2.0;
  EXPECT_NEAR(apart_ss / steady_n, apart_expected, 0.25 * apart_expected);
}

// Through the whole simulator: switching vibration on changes IMU packets
// during episodes and not one byte of anything else (its own random streams).
TEST(Simulator, VibrationChangesImuSamplesInEpisodesAndNothingElse) {
  Scenario shaky = *preset("commute");
  shaky.vibration.episodes_per_hour = Range{120.0, 120.0};  // a 20 s ride after a mean gap of 30 s
  shaky.vibration.duration_s = Range{20.0, 20.0};
  const double duration = 240.0;
  const auto calm_msgs = run("wild-outdoor", duration, 8);
  const auto shaky_msgs = run(shaky, duration, 8);
  // The same timeline the simulator drew: it depends on scenario, seed, user and duration only.
  const auto world = build_user(shaky, 8, 0, duration, kCambridgeFieldUt);
  const auto& episodes = world->vibration->episodes();
  ASSERT_FALSE(episodes.empty());
  const auto within = [&](double t, double margin_s) {
    for (const auto& e : episodes)
      if (t >= e.start_s + margin_s && t < e.stop_s - margin_s) return true;
    return false;
  };
  ASSERT_EQ(calm_msgs.size(), shaky_msgs.size());
  size_t changed = 0, steady = 0;
  for (size_t i = 0; i < calm_msgs.size(); ++i) {
    const OutMessage& a = calm_msgs[i];
    const OutMessage& b = shaky_msgs[i];
    ASSERT_EQ(a.topic, b.topic) << i;
    ASSERT_EQ(a.log_time_ns, b.log_time_ns) << i;
    if (a.topic != "raw/imu") {
      if (a.topic == "raw/mag") {
        // The field values exactly; the stamps to the nanosecond's rounding
        // (the sample clock's double arithmetic may round a stamp differently).
        msg::MagBatch x, y;
        ASSERT_TRUE(sdk::cdr_decode(a.cdr.data(), a.cdr.size(), x));
        ASSERT_TRUE(sdk::cdr_decode(b.cdr.data(), b.cdr.size(), y));
        ASSERT_EQ(x.samples().size(), y.samples().size()) << i;
        for (size_t j = 0; j < x.samples().size(); ++j) {
          const auto& p = x.samples()[j];
          const auto& q = y.samples()[j];
          ASSERT_EQ(p.x_ut(), q.x_ut()) << i;
          ASSERT_EQ(p.y_ut(), q.y_ut()) << i;
          ASSERT_EQ(p.z_ut(), q.z_ut()) << i;
          ASSERT_LE(std::llabs(p.sample_time_ns() - q.sample_time_ns()), 1000) << i;
        }
        continue;
      }
      ASSERT_EQ(a.cdr, b.cdr) << i << " " << a.topic;
      continue;
    }
    msg::ImuBatch x, y;
    ASSERT_TRUE(sdk::cdr_decode(a.cdr.data(), a.cdr.size(), x));
    ASSERT_TRUE(sdk::cdr_decode(b.cdr.data(), b.cdr.size(), y));
    ASSERT_EQ(x.samples().size(), y.samples().size());
    for (size_t j = 0; j < x.samples().size(); ++j) {
      const double t = seconds(x.samples()[j].sample_time_ns());
      const bool differs = accel_of(x.samples()[j]) != accel_of(y.samples()[j]) ||
                           gyro_of(x.samples()[j]) != gyro_of(y.samples()[j]);
      changed += differs;
      if (differs) {
        EXPECT_TRUE(within(t, 0.0)) << t;  // never outside an episode
      }
      if (within(t, kVibrationFadeS)) {
        ++steady;
        EXPECT_TRUE(differs) << t;  // always once it shakes fully
      }
    }
  }
  EXPECT_GT(steady, 0u);
  EXPECT_GE(changed, steady);
}

TEST(Simulator, RejectsBadOptions) {
  const Scenario s = *preset("static");
  SimOptions o;
  o.duration_s = 0.0;
  EXPECT_FALSE(Simulator::create(s, o).ok());
  o = SimOptions{};
  o.users = 0;
  EXPECT_FALSE(Simulator::create(s, o).ok());
  o = SimOptions{};
  o.decimal_year = 2040.0;  // outside WMM2025
  auto r = Simulator::create(s, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("sim:"), std::string::npos);
}

}  // namespace
}  // namespace earmag::sim
