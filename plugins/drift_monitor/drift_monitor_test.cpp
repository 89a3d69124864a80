// The drift monitor on synthetic buds: what must stay VALID, what must go
// INVALID and how fast, the phone check, version resets and bad inputs.
#include "drift_monitor.h"
#include "support/drift_test_util.h"
#include "earmag/domain/yaw_consistency.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

namespace earmag::drift {
namespace {

using testing::BudModel;
using testing::kMs;
using testing::kStart;
using testing::SyntheticBud;

msg::Calibration calibration(const std::string& dev, uint32_t version, float residual = 1.0f) {
  msg::Calibration c;
  c.device_id(dev);
  c.version(version);
  c.state(msg::CALIBRATION_COMMITTED);
  c.scale_ratio(1.0f);
  c.residual_deg(residual);
  return c;
}

// From one reference: usable, not yet confirmed.
msg::Calibration provisional(const std::string& dev, uint32_t version) {
  msg::Calibration c = calibration(dev, version);
  c.state(msg::CALIBRATION_PROVISIONAL);
  c.usable(true);
  return c;
}

msg::CalibrationReference reference(const std::string& dev, uint64_t id, int64_t t, double phone_deg) {
  msg::CalibrationReference r;
  r.device_id(dev);
  r.user_id(dev.substr(0, dev.find('/')));
  r.candidate_id(id);
  r.sample_time_ns(t);
  r.accepted(true);
  r.phone_heading_deg(static_cast<float>(phone_deg));
  return r;
}

class MonitorTest : public ::testing::Test {
 protected:
  MonitorTest() { reset(MonitorOptions{}); }

  void reset(MonitorOptions o) {
    monitor_ = std::make_unique<DriftMonitor>(o, [this](const char* r) { ++rejects_[r]; });
    rejects_.clear();
    health_.clear();
  }

  // Feeds the bud for `seconds`, headings of a packet before its IMU (so they
  // wait for gyro coverage, as they may on a network); returns nothing, health
  // goes to health_ with the data time it came out at.
  void run(SyntheticBud& bud, double seconds) {
    const int packets = static_cast<int>(std::lround(seconds / 0.05));
    for (int i = 0; i < packets; ++i) {
      const int64_t now = bud.t_ns() + 60 * kMs;
      for (const auto& h : bud.headings()) monitor_->on_heading(h, now);
      monitor_->on_imu(bud.imu(), now);
      collect(bud.t_ns());
      bud.next();
    }
  }
  void collect(int64_t t) {
    for (auto& h : monitor_->take_health()) health_.push_back({t, h});
  }
  // Data time (s from start) of the first health message in state s after t0.
  double first(msg::HealthState s, double after_s = 0) const {
    for (const auto& [t, h] : health_)
      if (h.state() == s && (t - kStart) * 1e-9 >= after_s) return (t - kStart) * 1e-9;
    return -1;
  }
  const msg::CalibrationHealth* last() const { return health_.empty() ? nullptr : &health_.back().second; }

  std::unique_ptr<DriftMonitor> monitor_;
  std::map<std::string, int> rejects_;
  std::vector<std::pair<int64_t, msg::CalibrationHealth>> health_;
};

// A bud turning right at 30 deg/s, without noise.
BudModel turning_right() {
  BudModel m;
  m.yaw_deg = [](double t) { return 10.0 + 30.0 * t; };
  m.heading_noise_deg = 0;
  m.gyro_noise_dps = 0;
  return m;
}

void add_imu(domain::YawConsistency& yc, const msg::ImuBatch& imu) {
  for (const auto& s : imu.samples())
    yc.add_imu({s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2()},
               {s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps()}, s.sample_time_ns());
}

TEST(YawConsistency, GyroYawSignMatchesHeading) {
  // Turning right at 30 deg/s: heading grows, the gyro reads a negative rate
  // about up. With the sign wrong the discrepancy would be twice the rotation.
  SyntheticBud bud(turning_right());
  domain::YawConsistency yc(domain::YawConsistency::Options{});
  std::vector<domain::YawWindow> windows;
  for (int i = 0; i < 200; ++i) {
    add_imu(yc, bud.imu());
    for (const auto& h : bud.headings()) yc.add_heading(h.sample_time_ns(), h.heading_deg());
    for (const auto& w : yc.take_windows()) windows.push_back(w);
    bud.next();
  }
  ASSERT_FALSE(windows.empty());
  int long_windows = 0;
  for (const auto& w : windows) {
    if (w.short_window) continue;
    ++long_windows;
    // 3 s window, blocks 0.5 s: first to last block centre is 2.5 s apart.
    EXPECT_NEAR(w.gyro_change_deg, 75.0, 0.5);
    EXPECT_NEAR(w.mag_change_deg, 75.0, 0.5);
    EXPECT_NEAR(w.max_discrepancy_deg, 0.0, 0.5);
  }
  EXPECT_GT(long_windows, 10);
}

// Headings stop while the IMU streams on (the heading stage refusing the bud's
// magnetometer, say): the gyro track the monitor keeps for them stays bounded
// (found by scripts/soak.sh: 41 MB -> 228 MB in 5 minutes with 40 buds), and
// windows resume once headings come back.
TEST(YawConsistency, ImuWithoutHeadingsKeepsABoundedTrack) {
  SyntheticBud bud(turning_right());
  domain::YawConsistency yc(domain::YawConsistency::Options{});
  size_t windows = 0, largest_track = 0;
  for (int i = 0; i < 3000; ++i) {
    add_imu(yc, bud.imu());
    const bool headings = i < 100 || i >= 2900;  // none for 2800 batches in between
    if (headings)
      for (const auto& h : bud.headings()) yc.add_heading(h.sample_time_ns(), h.heading_deg());
    if (i >= 100 && i < 2900) largest_track = std::max(largest_track, yc.track_size());
    if (i >= 2900) windows += yc.take_windows().size();
    else yc.take_windows();
    bud.next();
  }
  // The longest window, its edge, a gap and a margin: 4.5 s of 100 Hz IMU at
  // most (without the bound: all 14,000 samples of the 140 s without headings).
  EXPECT_LE(largest_track, 460u) << largest_track;
  EXPECT_GT(windows, 0u);
}

// A sustained sideways acceleration (a vehicle's turn) tilts the monitor's own
// gravity estimate by 17 deg, so the gyro's yaw about it falls 4 % short; the
// heading stage's attitude (set_up, from topic orientation) keeps it exact.
TEST(YawConsistency, TheHeadingStagesUpAxisReplacesAnAcceleratedGravityEstimate) {
  for (const bool external : {false, true}) {
    BudModel m;
    m.yaw_deg = [](double t) { return 10.0 + 30.0 * t; };
    m.heading_noise_deg = 0;
    m.gyro_noise_dps = 0;
    SyntheticBud bud(m);
    domain::YawConsistency yc(domain::YawConsistency::Options{});
    double worst = 0;
    int long_windows = 0;
    for (int i = 0; i < 200; ++i) {
      const msg::ImuBatch imu = bud.imu();
      if (external) yc.set_up(imu.samples().front().sample_time_ns(), Eigen::Vector3d::UnitZ());
      for (const auto& s : imu.samples())
        yc.add_imu({3.0, 0.0, s.accel_z_mps2()}, {s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps()},
                   s.sample_time_ns());
      for (const auto& h : bud.headings()) yc.add_heading(h.sample_time_ns(), h.heading_deg());
      for (const auto& w : yc.take_windows()) {
        if (w.short_window) continue;
        ++long_windows;
        worst = std::max(worst, std::abs(w.gyro_change_deg - w.mag_change_deg));
      }
      bud.next();
    }
    EXPECT_GT(long_windows, 10);
    if (external) {
      EXPECT_LT(worst, 0.5);
    } else {
      EXPECT_GT(worst, 2.5);  // 75 deg * (1 - cos 17 deg)
    }
  }
}

TEST(YawConsistency, WrappingHeadingIsUnwrapped) {
  BudModel m;
  m.yaw_deg = [](double t) { return 350.0 + 20.0 * t; };  // through north, 350 -> 30
  m.heading_noise_deg = 0;
  m.gyro_noise_dps = 0;
  SyntheticBud bud(m);
  domain::YawConsistency yc(domain::YawConsistency::Options{});
  double worst = 0;
  int long_windows = 0;
  for (int i = 0; i < 120; ++i) {
    for (const auto& h : bud.headings()) yc.add_heading(h.sample_time_ns(), h.heading_deg());
    const msg::ImuBatch imu = bud.imu();
    for (const auto& s : imu.samples())
      yc.add_imu({0, 0, 9.81}, {0, 0, s.gyro_z_radps()}, s.sample_time_ns());
    for (const auto& w : yc.take_windows()) {
      worst = std::max(worst, std::abs(w.max_discrepancy_deg));
      if (!w.short_window) ++long_windows;
    }
    bud.next();
  }
  EXPECT_GT(long_windows, 10);
  EXPECT_LT(worst, 0.5);
}

TEST_F(MonitorTest, StaysValidOnSmoothRotationWithMatchingGyro) {
  // Looking around ±60 deg every 8 s, gyro bias 0.5 deg/s, gyro and heading noise.
  for (double bias : {0.5, -0.5}) {
    reset(MonitorOptions{});
    BudModel m;
    m.yaw_deg = testing::swinging(200, 60, 8);
    m.gyro_bias_dps = bias;
    SyntheticBud bud(m);
    monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
    run(bud, 120);
    EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID) << "bias " << bias;
    EXPECT_LT(first(msg::HEALTH_SUSPECT), 0) << "bias " << bias;
    EXPECT_LT(first(msg::HEALTH_INVALID), 0) << "bias " << bias;
  }
}

TEST_F(MonitorTest, StaysValidWhileStillWithGyroBias) {
  // A still head and a biased gyro: the heading holds while the gyro drifts.
  BudModel m;
  m.gyro_bias_dps = 0.5;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 120);
  EXPECT_LT(first(msg::HEALTH_SUSPECT), 0);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, HeadingStepWithoutRotationIsInvalidWithinTwoSeconds) {
  // An offset jump: the heading steps by 15 deg at 20 s while the gyro (and head) stay still.
  BudModel m;
  m.yaw_deg = [](double t) { return 40.0 + (t < 10 ? 0.0 : 0.0); };
  m.error_deg = [](double t) { return t < 20 ? 0.0 : 15.0; };
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 30);
  const double t = first(msg::HEALTH_INVALID);
  ASSERT_GT(t, 0);
  EXPECT_GE(t, 20.0);
  // jump_window_s (1 s) + jump_windows·hop (0.75 s) + a packet.
  EXPECT_LE(t, 22.0);
  EXPECT_NE(last()->reason().to_string().find("jump"), std::string::npos) << last()->reason().to_string();
  EXPECT_NEAR(last()->discrepancy_deg(), 15.0, 2.0);
  EXPECT_EQ(last()->calibration_version(), 1u);
}

// A fitter restarted without its state_dir numbers from 1 again, published
// later than the version the monitor judged INVALID: the monitor takes it as
// the calibration in force (no lockout) and starts afresh; a late duplicate
// of the old run, older in version and time, is still stale.
TEST_F(MonitorTest, ARestartedFittersRenumberedCalibrationIsTakenAfresh) {
  BudModel m;
  m.yaw_deg = [](double) { return 40.0; };
  m.error_deg = [](double t) { return t < 20 ? 0.0 : 15.0; };
  m.calibration_version = 3;
  SyntheticBud bud(m);
  msg::Calibration old_run = calibration("u/left", 3);
  old_run.receive_time_ns(100'000'000'000LL);
  monitor_->on_calibration(old_run, bud.t_ns());
  run(bud, 30);
  ASSERT_GT(first(msg::HEALTH_INVALID), 0);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);

  msg::Calibration late = calibration("u/left", 2);
  late.receive_time_ns(50'000'000'000LL);
  monitor_->on_calibration(late, bud.t_ns());
  EXPECT_EQ(rejects_["calibration_stale_version"], 1);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);

  msg::Calibration restarted = calibration("u/left", 1);
  restarted.receive_time_ns(200'000'000'000LL);
  monitor_->on_calibration(restarted, bud.t_ns());
  EXPECT_EQ(rejects_["calibration_stale_version"], 1);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID) << "the verdict on version 3 still held";
}

TEST_F(MonitorTest, SmallHeadingNoiseIsNoJump) {
  BudModel m;
  m.heading_noise_deg = 2.0;  // twice the magnetometer's
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 60);
  EXPECT_LT(first(msg::HEALTH_SUSPECT), 0);
  EXPECT_LT(first(msg::HEALTH_INVALID), 0);
}

TEST_F(MonitorTest, RotationTheMagnetometerOverstatesGoesSuspectThenInvalid) {
  // A wrong offset: the magnetometer shows 1.4x the rotation the gyro measures.
  BudModel m;
  m.yaw_deg = testing::swinging(90, 40, 6);
  m.error_deg = [](double t) { return t < 10 ? 0.0 : 0.4 * 40 * std::sin(2 * M_PI * t / 6); };
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 30);
  const double suspect = first(msg::HEALTH_SUSPECT);
  const double invalid = first(msg::HEALTH_INVALID);
  ASSERT_GT(suspect, 10.0);
  ASSERT_GT(invalid, suspect);
  EXPECT_LT(invalid, 20.0);
  EXPECT_NE(last()->reason().to_string().find("gyro and magnetometer disagree"), std::string::npos);
}

TEST_F(MonitorTest, AProvisionalCalibrationIsInvalidAtItsFirstBadWindow) {
  // The same overstated rotation as above, under a PROVISIONAL calibration
  // (one reference): nothing confirmed it, so one bad window condemns it.
  BudModel m;
  m.yaw_deg = testing::swinging(90, 40, 6);
  m.error_deg = [](double t) { return t < 10 ? 0.0 : 0.4 * 40 * std::sin(2 * M_PI * t / 6); };
  SyntheticBud bud(m);
  monitor_->on_calibration(provisional("u/left", 1), bud.t_ns());
  run(bud, 30);
  const double invalid = first(msg::HEALTH_INVALID);
  ASSERT_GT(invalid, 10.0);
  EXPECT_LT(first(msg::HEALTH_SUSPECT), 0);  // straight to INVALID
  EXPECT_LT(invalid, 14.0);
  EXPECT_EQ(last()->cause(), msg::HEALTH_CAUSE_GYRO);
  EXPECT_NE(last()->reason().to_string().find("provisional: gyro and magnetometer disagree"), std::string::npos)
      << last()->reason().to_string();
}

TEST_F(MonitorTest, ALongAgreeingTurnConfirmsAProvisionalCalibrationOnce) {
  BudModel m;
  m.yaw_deg = [](double t) { return t < 5 ? 0.0 : 80 * std::sin(2 * M_PI * (t - 5) / 6); };
  SyntheticBud bud(m);
  monitor_->on_calibration(provisional("u/left", 1), bud.t_ns());
  run(bud, 30);
  int confirmations = 0;
  for (const auto& [t, h] : health_) confirmations += h.confirmed() ? 1 : 0;
  EXPECT_GE(confirmations, 1);
  const auto it = std::find_if(health_.begin(), health_.end(), [](const auto& p) { return p.second.confirmed(); });
  ASSERT_NE(it, health_.end());
  EXPECT_EQ(it->second.state(), msg::HEALTH_VALID);
  EXPECT_EQ(it->second.calibration_version(), 1u);
  EXPECT_NE(it->second.reason().to_string().find("confirmed"), std::string::npos);
  EXPECT_GT((it->first - kStart) * 1e-9, 5.0);  // only once the head turned
  // A committed calibration is never "confirmed": nothing to confirm.
  reset(MonitorOptions{});
  SyntheticBud again(m);
  monitor_->on_calibration(calibration("u/left", 1), again.t_ns());
  run(again, 30);
  for (const auto& [t, h] : health_) EXPECT_FALSE(h.confirmed());
}

TEST_F(MonitorTest, SuspectClearsAfterAgreeingTurnSpanningEnough) {
  // A brief disagreement (SUSPECT), then the error goes away and the head
  // sweeps ±80 deg with the gyro agreeing: back to VALID.
  MonitorOptions o;
  o.suspect_timeout_s = 0;       // keep it SUSPECT while the head is still,
  o.invalid_windows = 1000;      // and not escalate,
  o.jump_threshold_deg = 90;     // and not take the step for a jump
  reset(o);
  BudModel m;
  m.yaw_deg = [](double t) { return t < 20 ? 0.0 : 80 * std::sin(2 * M_PI * (t - 20) / 6); };
  m.error_deg = [](double t) { return t > 10 && t < 10.7 ? 12.0 * (t - 10) / 0.7 : (t >= 10.7 && t < 12 ? 12.0 : 0.0); };
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 19);
  ASSERT_EQ(monitor_->state("u/left"), msg::HEALTH_SUSPECT);
  run(bud, 20);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  EXPECT_NE(last()->reason().to_string().find("agree again"), std::string::npos) << last()->reason().to_string();
}

TEST_F(MonitorTest, PhoneCheckBeyondThresholdInvalidWithinValid) {
  BudModel m;
  m.yaw_deg = [](double) { return 120.0; };
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1, 2.0f), bud.t_ns());
  run(bud, 5);
  const int64_t t_ref = kStart + 4 * 1'000'000'000LL;
  // Limit 10 + 1·2 = 12 deg: 20 deg off condemns the calibration.
  monitor_->on_reference(reference("u/left", 1, t_ref, 140.0), bud.t_ns());
  collect(bud.t_ns());
  ASSERT_NE(last(), nullptr);
  EXPECT_EQ(last()->state(), msg::HEALTH_INVALID);
  EXPECT_NEAR(last()->discrepancy_deg(), -20.0, 0.5);
  EXPECT_NE(last()->reason().to_string().find("phone check"), std::string::npos);
  // It stays so without the phone's word, whatever the gyro says.
  run(bud, 5);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  // A later reference within 5 + 2 = 7 deg confirms the calibration again.
  monitor_->on_reference(reference("u/left", 2, kStart + 9'000'000'000LL, 117.0), bud.t_ns());
  collect(bud.t_ns());
  EXPECT_EQ(last()->state(), msg::HEALTH_VALID);
  EXPECT_NEAR(last()->discrepancy_deg(), 3.0, 0.5);
}

TEST_F(MonitorTest, PhoneCheckAccountsForTheResidualAndWrapsAroundNorth) {
  BudModel m;
  m.yaw_deg = [](double) { return 355.0; };
  SyntheticBud bud(m);
  // Residual 4 deg: limit 14, confirm 9.
  monitor_->on_calibration(calibration("u/left", 1, 4.0f), bud.t_ns());
  run(bud, 5);
  monitor_->on_reference(reference("u/left", 1, kStart + 4'000'000'000LL, 8.0), bud.t_ns());  // 13 deg across north
  collect(bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  monitor_->on_reference(reference("u/left", 2, kStart + 4'500'000'000LL, 11.0), bud.t_ns());  // 16 deg
  collect(bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
}

TEST_F(MonitorTest, RejectedOrStaleReferencesAreNotChecked) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 5);
  auto r = reference("u/left", 1, kStart + 4'000'000'000LL, 250.0);
  r.accepted(false);
  monitor_->on_reference(r, bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  // No heading at that time (before the data): counted, not judged.
  monitor_->on_reference(reference("u/left", 2, kStart - 60'000'000'000LL, 250.0), bud.t_ns());
  EXPECT_EQ(rejects_["reference_without_heading"], 1);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  // Headings around the reference were computed with version 1, the fitter
  // has published version 2 since (using this reference): no verdict.
  monitor_->on_calibration(calibration("u/left", 2), bud.t_ns());
  monitor_->on_reference(reference("u/left", 3, kStart + 4'000'000'000LL, 250.0), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, NewCalibrationVersionResetsToValid) {
  BudModel m;
  m.error_deg = [](double t) { return t < 10 ? 0.0 : 20.0; };
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 15);
  ASSERT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  health_.clear();
  monitor_->on_calibration(calibration("u/left", 2), bud.t_ns());
  collect(bud.t_ns());
  ASSERT_NE(last(), nullptr);
  EXPECT_EQ(last()->state(), msg::HEALTH_VALID);
  EXPECT_EQ(last()->calibration_version(), 2u);
  // Headings still computed with version 1 say nothing about version 2.
  run(bud, 5);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  // The same version again (a republication) changes nothing.
  monitor_->on_calibration(calibration("u/left", 2), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, VersionSeenInHeadingsIsAdopted) {
  // No calibration sample (late joiner): the headings' version is judged.
  BudModel m;
  m.calibration_version = 7;
  m.error_deg = [](double t) { return t < 10 ? 0.0 : 20.0; };
  SyntheticBud bud(m);
  run(bud, 15);
  ASSERT_NE(last(), nullptr);
  EXPECT_EQ(last()->calibration_version(), 7u);
  EXPECT_EQ(last()->state(), msg::HEALTH_INVALID);
}

TEST_F(MonitorTest, LongGapIsInvalidShortGapSuspect) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 5);
  for (int i = 0; i < 100; ++i) bud.next();  // 5 s of silence
  run(bud, 1);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_SUSPECT);
  for (int i = 0; i < 300; ++i) bud.next();  // 15 s in the case
  run(bud, 1);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  EXPECT_NE(last()->reason().to_string().find("no data"), std::string::npos);
  // A confirming phone check ends the doubt.
  monitor_->on_reference(reference("u/left", 1, bud.t_ns() - 500 * kMs, 100.0), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

// Before any calibration there is nothing to judge, but a stay in the case
// may change the offsets the fitter is collecting references for: the gap is
// published, against version 0, and the short one is not.
TEST_F(MonitorTest, LongGapBeforeAnyCalibrationIsPublishedForTheFitter) {
  BudModel m;
  m.calibration_version = 0;  // the heading stage has no calibration either
  SyntheticBud bud(m);
  run(bud, 5);
  for (int i = 0; i < 100; ++i) bud.next();  // 5 s of silence: nothing to say
  run(bud, 1);
  EXPECT_EQ(last(), nullptr);
  for (int i = 0; i < 300; ++i) bud.next();  // 15 s in the case
  run(bud, 1);
  ASSERT_NE(last(), nullptr);
  EXPECT_EQ(last()->state(), msg::HEALTH_INVALID);
  EXPECT_EQ(last()->cause(), msg::HEALTH_CAUSE_GAP);
  EXPECT_EQ(last()->calibration_version(), 0u);
  EXPECT_NE(last()->reason().to_string().find("older references"), std::string::npos);
  // A calibration then starts from VALID as always.
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, AudioChangeInvalidatesAndPhoneCannotClearIt) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 3);
  msg::MagBatch b;
  b.device_id("u/left");
  monitor_->on_mag(b, bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  b.audio_active(true);
  b.radio_active(true);
  monitor_->on_mag(b, bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  run(bud, 2);
  monitor_->on_reference(reference("u/left", 1, bud.t_ns() - 500 * kMs, 100.0), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  monitor_->on_calibration(calibration("u/left", 2), bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);

  MonitorOptions o;
  o.invalidate_on_audio_change = false;
  reset(o);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  b.audio_active(false);
  monitor_->on_mag(b, bud.t_ns());
  b.audio_active(true);
  monitor_->on_mag(b, bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, StreamingIsARadioCauseAndQuietLeavesItUnverifiedUntilThePhoneAgrees) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 3);
  msg::MagBatch b;
  b.device_id("u/left");
  auto batch_at = [&](int64_t t, bool radio) {
    b.samples().clear();
    msg::MagSample s;
    s.sample_time_ns(t);
    s.x_ut(20);
    b.samples().push_back(s);
    b.radio_active(radio);
    b.audio_active(radio);
    monitor_->on_mag(b, t);
    collect(t);
  };
  int64_t t = bud.t_ns();
  batch_at(t, false);
  batch_at(t += 50 * kMs, true);
  ASSERT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  ASSERT_NE(last(), nullptr);
  EXPECT_EQ(last()->cause(), msg::HEALTH_CAUSE_RADIO);  // the fitter keeps the calibration
  // Quiet for less than radio_recover_s (10 s): still streaming's verdict.
  batch_at(t += 1000 * kMs, false);
  batch_at(t += 8000 * kMs, false);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  // Quiet for 10 s: the interference is gone, but nothing was watched meanwhile.
  batch_at(t += 2000 * kMs, false);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  EXPECT_EQ(last()->cause(), msg::HEALTH_CAUSE_RADIO);
  EXPECT_NE(last()->reason().to_string().find("unverified"), std::string::npos) << last()->reason().to_string();
  // An agreeing phone check confirms it (unlike during streaming, see above).
  run(bud, 2);
  monitor_->on_reference(reference("u/left", 1, bud.t_ns() - 500 * kMs, 100.0), bud.t_ns());
  collect(bud.t_ns());
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  EXPECT_EQ(last()->cause(), msg::HEALTH_CAUSE_NONE);
}

TEST_F(MonitorTest, TheFieldWindowStaysBoundedWhileNothingJudgesIt) {
  // Two minutes of music no interference model covers: the calibration is held
  // INVALID and the field-drift check does not judge, but the magnetometer
  // goes on. Its window keeps field_drift_window_s (4 s) of 100 Hz samples,
  // not all 12,000 of them.
  SyntheticBud bud(BudModel{});
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  run(bud, 3);
  int64_t t = bud.t_ns();
  size_t largest = 0;
  for (int i = 0; i < 2400; ++i) {  // 50 ms batches of 5 samples
    msg::MagBatch b;
    b.device_id("u/left");
    b.audio_active(i > 0);  // music starts after a first quiet batch: an edge
    b.radio_active(i > 0);
    for (int k = 0; k < 5; ++k) {
      msg::MagSample m;
      m.sample_time_ns(t + k * 10 * kMs);
      m.x_ut(20);
      m.z_ut(-45);
      b.samples().push_back(m);
    }
    monitor_->on_mag(b, t);
    collect(t);
    largest = std::max(largest, monitor_->field_records("u/left"));
    t += 50 * kMs;
  }
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_INVALID);
  EXPECT_GT(largest, 300u);  // the window was filled
  EXPECT_LE(largest, 410u) << largest;
}

TEST_F(MonitorTest, FieldMagnitudeStepWithoutHeadingChangeIsInvalid) {
  // An offset jump along the field: the heading holds, |B| steps by 8 uT.
  BudModel m;
  m.heading_noise_deg = 0.5;
  SyntheticBud bud(m);
  auto cal = calibration("u/left", 1);
  cal.offset_x_ut(10);
  monitor_->on_calibration(cal, bud.t_ns());
  for (int i = 0; i < 400; ++i) {  // 20 s
    const int64_t now = bud.t_ns() + 60 * kMs;
    msg::MagBatch b;
    b.device_id("u/left");
    const double bz = bud.t_s() < 10 ? -46.0 : -54.0;
    for (const auto& h : bud.headings()) {
      msg::MagSample s;
      s.sample_time_ns(h.sample_time_ns());
      s.x_ut(10.0f + 19.0f);
      s.z_ut(static_cast<float>(bz));
      b.samples().push_back(s);
    }
    monitor_->on_mag(b, now);
    for (const auto& h : bud.headings()) monitor_->on_heading(h, now);
    monitor_->on_imu(bud.imu(), now);
    collect(bud.t_ns());
    bud.next();
  }
  const double t = first(msg::HEALTH_INVALID);
  ASSERT_GT(t, 10.0);
  EXPECT_LT(t, 12.0);
  EXPECT_NE(last()->reason().to_string().find("magnitude"), std::string::npos) << last()->reason().to_string();
}

TEST_F(MonitorTest, PeriodicTickPublishesEveryCalibratedDevice) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 1), bud.t_ns());
  monitor_->on_calibration(calibration("u/right", 3), bud.t_ns());
  monitor_->take_health();
  monitor_->tick(bud.t_ns());
  auto out = monitor_->take_health();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].device_id().to_string(), "u/left");
  EXPECT_EQ(out[1].calibration_version(), 3u);
  EXPECT_EQ(out[1].state(), msg::HEALTH_VALID);
}

TEST_F(MonitorTest, BadInputsAreCountedNotUsed) {
  BudModel m;
  SyntheticBud bud(m);
  monitor_->on_calibration(calibration("u/left", 2), bud.t_ns());
  run(bud, 2);
  const int64_t now = bud.t_ns();

  auto h = bud.headings()[0];
  h.heading_deg(std::numeric_limits<float>::quiet_NaN());
  monitor_->on_heading(h, now);
  EXPECT_EQ(rejects_["heading_not_finite"], 1);
  h = bud.headings()[0];
  h.heading_deg(400.0f);
  monitor_->on_heading(h, now);
  EXPECT_EQ(rejects_["heading_out_of_range"], 1);
  h = bud.headings()[0];
  h.sample_time_ns(kStart);  // long past
  monitor_->on_heading(h, now);
  EXPECT_EQ(rejects_["heading_time_backwards"], 1);

  auto imu = bud.imu();
  imu.samples()[0].gyro_z_radps(std::numeric_limits<float>::infinity());
  imu.samples()[1].sample_time_ns(kStart);
  monitor_->on_imu(imu, now);
  EXPECT_EQ(rejects_["imu_not_finite"], 1);
  EXPECT_EQ(rejects_["imu_time_backwards"], 1);

  msg::MagBatch mag;
  mag.device_id("u/left");
  msg::MagSample s;
  s.sample_time_ns(now);
  s.x_ut(std::numeric_limits<float>::quiet_NaN());
  mag.samples().push_back(s);
  monitor_->on_mag(mag, now);
  EXPECT_EQ(rejects_["mag_not_finite"], 1);

  auto bad = bud.headings()[0];
  bad.device_id("nobody");
  monitor_->on_heading(bad, now);
  bad.device_id("u/middle");
  monitor_->on_heading(bad, now);
  EXPECT_EQ(rejects_["bad_device_id"], 2);

  monitor_->on_calibration(calibration("u/left", 1), now);
  EXPECT_EQ(rejects_["calibration_stale_version"], 1);
  auto nan_cal = calibration("u/left", 3);
  nan_cal.offset_y_ut(std::numeric_limits<float>::quiet_NaN());
  monitor_->on_calibration(nan_cal, now);
  EXPECT_EQ(rejects_["calibration_invalid_values"], 1);

  auto ref = reference("u/left", 1, now, std::numeric_limits<float>::quiet_NaN());
  monitor_->on_reference(ref, now);
  EXPECT_EQ(rejects_["reference_invalid_values"], 1);
  monitor_->on_reference(reference("u/left", 5, now - 500 * kMs, 100.0), now);
  monitor_->on_reference(reference("u/left", 5, now - 500 * kMs, 100.0), now);
  EXPECT_EQ(rejects_["reference_duplicate"], 1);

  // None of it disturbed the verdict or the version.
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  run(bud, 5);
  EXPECT_EQ(monitor_->state("u/left"), msg::HEALTH_VALID);
  EXPECT_EQ(monitor_->device_count(), 1u);
}

}  // namespace
}  // namespace earmag::drift
