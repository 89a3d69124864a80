// interference_fit: the edge fit on synthetic windows (exact answers), the
// stage's bad-input rejections, and the stage on the simulator's buds
// against the simulator's own interference.
#include "interference_fit_stage.h"
#include "interference_state_file.h"

#include "earmag/domain/interference_edge_fit.h"
#include "sim/simulator.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

namespace earmag::interference {
namespace {

// A window of an edge at 8 s (then 10 s of transient): the head turning about a tilted axis at rate
// w, a hard iron h, the Earth's field e0, the offset o building (or
// returning) with tau, white noise.
domain::EdgeWindow synthetic_edge(bool on, const Eigen::Vector3d& o, double tau, double turn_radps, double noise_ut,
                                  uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_ut);
  domain::EdgeWindow w;
  w.edge_s = 8.0;
  w.audio_on = on;
  w.level_before = on ? 0.0 : 1.0;
  const Eigen::Vector3d h(25.0, -40.0, 12.0), e0(18.0, 3.0, -45.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.3, 1.0).normalized();
  for (int i = 0; i <= 1800; ++i) {  // 18 s at 100 Hz gyro
    const double t = i * 0.01;
    w.add_gyro(t, axis * turn_radps);
  }
  for (int i = 0; i < 1440; ++i) {  // 18 s at 80 Hz
    const double t = i / 80.0;
    // A world-fixed vector seen from a body turning at +w about axis turns by -w t.
    const Eigen::Vector3d e = Eigen::AngleAxisd(-turn_radps * t, axis) * e0;
    double x = w.level_before;
    if (t >= w.edge_s) {
      const double decay = std::exp(-(t - w.edge_s) / tau);
      x = on ? 1.0 - decay : decay;
    }
    w.add_mag(t, h + e + x * o + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  }
  return w;
}

TEST(EdgeFit, RecoversOffsetAndTimeConstantWhileTheHeadTurns) {
  const Eigen::Vector3d o(6.0, -7.0, 3.0);
  for (bool on : {true, false}) {
    for (double tau : {0.7, 1.5, 4.0}) {
      const domain::EdgeFit f = domain::fit_edge(synthetic_edge(on, o, tau, 0.5, 0.3, 7));
      ASSERT_TRUE(f.ok) << f.why;
      EXPECT_LT((f.offset_ut - o).norm(), 0.3) << "on " << on << " tau " << tau << " bias " << f.gyro_bias_radps.transpose() << " o " << f.offset_ut.transpose() << " fit tau " << f.tau_s;
      EXPECT_NEAR(f.tau_s, tau, 0.12 * tau) << "on " << on;
      EXPECT_LT(f.rms_ut, 0.4);
      EXPECT_NEAR(f.rotation_deg, 180.0, 1.0);  // 516 deg about one axis: the net turn peaked at 180
    }
  }
}

TEST(EdgeFit, HeadStillSplitsNothingButTheOffset) {
  const Eigen::Vector3d o(-9.0, 2.0, 1.0);
  const domain::EdgeFit f = domain::fit_edge(synthetic_edge(true, o, 1.5, 0.0, 0.3, 3));
  ASSERT_TRUE(f.ok) << f.why;
  EXPECT_LT((f.offset_ut - o).norm(), 0.3);
}

TEST(EdgeFit, WithoutTheGyroTheTurnIsNotInterference) {
  // Ignoring the rotation, the turning Earth field would be read as an offset.
  domain::EdgeWindow w = synthetic_edge(true, Eigen::Vector3d(5, 0, 0), 1.5, 0.5, 0.3, 5);
  for (auto& g : w.gyro_radps) g.setZero();
  const domain::EdgeFit f = domain::fit_edge(w);
  EXPECT_TRUE(!f.ok || f.rms_ut > 2.5) << "a model without the rotation must not fit";
}

TEST(EdgeFit, RefusesWindowsItCannotJudge) {
  domain::EdgeWindow w = synthetic_edge(true, Eigen::Vector3d(5, 0, 0), 1.5, 0.2, 0.3, 1);
  domain::EdgeWindow no_gyro = w;
  no_gyro.gyro_t_s.clear();
  no_gyro.gyro_radps.clear();
  EXPECT_FALSE(domain::fit_edge(no_gyro).ok);
  domain::EdgeWindow gap = w;  // the gyro silent for a second in the middle
  for (size_t i = 0; i < gap.gyro_t_s.size(); ++i)
    if (gap.gyro_t_s[i] > 5.0 && gap.gyro_t_s[i] < 6.0) gap.gyro_t_s[i] = 5.0;
  std::vector<double> t;
  std::vector<Eigen::Vector3d> g;
  for (size_t i = 0; i < gap.gyro_t_s.size(); ++i)
    if (!(gap.gyro_t_s[i] == 5.0)) t.push_back(gap.gyro_t_s[i]), g.push_back(gap.gyro_radps[i]);
  gap.gyro_t_s = t;
  gap.gyro_radps = g;
  EXPECT_FALSE(domain::fit_edge(gap).ok);
  domain::EdgeWindow short_before = w;  // nothing before the edge
  short_before.edge_s = 0.05;
  EXPECT_FALSE(domain::fit_edge(short_before).ok);
}

// ------------------------------------------------------------------ stage

msg::MagBatch mag_batch(const std::string& id, int64_t t0, bool audio, float volume, float x = 20.0f) {
  msg::MagBatch b;
  b.device_id(id);
  b.user_id(id.substr(0, id.find('/')));
  b.audio_active(audio);
  b.radio_active(audio);
  b.audio_volume(volume);
  for (int i = 0; i < 4; ++i) {
    msg::MagSample s;
    s.sample_time_ns(t0 + i * 12'500'000LL);
    s.x_ut(x);
    s.y_ut(-5.0f);
    s.z_ut(-40.0f);
    b.samples().push_back(s);
  }
  return b;
}

struct Counted {
  std::map<std::string, int> n;
  InterferenceFitStage::Reject fn() {
    return [this](const char* r) { ++n[r]; };
  }
};

constexpr int64_t kNow = 1'800'000'000'000'000'000LL;

TEST(InterferenceFitStage, BadInputIsCountedNeverUsed) {
  Counted c;
  InterferenceFitStage stage(StageOptions{}, c.fn());
  stage.on_mag(mag_batch("nobody", kNow, false, 0), kNow);
  EXPECT_EQ(c.n["bad_device_id"], 1);
  stage.on_mag(mag_batch("u/left", kNow, true, 1.7f), kNow);
  EXPECT_EQ(c.n["mag_volume_out_of_range"], 1);
  stage.on_mag(mag_batch("u/left", kNow + 100'000'000, true, std::nanf("")), kNow);
  EXPECT_EQ(c.n["mag_volume_out_of_range"], 2);
  stage.on_mag(mag_batch("u/left", kNow + 200'000'000, true, 0.5f, std::nanf("")), kNow);
  EXPECT_EQ(c.n["mag_not_finite"], 4);
  stage.on_mag(mag_batch("u/left", kNow - 1'000'000'000, true, 0.5f), kNow);
  EXPECT_EQ(c.n["mag_time_backwards"], 4);
  stage.on_mag(mag_batch("u/left", kNow + 3'600'000'000'000LL, true, 0.5f), kNow);
  EXPECT_EQ(c.n["mag_time_implausible"], 4);
  stage.on_mag(mag_batch("u/left", kNow + 300'000'000, true, 0.5f, 5000.0f), kNow);
  EXPECT_EQ(c.n["mag_out_of_range"], 4);
  msg::ImuBatch imu;
  imu.device_id("u/left");
  msg::ImuSample s;
  s.sample_time_ns(kNow);
  s.gyro_x_radps(std::nanf(""));
  imu.samples().push_back(s);
  s.gyro_x_radps(100.0f);
  imu.samples().push_back(s);
  stage.on_imu(imu, kNow);
  EXPECT_EQ(c.n["imu_not_finite"], 1);
  EXPECT_EQ(c.n["imu_out_of_range"], 1);
  msg::Orientation o;
  o.device_id("u/left");
  o.gyro_bias_x_radps(std::nanf(""));
  stage.on_orientation(o, kNow);
  EXPECT_EQ(c.n["orientation_bias_invalid"], 1);
  EXPECT_TRUE(stage.take().empty());  // nothing learnt from any of it
}

TEST(InterferenceFitStage, EdgesTooCloseOrTooShortAreSkippedAndCounted) {
  Counted c;
  InterferenceFitStage stage(StageOptions{}, c.fn());
  int64_t t = kNow;
  auto run = [&](bool audio, double seconds) {
    for (double s = 0; s < seconds; s += 0.05, t += 50'000'000) stage.on_mag(mag_batch("u/left", t, audio, 0.5f), kNow);
  };
  run(false, 5);
  run(true, 3);   // cut at 3 s by the next edge: too short
  run(false, 20); // 3 s after the previous edge: too close
  EXPECT_EQ(c.n["edge_too_short"], 1);
  EXPECT_EQ(c.n["edge_too_close"], 1);
}

TEST(InterferenceFitStage, BuffersStayBoundedWhateverStreamIsSilent) {
  InterferenceFitStage stage(StageOptions{}, [](const char*) {});
  msg::ImuBatch imu;
  imu.device_id("u/left");
  int64_t t = kNow;
  for (int b = 0; b < 20 * 60; ++b) {  // 60 s of IMU at 100 Hz, no magnetometer at all
    imu.samples().clear();
    for (int k = 0; k < 5; ++k, t += 10'000'000) {
      msg::ImuSample s;
      s.sample_time_ns(t);
      imu.samples().push_back(s);
    }
    stage.on_imu(imu, kNow);
  }
  // With no edge to follow, what the next one needs: pre_s + 1 s of gyro at 100 Hz, no more.
  EXPECT_LE(stage.buffered("u/left"), 301u);  // both ends inclusive
  EXPECT_GE(stage.buffered("u/left"), 300u);
}

// ------------------------------------------------------- on simulated buds

// A simulator run of `users` users of a preset (its scenario as `tweak`
// leaves it), every raw/mag and raw/imu message fed to the stage at its log
// time; after each message `after(m, mag)`, mag the decoded batch when it was
// one (else null), with the stage as the message left it. Sample times
// start at sim::SimOptions{}.start_time_ns.
template <class Tweak, class After>
void feed_sim(const std::string& preset, uint64_t seed, double duration_s, int users, Tweak tweak,
                 InterferenceFitStage& stage, After after) {
  auto scenario = sim::preset(preset);
  EXPECT_TRUE(scenario.ok());
  tweak(*scenario);
  sim::SimOptions so;
  so.seed = seed;
  so.duration_s = duration_s;
  so.users = users;
  auto created = sim::Simulator::create(*scenario, so);
  EXPECT_TRUE(created.ok());
  sim::Simulator sim = std::move(*created);
  sim::OutMessage m;
  while (sim.next(&m)) {
    msg::MagBatch mag;
    const bool is_mag = m.topic == "raw/mag";
    if (is_mag) {
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), mag));
      stage.on_mag(mag, m.log_time_ns);
    } else if (m.topic == "raw/imu") {
      msg::ImuBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b));
      stage.on_imu(b, m.log_time_ns);
    }
    after(m, is_mag ? &mag : nullptr);
  }
}

struct SimRun {
  std::map<std::string, domain::InterferenceModel> model;  // the last identified one
  std::map<std::string, Eigen::Vector3d> truth_offset;     // the simulator's, at full level
  std::map<std::string, double> first_identified_s;
  std::map<std::string, int> rejects;
};

// The simulator's offset includes level · radio_offset: its plateau late in a
// long session minus its value late in a long silence is the truth.
SimRun run_sim(const std::string& preset, uint64_t seed, double duration_s) {
  // One source per bud, so that the truth is one vector (several players,
  // calls and the volume's part: tests/replay/interference_acceptance_test.cpp).
  const auto one_source = [](sim::Scenario& sc) {
    sc.interference.players = 1;
    sc.interference.call_own_offset = false;
    sc.interference.volume_offset_ut = 0.0;
    sc.interference.tau_spread = 0.0;
  };
  SimRun r;
  InterferenceFitStage stage(StageOptions{}, [&](const char* why) { ++r.rejects[why]; });
  std::map<std::string, std::pair<int64_t, bool>> audio_since;  // device -> (since, audio)
  std::map<std::string, Eigen::Vector3d> quiet, streaming;
  const int64_t start_ns = sim::SimOptions{}.start_time_ns;
  feed_sim(preset, seed, duration_s, 1, one_source, stage, [&](const sim::OutMessage& m, const msg::MagBatch* b) {
    const int64_t now = m.log_time_ns;
    if (b != nullptr) {
      auto& a = audio_since[b->device_id().to_string()];
      if (a.first == 0 || a.second != b->audio_active()) a = {now, b->audio_active()};
    } else if (m.topic == "truth") {
      msg::GroundTruth g;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), g));
      const std::string id = g.entity_id().to_string();
      if (audio_since.count(id)) {
        const auto& a = audio_since[id];
        const Eigen::Vector3d off(g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut());
        // 15 s in: > 5 time constants of build-up; quiet: past the radio's tail too.
        if ((now - a.first) * 1e-9 > 15.0) (a.second ? streaming : quiet)[id] = off;
      }
    }
    for (const auto& pub : stage.take()) {
      const std::string id = pub.device_id().to_string();
      if (std::getenv("EARMAG_TEST_VERBOSE"))
        std::printf("%s %s t=%.1f v%u %s edges %u o=(%.2f %.2f %.2f) tau %.2f/%.2f: %s\n", preset.c_str(), id.c_str(),
                    (now - start_ns) * 1e-9, pub.version(), pub.state() ? "ID" : "--", pub.edge_count(),
                    pub.radio_offset_x_ut(), pub.radio_offset_y_ut(), pub.radio_offset_z_ut(), pub.build_tau_s(),
                    pub.recover_tau_s(), pub.reason().c_str());
      if (pub.state() != msg::INTERFERENCE_IDENTIFIED) continue;
      r.model[id] = *stage.model(id);
      if (!r.first_identified_s.count(id)) r.first_identified_s[id] = (now - start_ns) * 1e-9;
    }
  });
  for (const auto& [id, s] : streaming)
    if (quiet.count(id)) r.truth_offset[id] = s - quiet[id];
  if (std::getenv("EARMAG_TEST_VERBOSE"))
    for (const auto& [id, t] : r.truth_offset) std::printf("truth %s (%.2f %.2f %.2f)\n", id.c_str(), t.x(), t.y(), t.z());
  return r;
}

TEST(InterferenceFitSim, LearnsTheSimulatedBudsInterferenceWithoutAPhone) {
  for (const char* preset : {"interference", "wild-outdoor"}) {
    for (uint64_t seed : {11, 12}) {
      const SimRun r = run_sim(preset, seed, 600);
      ASSERT_EQ(r.truth_offset.size(), 2u) << preset;
      for (const auto& [id, truth] : r.truth_offset) {
        std::string why;
        for (const auto& [k, n] : r.rejects) why += " " + k + "=" + std::to_string(n);
        ASSERT_TRUE(r.model.count(id)) << preset << " seed " << seed << " " << id << " never identified;" << why;
        const auto& m = r.model.at(id);
        EXPECT_LT((m.full_offset_ut(0.6) - truth).norm(), 1.5)
            << preset << " seed " << seed << " " << id << ": model " << m.radio_offset_ut.transpose() << " truth "
            << truth.transpose();
        // The simulator's constants (1.5 s, 2 s), within what 80 Hz data and noise allow.
        EXPECT_NEAR(m.build_tau_s, 1.5, 0.5) << preset << " " << id;
        EXPECT_NEAR(m.recover_tau_s, 2.0, 0.6) << preset << " " << id;
        EXPECT_LT(r.first_identified_s.at(id), 300.0) << preset << " " << id;
      }
    }
  }
}

// Many buds whose first edges fall due together (the preset starts every
// user's music at one moment): with the budget, no quarter second of samples
// runs more fits than the budget allows, the waiting fits catch up within
// seconds, and what they identify is what fitting each at once identifies.
struct BurstRun {
  std::map<std::string, Eigen::Vector3d> first_offset;  // the first identified model's, per device
  std::map<std::string, double> first_identified_s;
  size_t most_fits_in_a_quarter_second = 0;
  size_t most_waiting = 0;
  std::map<std::string, int> rejects;
};

BurstRun run_burst(const StageOptions& options, int users, double duration_s) {
  BurstRun r;
  InterferenceFitStage stage(options, [&](const char* why) { ++r.rejects[why]; });
  std::deque<int64_t> fit_times;  // the fits of the last quarter second
  size_t fits = 0;
  const int64_t start_ns = sim::SimOptions{}.start_time_ns;
  feed_sim("wild-outdoor", 21, duration_s, users, [](sim::Scenario&) {}, stage,
           [&](const sim::OutMessage& m, const msg::MagBatch*) {
             for (; fits < stage.fits_run(); ++fits) fit_times.push_back(m.log_time_ns);
             while (!fit_times.empty() && m.log_time_ns - fit_times.front() > 250'000'000) fit_times.pop_front();
             r.most_fits_in_a_quarter_second = std::max(r.most_fits_in_a_quarter_second, fit_times.size());
             r.most_waiting = std::max(r.most_waiting, stage.waiting_fits());
             for (const auto& pub : stage.take()) {
               const std::string id = pub.device_id().to_string();
               if (pub.state() != msg::INTERFERENCE_IDENTIFIED || r.first_offset.count(id)) continue;
               r.first_offset[id] = stage.model(id)->radio_offset_ut;
               r.first_identified_s[id] = (m.log_time_ns - start_ns) * 1e-9;
             }
           });
  return r;
}

TEST(InterferenceFitStage, ABurstOfEdgesIsFittedWithinTheBudgetAndLearnsTheSame) {
  StageOptions unbudgeted;
  unbudgeted.fit_burst = 1e6;
  unbudgeted.fits_per_device_s = 100.0;
  const int users = 20;
  const BurstRun all_at_once = run_burst(unbudgeted, users, 90);
  const BurstRun budgeted = run_burst(StageOptions{}, users, 90);
  // The scenario is a burst: fitting as they fall due runs every bud's fit within a quarter second.
  ASSERT_GE(all_at_once.most_fits_in_a_quarter_second, 2u * users);
  // The budget: 8 at once, then 0.5 per bud-second (5 in a quarter second for 40 buds).
  EXPECT_LE(budgeted.most_fits_in_a_quarter_second, 8u + 5u + 1u);
  EXPECT_GT(budgeted.most_waiting, 0u);
  EXPECT_EQ(budgeted.rejects.count("edge_fit_backlog"), 0u);
  ASSERT_EQ(all_at_once.first_offset.size(), 2u * users);
  ASSERT_EQ(budgeted.first_offset.size(), all_at_once.first_offset.size());
  for (const auto& [id, offset] : all_at_once.first_offset) {
    ASSERT_TRUE(budgeted.first_offset.count(id)) << id;
    // Not bit for bit: a waiting fit also has the gyro samples up to its
    // window's end that had not arrived yet when it fell due (raw/imu and
    // raw/mag are separate messages).
    EXPECT_LT((budgeted.first_offset.at(id) - offset).norm(), 0.02) << id;
    const double delay = budgeted.first_identified_s.at(id) - all_at_once.first_identified_s.at(id);
    EXPECT_GE(delay, 0.0) << id;
    // 40 buds at 0.5 fits per bud-second: 20 fits a second, 8 at once.
    EXPECT_LT(delay, 3.0) << id;
  }
}

// A 5 uT step with tau 1.5 s at each audio edge, the head still, and a gyro
// at rest: exact edges for the stage.
struct SyntheticBud {
  InterferenceFitStage* stage;
  int64_t t = kNow;
  int64_t edge_ns = kNow;
  bool audio = false;
  const Eigen::Vector3d field{20.0, -5.0, -40.0}, offset{6.0, -4.0, 2.0};

  // The magnetometer silent, the gyro streaming on.
  void gyro_only(double seconds) {
    for (double s = 0; s < seconds; s += 0.05, t += 50'000'000) stage->on_imu(imu(), kNow);
  }
  msg::ImuBatch imu() const {
    msg::ImuBatch b;
    b.device_id("u/left");
    for (int i = 0; i < 5; ++i) {
      msg::ImuSample g;
      g.sample_time_ns(t + i * 10'000'000LL);
      b.samples().push_back(g);
    }
    return b;
  }
  void play(bool on, double seconds) {
    if (on != audio) edge_ns = t;
    audio = on;
    for (double s = 0; s < seconds; s += 0.05) {
      msg::MagBatch b;
      b.device_id("u/left");
      b.user_id("u");
      b.audio_active(on);
      b.radio_active(on);
      b.audio_volume(0.5f);
      for (int i = 0; i < 4; ++i) {
        const int64_t ts = t + i * 12'500'000LL;
        const double since = (ts - edge_ns) * 1e-9, decay = std::exp(-since / 1.5);
        const Eigen::Vector3d v = field + (on ? 1.0 - decay : decay) * offset;
        msg::MagSample m;
        m.sample_time_ns(ts);
        m.x_ut(static_cast<float>(v.x()));
        m.y_ut(static_cast<float>(v.y()));
        m.z_ut(static_cast<float>(v.z()));
        b.samples().push_back(m);
      }
      stage->on_imu(imu(), kNow);
      stage->on_mag(b, kNow);
      t += 50'000'000;
    }
  }
};

TEST(InterferenceFitStage, AWaitingFitDoesNotChooseTheProfileOfANewerSession) {
  StageOptions o;
  o.fit_burst = 1.0;
  o.fits_per_device_s = 0.1;  // a fit every 10 s of samples
  InterferenceFitStage stage(o, [](const char*) {});
  SyntheticBud bud{&stage};
  bud.play(false, 5);
  bud.play(true, 15);  // its fit (due at 15 s) uses the one fit the budget holds
  ASSERT_NE(stage.model("u/left"), nullptr);
  ASSERT_TRUE(stage.model("u/left")->identified);
  // Audio stops at 20 s: its early check (due 23 s) runs at 25 s; its fit,
  // due at 30 s, waits for the budget (35 s).
  bud.play(false, 12);
  EXPECT_EQ(stage.waiting_fits(), 1u);
  EXPECT_TRUE(stage.model("u/left")->identified);
  bud.play(true, 2.5);  // a new session at 32 s: which profile plays is not known yet
  EXPECT_FALSE(stage.model("u/left")->identified);
  const size_t fits = stage.fits_run();
  bud.play(true, 5);  // the waiting fit runs: it agrees with the profile but must not put it in force
  EXPECT_EQ(stage.fits_run(), fits + 1);
  EXPECT_FALSE(stage.model("u/left")->identified);
  EXPECT_EQ(stage.waiting_fits(), 1u);  // the session's own early check, due at 35 s
  bud.play(true, 10);  // ... runs at 45 s and says which profile plays
  EXPECT_TRUE(stage.model("u/left")->identified);
  EXPECT_EQ(stage.waiting_fits(), 1u);  // the session's full fit, due at 42 s
  bud.play(true, 10);                   // ... runs at 55 s
  EXPECT_EQ(stage.waiting_fits(), 0u);
  EXPECT_TRUE(stage.model("u/left")->identified);
}

TEST(InterferenceFitStage, AFitWaitingOnASilentMagnetometerKeepsBoundedSamplesAndExpires) {
  StageOptions o;
  o.fit_burst = 1.0;
  o.fits_per_device_s = 0.01;  // a fit every 100 s of samples
  Counted c;
  InterferenceFitStage stage(o, c.fn());
  SyntheticBud bud{&stage};
  bud.play(false, 5);
  bud.play(true, 15);   // the one fit the budget holds
  bud.play(false, 12);  // its early check (23 s) and fit (30 s) wait
  EXPECT_EQ(stage.waiting_fits(), 2u);
  bud.gyro_only(120);   // the magnetometer silent two minutes, the gyro on
  // At most the windows' 13 s plus max_fit_wait_s of each stream (100 Hz gyro, 80 Hz magnetometer);
  // holding everything since the waiting window's start would be 134 s of gyro.
  const size_t most = static_cast<size_t>((o.pre_s + o.post_s + 1.0 + o.max_fit_wait_s) * 180.0) + 10;
  EXPECT_LE(stage.buffered("u/left"), most);
  bud.play(false, 1);  // back: both fits waited far longer than max_fit_wait_s
  EXPECT_EQ(c.n["edge_fit_backlog"], 2);
  EXPECT_EQ(stage.waiting_fits(), 0u);
}

// ---------------------------------------------------------- state files

TEST(InterferenceStateFiles, RoundTripAndCorruptFilesAreCounted) {
  const std::string dir = ::testing::TempDir() + "/interference_state_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  int corrupt = 0;
  std::vector<std::string> warnings;
  StateFiles files(dir, [&](const char* r) { corrupt += std::string(r) == "state_file_corrupt"; },
                   [&](const std::string& w) { warnings.push_back(w); });
  EXPECT_TRUE(files.load_all().empty());  // no directory yet: a first start
  msg::InterferenceModel m;
  m.device_id("u1/left");
  m.version(7);
  m.state(msg::INTERFERENCE_IDENTIFIED);
  m.radio_offset_x_ut(4.5f);
  m.radio_offset_y_ut(-8.0f);
  m.build_tau_s(1.4f);
  m.recover_tau_s(2.1f);
  m.residual_ut(0.4f);
  m.edge_count(3);
  files.save(m);
  std::ofstream(dir + "/u2%2Fleft.json") << "{ not json";
  std::ofstream(dir + "/u3%2Fleft.json")
      << R"({"format":"earmag-interference-state","format_version":1,"device_id":"u3/left","sample_time_ns":0,)"
      << R"("version":1,"identified":true,"radio_offset_ut":[1e9,0,0],"audio_offset_ut":[0,0,0],)"
      << R"("build_tau_s":1,"recover_tau_s":1,"residual_ut":0,"edge_count":2,"fitter":"x"})";
  std::ofstream(dir + "/u4%2Fright.json")  // a valid model under another device's name
      << R"({"format":"earmag-interference-state","format_version":1,"device_id":"u5/right","sample_time_ns":0,)"
      << R"("version":1,"identified":true,"radio_offset_ut":[1,0,0],"audio_offset_ut":[0,0,0],)"
      << R"("build_tau_s":1,"recover_tau_s":1,"residual_ut":0,"edge_count":2,"fitter":"x"})";
  const auto loaded = files.load_all();
  ASSERT_EQ(loaded.size(), 1u);
  EXPECT_EQ(loaded[0].device_id().to_string(), "u1/left");
  EXPECT_EQ(loaded[0].version(), 7u);
  EXPECT_EQ(loaded[0].state(), msg::INTERFERENCE_IDENTIFIED);
  EXPECT_FLOAT_EQ(loaded[0].radio_offset_y_ut(), -8.0f);
  EXPECT_EQ(corrupt, 3);
  EXPECT_EQ(warnings.size(), 3u);
  std::filesystem::remove_all(dir);
}

TEST(InterferenceFitStage, RestoredModelIsRepublished) {
  InterferenceFitStage stage(StageOptions{}, [](const char*) {});
  msg::InterferenceModel m;
  m.device_id("u1/left");
  m.version(3);
  m.state(msg::INTERFERENCE_IDENTIFIED);
  m.radio_offset_x_ut(6.0f);
  m.build_tau_s(1.5f);
  m.recover_tau_s(2.0f);
  stage.restore(m, kNow);
  const auto out = stage.take();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].version(), 4u);
  EXPECT_EQ(out[0].state(), msg::INTERFERENCE_IDENTIFIED);
  ASSERT_NE(stage.model("u1/left"), nullptr);
  EXPECT_TRUE(stage.model("u1/left")->identified);
  // What a re-activated plugin republishes: the newest publication of each device.
  const auto now = stage.in_force();
  ASSERT_EQ(now.size(), 1u);
  EXPECT_EQ(now[0].version(), 4u);
}

}  // namespace
}  // namespace earmag::interference
