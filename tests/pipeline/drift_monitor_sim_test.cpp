// The drift monitor on simulated earbuds (core/sim): the acceptance
// in miniature. The simulator's raw data go through the real heading stage
// with the true calibration (an oracle fitter that refits from the ground
// truth at every ordinary unlock outside radio activity); the monitor's
// verdicts go back to the heading stage as they would over DDS. Checked:
//  - walking with the simulated gyro bias (0.5 deg/s per axis) and noise and
//    a right calibration: never SUSPECT or INVALID;
//  - offset jumps of 10 uT in random directions: every jump that puts the
//    heading more than 10 deg off is INVALID within 10 s;
//  - in the adversarial preset, a heading is reported valid with an error
//    beyond 10 deg for less than 1 % of the samples.
#include "drift_monitor.h"
#include "heading_stage.h"
#include "sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <map>
#include <string>
#include <vector>

namespace earmag::drift {
namespace {

struct Sample {
  double t_s;
  double error_deg;
  bool valid;
  double mag_error_deg;  // of the magnetometer's own heading (what the monitor judges)
};

struct RunResult {
  std::map<std::string, std::vector<Sample>> errors;            // per device, after the first calibration
  std::map<std::string, std::vector<std::pair<double, msg::HealthState>>> changes;  // (time s, new state)
  uint64_t counted = 0, silent = 0;
};

// Heading of the ground truth at t, interpolated circularly (20 Hz truth).
class Truth {
 public:
  void add(int64_t t, double h) {
    pts_.push_back({t, h});
    if (pts_.size() > 100) pts_.pop_front();
  }
  bool at(int64_t t, double* out) const {
    for (size_t i = 1; i < pts_.size(); ++i) {
      if (pts_[i].first < t) continue;
      const auto& a = pts_[i - 1];
      const auto& b = pts_[i];
      if (a.first > t || b.first - a.first > 200'000'000) return false;
      const double f = static_cast<double>(t - a.first) / static_cast<double>(b.first - a.first);
      *out = domain::wrap_360(a.second + f * domain::angle_diff_deg(b.second, a.second));
      return true;
    }
    return false;
  }

 private:
  std::deque<std::pair<int64_t, double>> pts_;
};

RunResult run(const sim::Scenario& scenario, uint64_t seed, double duration_s) {
  sim::SimOptions so;
  so.seed = seed;
  so.duration_s = duration_s;
  auto created = sim::Simulator::create(scenario, so);
  EXPECT_TRUE(created.ok()) << (created.ok() ? "" : created.error().message);
  sim::Simulator sim = std::move(*created);
  heading::HeadingStage stage(heading::StageOptions{}, [](const char*) {});
  DriftMonitor monitor(MonitorOptions{}, [](const char*) {});

  RunResult r;
  std::map<std::string, Truth> truth;
  std::map<std::string, msg::GroundTruth> latest;
  std::map<std::string, msg::Calibration> cal;
  std::map<std::string, bool> radio;
  std::map<std::string, msg::HealthState> state;
  const auto unlocks = sim.unlock_truth();
  size_t next_unlock = 0;
  auto refit = [&](const std::string& id, int64_t now) {
    const msg::GroundTruth& g = latest[id];
    msg::Calibration c;
    c.device_id(id);
    c.version(cal.count(id) ? cal[id].version() + 1 : 1);
    c.state(msg::CALIBRATION_COMMITTED);
    c.offset_x_ut(g.offset_x_ut());
    c.offset_y_ut(g.offset_y_ut());
    c.offset_z_ut(g.offset_z_ut());
    c.scale_ratio(g.scale_x() / g.scale_y());
    c.residual_deg(1.5f);
    cal[id] = c;
    stage.on_calibration(c, now);
    monitor.on_calibration(c, now);
  };
  int64_t next_tick = 0;
  sim::OutMessage m;
  while (sim.next(&m)) {
    const int64_t now = m.log_time_ns;
    if (m.topic == "truth") {
      msg::GroundTruth g;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), g));
      const std::string id = g.entity_id().to_string();
      if (id.find("/head") != std::string::npos) continue;
      truth[id].add(g.sample_time_ns(), g.heading_deg());
      latest[id] = g;
      if (!cal.count(id)) refit(id, now);
    } else if (m.topic == "raw/imu") {
      msg::ImuBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b));
      stage.on_imu(b, now);
      monitor.on_imu(b, now);
    } else if (m.topic == "raw/mag") {
      msg::MagBatch b;
      EXPECT_TRUE(sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b));
      const std::string id = b.device_id().to_string();
      radio[id] = b.radio_active() || b.audio_active();
      monitor.on_mag(b, now);
      for (const auto& h : stage.on_mag(b, now)) {
        monitor.on_heading(h, now);
        double tr = 0;
        if (!cal.count(id) || !truth[id].at(h.sample_time_ns(), &tr)) continue;
        const double err = domain::angle_diff_deg(h.heading_deg(), tr);
        r.errors[id].push_back({(h.sample_time_ns() - so.start_time_ns) * 1e-9, err, h.valid(),
                                domain::angle_diff_deg(h.mag_heading_deg(), tr)});
        ++r.counted;
        if (h.valid() && std::abs(err) > 10) ++r.silent;
      }
    }
    // The oracle fitter: a fresh calibration at every ordinary unlock, as
    // the data checks would accept it (not while the radio is active).
    while (next_unlock < unlocks.size() && unlocks[next_unlock].time_ns + 1'500'000'000LL <= now) {
      const auto& u = unlocks[next_unlock++];
      if (u.kind != sim::UnlockKind::kNormal) continue;
      for (const char* side : {"/left", "/right"}) {
        const std::string id = u.user_id + side;
        if (latest.count(id) && !radio[id]) refit(id, now);
      }
    }
    if (now >= next_tick) {
      monitor.tick(now);
      next_tick = now + 1'000'000'000LL;
    }
    for (const auto& h : monitor.take_health()) {
      stage.on_health(h, now);
      const std::string id = h.device_id().to_string();
      if (!state.count(id) || state[id] != h.state())
        r.changes[id].push_back({(now - so.start_time_ns) * 1e-9, h.state()});
      state[id] = h.state();
    }
  }
  return r;
}

TEST(DriftMonitorSim, WalkingWithRightCalibrationStaysValid) {
  auto scenario = sim::preset("wild-indoor");  // walking, corners, head moves, no audio
  ASSERT_TRUE(scenario.ok());
  for (uint64_t seed : {1, 2}) {
    const RunResult r = run(*scenario, seed, 300);
    for (const auto& [id, changes] : r.changes)
      for (const auto& [t, s] : changes)
        EXPECT_EQ(s, msg::HEALTH_VALID) << id << " at " << t << " s, seed " << seed;
    EXPECT_GT(r.counted, 40000u);
  }
}

TEST(DriftMonitorSim, OffsetJumpsAreInvalidWithinTenSeconds) {
  auto scenario = sim::preset("wild-indoor");
  ASSERT_TRUE(scenario.ok());
  // A jump every 40 s on alternating buds; an unlock (the refit) 20 s after each.
  scenario->unlocks.times_s.clear();
  for (double t = 20; t < 360; t += 40) scenario->unlocks.times_s.push_back(t);
  scenario->drift.clear();
  for (int i = 0; i < 8; ++i) {
    sim::DriftEvent e;
    e.time_s = 40.0 + 40.0 * i;
    e.device = i % 2 == 0 ? sim::DriftDevice::kLeft : sim::DriftDevice::kRight;
    e.kind = sim::DriftKind::kJump;
    e.magnitude_ut = 10.0;
    scenario->drift.push_back(e);
  }
  uint32_t harmful = 0;
  for (uint64_t seed : {1, 2, 3}) {
    const RunResult r = run(*scenario, seed, 360);
    for (const auto& e : scenario->drift) {
      const std::string id = e.device == sim::DriftDevice::kLeft ? "u0/left" : "u0/right";
      const double t0 = *e.time_s;
      // The first moment within 10 s of the jump that the magnetometer's heading
      // has been more than 10 deg off for 0.25 s: a jump that never does so is
      // harmless and may go unnoticed. (The orientation filter coasts through
      // most jumps on the gyro, but only for a bounded time: the monitor must
      // still see them. A single noisy sample past 10 deg is not harm.)
      double bad_from = -1, off_since = -1;
      for (const auto& s : r.errors.at(id)) {
        if (s.t_s < t0 || s.t_s >= t0 + 10) continue;
        if (std::abs(s.mag_error_deg) <= 10) {
          off_since = -1;
        } else if (off_since < 0) {
          off_since = s.t_s;
        } else if (s.t_s - off_since >= 0.25) {
          bad_from = off_since;
          break;
        }
      }
      if (bad_from < 0) continue;
      ++harmful;
      double invalid_at = -1;
      for (const auto& [t, st] : r.changes.at(id))
        if (t >= t0 && st == msg::HEALTH_INVALID) {
          invalid_at = t;
          break;
        }
      EXPECT_GE(invalid_at, t0) << id << " jump at " << t0 << " s, seed " << seed << " never INVALID";
      EXPECT_LE(invalid_at, t0 + 10) << id << " jump at " << t0 << " s, seed " << seed;
    }
  }
  EXPECT_GE(harmful, 15u);  // most 10 uT jumps matter: the test must test something
}

TEST(DriftMonitorSim, AdversarialSilentErrorBelowOnePercent) {
  // Bad unlocks, both buds back from the case with a 25 uT jump, a creep, a
  // magnet at one ear, music on and off, packet loss.
  auto scenario = sim::preset("adversarial");
  ASSERT_TRUE(scenario.ok());
  for (uint64_t seed : {1, 2}) {
    const RunResult r = run(*scenario, seed, 600);
    EXPECT_LT(static_cast<double>(r.silent), 0.01 * r.counted)
        << "seed " << seed << ": " << r.silent << " of " << r.counted;
  }
}

}  // namespace
}  // namespace earmag::drift
