// Tests of the simulator's output: determinism, ordering, and that the
// physics shows what the paper measured (uncalibrated error, interference
// build-up and recovery, unlock alignment, bad-unlock shares, drift).
#include "sim/frames.h"
#include "sim/simulator.h"

#include "earmag/messages.hpp"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <numeric>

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
  const InterferenceParams& ip = scenario.interference;
  const auto msgs = run("interference", 200.0, 2);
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
TEST(Simulator, RadioAddsWidebandNoiseAndAudioASpikeAtTheToneFrequency) {
  Scenario scenario = *preset("interference");
  scenario.head.small_yaw.rate_per_min = 0.0;  // a still head: what varies is interference
  scenario.head.large_yaw.rate_per_min = 0.0;
  scenario.head.wander = WanderParams{0.0, 0.0, 0.0};
  scenario.unlocks.rate_per_min = 0.0;
  scenario.audio.alternating.enabled = false;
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
