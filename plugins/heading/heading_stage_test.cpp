// The heading stage's validity rules and input rejections, on the compass
// attitude (the rules are the estimator's only where a test says so), and the
// orientation filter's part: convergence, a new calibration, coasting through
// a disturbance, the orientation topic.
#include "heading_stage.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <functional>

#include <cmath>
#include <limits>
#include <map>

namespace earmag::heading {
namespace {

StageOptions compass() {
  StageOptions o;
  o.estimator = StageOptions::Estimator::kCompass;
  return o;
}

class StageTest : public ::testing::Test {
 protected:
  StageTest() : stage_(compass(), [this](const char* r) { ++rejects_[r]; }) {}

  static msg::ImuBatch level_imu(const std::string& dev, int64_t t0, int n = 5) {
    msg::ImuBatch b;
    b.device_id(dev);
    for (int i = 0; i < n; ++i) {
      msg::ImuSample s;
      s.sample_time_ns(t0 + i * 10'000'000LL);
      s.accel_z_mps2(9.81f);
      b.samples().push_back(s);
    }
    return b;
  }
  // Level, facing heading h, with offset b added to the reading.
  static msg::MagBatch mag(const std::string& dev, int64_t t, double h_deg,
                           Eigen::Vector3d b = Eigen::Vector3d::Zero()) {
    const double h = h_deg * M_PI / 180;
    msg::MagBatch m;
    m.device_id(dev);
    m.user_id(dev.substr(0, dev.find('/')));
    msg::MagSample s;
    s.sample_time_ns(t);
    s.x_ut(static_cast<float>(19 * std::cos(h) + b.x()));
    s.y_ut(static_cast<float>(19 * std::sin(h) + b.y()));
    s.z_ut(static_cast<float>(-46 + b.z()));
    m.samples().push_back(s);
    return m;
  }
  static msg::Calibration cal(const std::string& dev, uint32_t version, msg::CalibrationState st,
                              Eigen::Vector3d b = Eigen::Vector3d::Zero()) {
    msg::Calibration c;
    c.device_id(dev);
    c.version(version);
    c.state(st);
    c.offset_x_ut(static_cast<float>(b.x()));
    c.offset_y_ut(static_cast<float>(b.y()));
    c.offset_z_ut(static_cast<float>(b.z()));
    c.scale_ratio(1.0f);
    c.residual_deg(1.0f);
    return c;
  }
  // PROVISIONAL, usable, with the fitter's heading sigma.
  static msg::Calibration usable_provisional(const std::string& dev, uint32_t version, float sigma_deg) {
    msg::Calibration c = cal(dev, version, msg::CALIBRATION_PROVISIONAL);
    c.usable(true);
    c.heading_sigma_deg(sigma_deg);
    return c;
  }
  // The heading of a level bud facing 10 deg at t_ns, its IMU just before: one sample.
  msg::Heading level_heading_at(const std::string& dev, int64_t t_ns) {
    stage_.on_imu(level_imu(dev, t_ns), 0);
    auto out = stage_.on_mag(mag(dev, t_ns + 5'000'000, 10), 0);
    EXPECT_EQ(out.size(), 1u);
    return out.empty() ? msg::Heading{} : out[0];
  }

  std::map<std::string, int> rejects_;
  HeadingStage stage_;
};

TEST_F(StageTest, NoGravityYetIsInvalid) {
  auto out = stage_.on_mag(mag("u/left", 1000, 30), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].valid());
  EXPECT_EQ(out[0].invalid_reason(), msg::HEADING_NO_GRAVITY);
}

TEST_F(StageTest, NoCalibrationIsInvalidButStillComputed) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 30), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].valid());
  EXPECT_EQ(out[0].invalid_reason(), msg::HEADING_NO_CALIBRATION);
  EXPECT_NEAR(out[0].heading_deg(), 30, 1e-3);
  EXPECT_EQ(out[0].calibration_version(), 0u);
}

TEST_F(StageTest, CommittedCalibrationRemovesOffsets) {
  const Eigen::Vector3d b(30, -20, 10);
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 3, msg::CALIBRATION_COMMITTED, b), 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 123, b), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid());
  EXPECT_NEAR(out[0].heading_deg(), 123, 1e-3);
  EXPECT_EQ(out[0].calibration_version(), 3u);
  EXPECT_GT(out[0].uncertainty_deg(), 0.9f);  // at least the calibration residual
  EXPECT_LT(out[0].uncertainty_deg(), 5.0f);
}

TEST_F(StageTest, FacingHeadingRemovesTheMountingYaw) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  msg::Calibration c = cal("u/left", 1, msg::CALIBRATION_COMMITTED);
  c.facing_offset_deg(4.0f);
  stage_.on_calibration(c, 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 2), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].heading_deg(), 2.0, 1e-3);
  EXPECT_NEAR(out[0].facing_heading_deg(), 358.0, 1e-3);
}

TEST_F(StageTest, DroppedCalibrationAndInvalidHealthInvalidate) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 1, msg::CALIBRATION_COMMITTED), 0);
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(msg::HEALTH_INVALID);
  h.calibration_version(1);
  stage_.on_health(h, 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 10), 0);
  EXPECT_EQ(out.at(0).invalid_reason(), msg::HEADING_HEALTH_INVALID);
  // A newer calibration supersedes the verdict on the old one.
  stage_.on_calibration(cal("u/left", 2, msg::CALIBRATION_COMMITTED), 0);
  out = stage_.on_mag(mag("u/left", 41'000'000, 10), 0);
  EXPECT_TRUE(out.at(0).valid());
  stage_.on_calibration(cal("u/left", 3, msg::CALIBRATION_DROPPED), 0);
  out = stage_.on_mag(mag("u/left", 42'000'000, 10), 0);
  EXPECT_EQ(out.at(0).invalid_reason(), msg::HEADING_CALIBRATION_DROPPED);
}

TEST_F(StageTest, SuspectHealthStaysValidWithTheDiscrepancyInItsUncertainty) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 2, msg::CALIBRATION_COMMITTED), 0);
  const float plain = stage_.on_mag(mag("u/left", 10'000'000, 30), 0)[0].uncertainty_deg();
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(msg::HEALTH_SUSPECT);
  h.calibration_version(2);
  h.discrepancy_deg(-12.0f);
  stage_.on_health(h, 0);
  auto out = stage_.on_mag(mag("u/left", 20'000'000, 30), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid());
  EXPECT_NEAR(out[0].uncertainty_deg(), std::hypot(plain, 12.0f), 1e-3);
  h.state(msg::HEALTH_VALID);
  stage_.on_health(h, 0);
  EXPECT_NEAR(stage_.on_mag(mag("u/left", 30'000'000, 30), 0)[0].uncertainty_deg(), plain, 1e-6);
}

TEST_F(StageTest, StaleCalibrationVersionIgnored) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 5, msg::CALIBRATION_COMMITTED), 0);
  stage_.on_calibration(cal("u/left", 4, msg::CALIBRATION_DROPPED), 0);
  EXPECT_EQ(rejects_["calibration_stale_version"], 1);
  // The late DROPPED of version 4 was not applied: version 5 still holds.
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 10), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid());
  EXPECT_EQ(out[0].calibration_version(), 5u);
}

// A fitter restarted without its state_dir numbers from 1 again: its later
// publication is taken over the higher number held (no lockout), and verdicts
// on the old numbering are forgotten. A sample of the old run arriving late
// may win once (a higher version is newer whatever the clocks say); the new
// run's next publication takes over again. Older in both is stale.
TEST_F(StageTest, ARestartedFittersRenumberedCalibrationIsTakenAndOldVerdictsForgotten) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  const auto published = [&](uint32_t version, msg::CalibrationState st, int64_t at_s) {
    msg::Calibration c = cal("u/left", version, st);
    c.receive_time_ns(at_s * 1'000'000'000LL);
    stage_.on_calibration(c, 0);
  };
  const auto version_now = [&](int64_t t_ns) {
    auto out = stage_.on_mag(mag("u/left", t_ns, 10), 0);
    return out.empty() ? ~0u : out[0].calibration_version();
  };
  published(7, msg::CALIBRATION_COMMITTED, 100);
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(msg::HEALTH_INVALID);
  h.calibration_version(7);
  stage_.on_health(h, 0);
  EXPECT_EQ(stage_.on_mag(mag("u/left", 10'000'000, 10), 0).at(0).invalid_reason(), msg::HEADING_HEALTH_INVALID);

  published(5, msg::CALIBRATION_DROPPED, 90);  // older in both: stale
  EXPECT_EQ(rejects_["calibration_stale_version"], 1);

  published(1, msg::CALIBRATION_COMMITTED, 200);  // the restarted fitter
  auto out = stage_.on_mag(mag("u/left", 20'000'000, 10), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid()) << "the verdict on version 7 still held";
  EXPECT_EQ(out[0].calibration_version(), 1u);

  published(6, msg::CALIBRATION_COMMITTED, 150);  // the old run's, late
  EXPECT_EQ(version_now(30'000'000), 6u);
  published(2, msg::CALIBRATION_COMMITTED, 220);  // the new run goes on
  EXPECT_EQ(version_now(40'000'000), 2u);

  // A rogue high version from the authorised writer does not lock it out either.
  published(4242, msg::CALIBRATION_DROPPED, 230);
  published(3, msg::CALIBRATION_COMMITTED, 240);
  out = stage_.on_mag(mag("u/left", 50'000'000, 10), 0);
  EXPECT_TRUE(out.at(0).valid());
  EXPECT_EQ(out.at(0).calibration_version(), 3u);
}

TEST_F(StageTest, ProvisionalCalibrationIsNotValid) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 1, msg::CALIBRATION_PROVISIONAL), 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 10), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].valid());
  EXPECT_EQ(out[0].invalid_reason(), msg::HEADING_CALIBRATION_PROVISIONAL);
}

TEST_F(StageTest, AUsableProvisionalCalibrationGivesValidHeadingsMarkedProvisionalWithItsSigma) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(usable_provisional("u/left", 1, 6.5f), 0);
  auto out = stage_.on_mag(mag("u/left", 40'000'000, 10), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid());
  EXPECT_TRUE(out[0].provisional());
  EXPECT_EQ(out[0].invalid_reason(), msg::HEADING_OK);
  EXPECT_GE(out[0].uncertainty_deg(), 6.5f);  // the calibration's sigma, not its residual of 1
  // Committed: valid, no longer provisional.
  msg::Calibration done = cal("u/left", 2, msg::CALIBRATION_COMMITTED);
  stage_.on_calibration(done, 0);
  out = stage_.on_mag(mag("u/left", 50'000'000, 10), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].valid());
  EXPECT_FALSE(out[0].provisional());
  EXPECT_LT(out[0].uncertainty_deg(), 6.5f);
}

TEST_F(StageTest, AProvisionalCalibrationIsTrustedForProvisionalValidSecondsThenWaitsForItsCommit) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(usable_provisional("u/left", 1, 6.0f), 0);
  auto at = [&](int64_t t_ns) { return level_heading_at("u/left", t_ns); };
  EXPECT_TRUE(at(40'000'000).valid());
  EXPECT_TRUE(at(4'000'000'000).valid());  // within the default 5 s
  const msg::Heading late = at(6'000'000'000);
  EXPECT_FALSE(late.valid());
  EXPECT_EQ(late.invalid_reason(), msg::HEADING_CALIBRATION_PROVISIONAL);
  // The commit makes it valid again.
  stage_.on_calibration(cal("u/left", 2, msg::CALIBRATION_COMMITTED), 0);
  EXPECT_TRUE(at(6'100'000'000).valid());
}

TEST_F(StageTest, TheDriftMonitorsConfirmationKeepsAProvisionalCalibrationTrusted) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(usable_provisional("u/left", 3, 6.0f), 0);
  auto at = [&](int64_t t_ns) { return level_heading_at("u/left", t_ns).valid(); };
  EXPECT_TRUE(at(40'000'000));
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(msg::HEALTH_VALID);
  h.calibration_version(2);  // another version's confirmation says nothing of this one
  h.confirmed(true);
  stage_.on_health(h, 0);
  EXPECT_TRUE(at(4'000'000'000));
  EXPECT_FALSE(at(6'000'000'000));
  h.calibration_version(3);
  stage_.on_health(h, 0);
  EXPECT_TRUE(at(6'100'000'000));
  EXPECT_TRUE(at(60'000'000'000));
}

TEST_F(StageTest, ACalibrationWithANonFiniteSigmaIsRejected) {
  msg::Calibration c = cal("u/left", 1, msg::CALIBRATION_PROVISIONAL);
  c.usable(true);
  c.heading_sigma_deg(std::numeric_limits<float>::quiet_NaN());
  stage_.on_calibration(c, 0);
  c.heading_sigma_deg(-1.0f);
  stage_.on_calibration(c, 0);
  EXPECT_EQ(rejects_["calibration_invalid_values"], 2);
}

TEST_F(StageTest, OutOfRangeEnumsRejected) {
  msg::Calibration c = cal("u/left", 1, msg::CALIBRATION_COMMITTED);
  c.state(static_cast<msg::CalibrationState>(7));
  stage_.on_calibration(c, 0);
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(static_cast<msg::HealthState>(9));
  stage_.on_health(h, 0);
  EXPECT_EQ(rejects_["calibration_invalid_values"], 1);
  EXPECT_EQ(rejects_["health_invalid"], 1);
}

TEST_F(StageTest, HeadingJustBelow360StaysBelow360) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  stage_.on_calibration(cal("u/left", 1, msg::CALIBRATION_COMMITTED), 0);
  // -1e-6 degrees: the double is 359.999999, which rounds to 360.0f.
  auto out = stage_.on_mag(mag("u/left", 40'000'000, -1e-6), 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_GE(out[0].heading_deg(), 0.0f);
  EXPECT_LT(out[0].heading_deg(), 360.0f);
}

TEST_F(StageTest, FarFutureSampleDoesNotWedgeTheDevice) {
  const int64_t now = 1'000'000'000'000'000'000LL;  // 2001-09-09
  stage_.on_imu(level_imu("u/left", now), now);
  stage_.on_calibration(cal("u/left", 1, msg::CALIBRATION_COMMITTED), now);
  EXPECT_TRUE(stage_.on_mag(mag("u/left", now + 3'000'000'000'000'000'000LL, 10), now).empty());
  EXPECT_EQ(rejects_["mag_time_implausible"], 1);
  EXPECT_EQ(stage_.on_mag(mag("u/left", now + 40'000'000, 10), now).size(), 1u);
}

TEST_F(StageTest, ClockResetAcceptedAfterARunOfBackwardSamples) {
  StageOptions o = compass();
  o.time_reset_after = 3;
  HeadingStage st(o, [this](const char* r) { ++rejects_[r]; });
  st.on_imu(level_imu("u/left", 100'000'000'000LL), 100'000'000'000LL);
  EXPECT_EQ(st.on_mag(mag("u/left", 100'040'000'000LL, 10), 0).size(), 1u);
  EXPECT_TRUE(st.on_mag(mag("u/left", 1'000'000, 10), 0).empty());
  EXPECT_TRUE(st.on_mag(mag("u/left", 2'000'000, 10), 0).empty());
  EXPECT_EQ(st.on_mag(mag("u/left", 3'000'000, 10), 0).size(), 1u);  // third in a row: reset
  EXPECT_EQ(rejects_["mag_time_backwards"], 2);
  EXPECT_EQ(rejects_["mag_time_reset"], 1);
}

TEST_F(StageTest, UserIdMustMatchTheDevice) {
  msg::MagBatch m = mag("u/left", 1, 10);
  m.user_id("someone-else");
  EXPECT_TRUE(stage_.on_mag(m, 0).empty());
  EXPECT_EQ(rejects_["user_mismatch"], 1);
  m.user_id("");  // filled in from the device id
  stage_.on_imu(level_imu("u/left", 0), 0);
  m.samples()[0].sample_time_ns(40'000'000);
  auto out = stage_.on_mag(m, 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].user_id().to_string(), "u");
}

TEST_F(StageTest, IdleDevicesMakeRoomWhenTheTableIsFull) {
  StageOptions o = compass();
  o.max_devices = 1;
  o.device_idle_timeout_s = 10;
  HeadingStage st(o, [this](const char* r) { ++rejects_[r]; });
  st.on_imu(level_imu("a/left", 0), 0);
  st.on_imu(level_imu("b/left", 0), 5'000'000'000LL);  // a silent 5 s: not yet
  EXPECT_EQ(rejects_["too_many_devices"], 1);
  st.on_imu(level_imu("b/left", 20'000'000'000LL), 20'000'000'000LL);  // a silent 20 s: evicted
  EXPECT_EQ(rejects_["device_evicted_idle"], 1);
  EXPECT_EQ(st.device_count(), 1u);
}

TEST_F(StageTest, NanAndOutOfRangeSamplesRejected) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  msg::MagBatch m = mag("u/left", 40'000'000, 10);
  m.samples()[0].x_ut(std::numeric_limits<float>::quiet_NaN());
  EXPECT_TRUE(stage_.on_mag(m, 0).empty());
  m.samples()[0].x_ut(5000.0f);
  EXPECT_TRUE(stage_.on_mag(m, 0).empty());
  EXPECT_EQ(rejects_["mag_not_finite"], 1);
  EXPECT_EQ(rejects_["mag_out_of_range"], 1);

  msg::ImuBatch imu = level_imu("u/left", 100'000'000, 1);
  imu.samples()[0].gyro_x_radps(std::numeric_limits<float>::infinity());
  stage_.on_imu(imu, 0);
  EXPECT_EQ(rejects_["imu_not_finite"], 1);
}

TEST_F(StageTest, TimeGoingBackwardsRejected) {
  stage_.on_imu(level_imu("u/left", 0), 0);
  EXPECT_EQ(stage_.on_mag(mag("u/left", 40'000'000, 10), 0).size(), 1u);
  EXPECT_TRUE(stage_.on_mag(mag("u/left", 30'000'000, 10), 0).empty());
  EXPECT_TRUE(stage_.on_mag(mag("u/left", 40'000'000, 10), 0).empty());  // duplicate
  EXPECT_EQ(rejects_["mag_time_backwards"], 2);
  stage_.on_imu(level_imu("u/left", 0, 1), 0);
  EXPECT_EQ(rejects_["imu_time_backwards"], 1);
}

TEST_F(StageTest, UnknownDeviceIdsRejected) {
  EXPECT_TRUE(stage_.on_mag(mag("nobody", 1, 10), 0).empty());
  EXPECT_TRUE(stage_.on_mag(mag("u/middle", 1, 10), 0).empty());
  EXPECT_TRUE(stage_.on_mag(mag("/left", 1, 10), 0).empty());
  EXPECT_EQ(rejects_["bad_device_id"], 3);
  EXPECT_EQ(stage_.device_count(), 0u);
}

TEST_F(StageTest, DeviceBoundHolds) {
  StageOptions o = compass();
  o.max_devices = 2;
  HeadingStage small(o, [this](const char* r) { ++rejects_[r]; });
  small.on_imu(level_imu("a/left", 0), 0);
  small.on_imu(level_imu("b/left", 0), 0);
  small.on_imu(level_imu("c/left", 0), 0);
  EXPECT_EQ(small.device_count(), 2u);
  EXPECT_EQ(rejects_["too_many_devices"], 1);
}

TEST_F(StageTest, InvalidCalibrationValuesRejected) {
  msg::Calibration c = cal("u/left", 1, msg::CALIBRATION_COMMITTED);
  c.scale_ratio(std::numeric_limits<float>::quiet_NaN());
  stage_.on_calibration(c, 0);
  c.scale_ratio(1.0f);
  c.offset_y_ut(std::numeric_limits<float>::infinity());
  stage_.on_calibration(c, 0);
  EXPECT_EQ(rejects_["calibration_invalid_values"], 2);
}


namespace {
// A level bud at heading h(t), fed IMU and one magnetometer sample every 50 ms
// over [t0, t1); `extra` is added to the field (a magnet, a slow drift).
struct FieldRun {
  int valid = 0, anomaly = 0, other = 0;
};
FieldRun feed_field(HeadingStage& st, double t0_s, double t1_s, const std::function<double(double)>& heading,
                    const std::function<Eigen::Vector3d(double)>& extra) {
  FieldRun r;
  for (double t = t0_s; t < t1_s; t += 0.05) {
    const auto ns = static_cast<int64_t>(std::llround(t * 1e9));
    msg::ImuBatch imu;
    imu.device_id("u/left");
    msg::ImuSample s;
    s.sample_time_ns(ns);
    s.accel_z_mps2(9.81f);
    imu.samples().push_back(s);
    st.on_imu(imu, ns);
    const double h = heading(t) * M_PI / 180;
    const Eigen::Vector3d f = Eigen::Vector3d(19 * std::cos(h), 19 * std::sin(h), -46) + extra(t);
    msg::MagBatch m;
    m.device_id("u/left");
    m.user_id("u");
    msg::MagSample ms;
    ms.sample_time_ns(ns + 1'000'000);
    ms.x_ut(static_cast<float>(f.x()));
    ms.y_ut(static_cast<float>(f.y()));
    ms.z_ut(static_cast<float>(f.z()));
    m.samples().push_back(ms);
    for (const auto& out : st.on_mag(m, ns))
      (out.valid() ? r.valid : out.invalid_reason() == msg::HEADING_FIELD_ANOMALY ? r.anomaly : r.other)++;
  }
  return r;
}
}  // namespace

// A magnet near the head changes the calibrated |B| at once: those headings
// are invalid (HEADING_FIELD_ANOMALY) until it goes. Turning the head, a slow
// drift of the field and a refit that moves the offsets little do not.
TEST_F(StageTest, ASuddenChangeOfTheFieldMagnitudeIsAnAnomaly) {
  msg::Calibration c;
  c.device_id("u/left");
  c.version(1);
  c.state(msg::CALIBRATION_COMMITTED);
  c.scale_ratio(1.0f);
  stage_.on_calibration(c, 0);
  auto turn = [](double t) { return 10.0 * t; };
  auto none = [](double) { return Eigen::Vector3d::Zero().eval(); };
  FieldRun r = feed_field(stage_, 0, 30, turn, none);
  EXPECT_EQ(r.anomaly + r.other, 0);
  // 6 uT of drift over 60 s: followed, never an anomaly.
  r = feed_field(stage_, 30, 90, turn, [](double t) { return Eigen::Vector3d(0, 0, 0.1 * (t - 30)); });
  EXPECT_EQ(r.anomaly, 0);
  // A refit, offsets 0.5 uT apart: what was learnt stays.
  c.version(2);
  c.offset_x_ut(0.5f);
  stage_.on_calibration(c, 0);
  // A magnet: 12 uT along z for 5 s.
  r = feed_field(stage_, 90, 95, turn, [](double) { return Eigen::Vector3d(0.5, 0, 6 + 12).eval(); });
  EXPECT_EQ(r.valid, 0);
  EXPECT_EQ(r.anomaly, 100);
  EXPECT_EQ(rejects_["heading_field_anomaly"], 100);
  // Gone again: valid.
  r = feed_field(stage_, 95, 100, turn, [](double) { return Eigen::Vector3d(0.5, 0, 6).eval(); });
  EXPECT_EQ(r.valid, 100);
  // A change that stays (a bud re-magnetised along its field): after
  // field_anomaly_relearn_s it is the new normal, not an anomaly for ever.
  r = feed_field(stage_, 100, 140, turn, [](double) { return Eigen::Vector3d(0.5, 0, 6 + 12).eval(); });
  EXPECT_EQ(r.anomaly, 600);  // 30 s at 20 Hz; the next sample relearns and is valid
  EXPECT_GE(r.valid, 190);  // the last 10 s
}

// --- the orientation filter (the `heading` plugin's attitude) ---

// A level bud turning about the vertical as a bridge reports it: IMU at
// 100 Hz and the magnetometer at 50 Hz, each in 50 ms batches. raw = the
// Earth's field in the body (19 uT horizontal, 46 down) + offset + extra(t).
struct TurningBud {
  std::function<double(double)> rate_dps = [](double t) { return 40.0 * std::sin(0.5 * t); };
  std::function<Eigen::Vector3d(double)> extra = [](double) { return Eigen::Vector3d::Zero().eval(); };
  Eigen::Vector3d offset_ut = Eigen::Vector3d::Zero();
  double heading_deg = 0;  // true, of the x axis, clockwise from north
  double t_s = 0;
  std::vector<msg::Heading> headings;
  std::vector<double> truth;  // true heading of each of `headings`
  std::vector<msg::Orientation> orientations;

  Eigen::Vector3d field(double h_deg, double t) const {
    const double h = h_deg * M_PI / 180;
    return Eigen::Vector3d(19 * std::cos(h), 19 * std::sin(h), -46) + offset_ut + extra(t);
  }
  void run(HeadingStage& st, double until_s) {
    headings.clear();
    truth.clear();
    for (; t_s < until_s - 1e-9; t_s += 0.05) {
      msg::ImuBatch imu;
      imu.device_id("u/left");
      msg::MagBatch mag;
      mag.device_id("u/left");
      mag.user_id("u");
      std::vector<double> mag_truth;
      for (int k = 0; k < 5; ++k) {
        const double t = t_s + 0.01 * k;
        const auto ns = static_cast<int64_t>(std::llround(t * 1e9)) + 1'000'000'000LL;
        msg::ImuSample s;
        s.sample_time_ns(ns);
        s.accel_z_mps2(9.81f);
        // Heading grows clockwise: a negative turn about up.
        s.gyro_z_radps(static_cast<float>(-rate_dps(t) * M_PI / 180));
        imu.samples().push_back(s);
        if (k % 2 == 0) {
          const Eigen::Vector3d f = field(heading_deg, t);
          msg::MagSample m;
          m.sample_time_ns(ns);
          m.x_ut(static_cast<float>(f.x()));
          m.y_ut(static_cast<float>(f.y()));
          m.z_ut(static_cast<float>(f.z()));
          mag.samples().push_back(m);
          mag_truth.push_back(heading_deg);
        }
        heading_deg = domain::wrap_360(heading_deg + rate_dps(t) * 0.01);
      }
      const auto now = imu.samples().back().sample_time_ns();
      if (auto o = st.on_imu(imu, now)) orientations.push_back(*o);
      for (const auto& h : st.on_mag(mag, now)) headings.push_back(h);
      truth.insert(truth.end(), mag_truth.begin(), mag_truth.end());
    }
  }
  // Largest |error| of the valid headings (and of their magnetometer-only heading).
  double worst_valid_error(bool magnetometer = false) const {
    double worst = 0;
    for (size_t i = 0; i < headings.size(); ++i)
      if (headings[i].valid())
        worst = std::max(worst, std::abs(domain::angle_diff_deg(magnetometer ? headings[i].mag_heading_deg()
                                                                     : headings[i].heading_deg(), truth[i])));
    return worst;
  }
  int count(msg::HeadingInvalidReason r) const {
    int n = 0;
    for (const auto& h : headings) n += h.invalid_reason() == r;
    return n;
  }
};

msg::Calibration committed(uint32_t version, const Eigen::Vector3d& offset) {
  msg::Calibration c;
  c.device_id("u/left");
  c.version(version);
  c.state(msg::CALIBRATION_COMMITTED);
  c.offset_x_ut(static_cast<float>(offset.x()));
  c.offset_y_ut(static_cast<float>(offset.y()));
  c.offset_z_ut(static_cast<float>(offset.z()));
  c.scale_ratio(1.0f);
  c.residual_deg(1.0f);
  return c;
}

class FilterStageTest : public ::testing::Test {
 protected:
  FilterStageTest() : stage_(StageOptions{}, [this](const char* r) { ++rejects_[r]; }) {}
  std::map<std::string, int> rejects_;
  HeadingStage stage_;
  TurningBud bud_;
};

TEST_F(FilterStageTest, ConvergesThenGivesValidAccurateHeadings) {
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(stage_, 0.3);
  ASSERT_FALSE(bud_.headings.empty());
  EXPECT_EQ(bud_.count(msg::HEADING_OK), 0);  // still settling
  EXPECT_GT(bud_.count(msg::HEADING_CONVERGING) + bud_.count(msg::HEADING_NO_GRAVITY), 0);
  // The tilt's inertial low-pass fills over tau_acc_s (3 s), the heading 0.5 s after.
  bud_.run(stage_, 4.0);
  EXPECT_GT(bud_.count(msg::HEADING_OK), 0);
  bud_.run(stage_, 20);
  EXPECT_EQ(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()));
  EXPECT_LT(bud_.worst_valid_error(), 1.0);
  EXPECT_LT(bud_.worst_valid_error(true), 0.5);  // the magnetometer's own heading is exact here
  for (const auto& h : bud_.headings) {
    EXPECT_GT(h.uncertainty_deg(), 1.0f);  // the calibration's 1 deg residual is in it
    EXPECT_LT(h.uncertainty_deg(), 5.0f);
  }
}

TEST_F(FilterStageTest, PublishesOrientationAtItsPeriod) {
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(stage_, 20);
  // 50 ms batches, 0.1 s period: every second batch.
  EXPECT_NEAR(static_cast<double>(bud_.orientations.size()), 200.0, 2.0);
  const msg::Orientation& o = bud_.orientations.back();
  EXPECT_EQ(o.device_id().to_string(), "u/left");
  EXPECT_EQ(o.user_id().to_string(), "u");
  EXPECT_TRUE(o.tilt_valid());
  EXPECT_TRUE(o.heading_valid());
  EXPECT_EQ(o.invalid_reason(), msg::HEADING_OK);
  EXPECT_EQ(o.calibration_version(), 1u);
  EXPECT_NEAR(std::abs(o.pitch_deg()) + std::abs(o.roll_deg()), 0.0, 0.5);
  const Eigen::Quaterniond q(o.qw(), o.qx(), o.qy(), o.qz());
  EXPECT_NEAR(q.norm(), 1.0, 1e-5);
  EXPECT_NEAR(domain::OrientationFilter::heading_of(q), o.heading_deg(), 1e-3);
  // The heading at the newest IMU sample: the bud's true heading then, one IMU step before `heading_deg`.
  EXPECT_LT(std::abs(domain::angle_diff_deg(o.heading_deg(), bud_.heading_deg)), 1.5);
  EXPECT_NE(o.mag_state(), msg::MAG_FIELD_NOT_ESTIMATED);
}

// A magnet near the head for 5 s: the filter coasts on the gyro, headings stay
// valid and right although the magnetometer's own heading is far off.
TEST_F(FilterStageTest, CoastsThroughAMagnetWithHeadingsValid) {
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(stage_, 30);
  bud_.extra = [](double t) { return t < 35 ? Eigen::Vector3d(8, 0, 10).eval() : Eigen::Vector3d::Zero().eval(); };
  bud_.run(stage_, 35);
  EXPECT_EQ(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()));
  EXPECT_LT(bud_.worst_valid_error(), 1.5);
  EXPECT_GT(bud_.worst_valid_error(true), 10.0);
  // The uncertainty grows while coasting.
  EXPECT_GT(bud_.headings.back().uncertainty_deg(), bud_.headings.front().uncertainty_deg());
  bud_.run(stage_, 45);
  EXPECT_LT(bud_.worst_valid_error(), 1.5);
}

// Coasting is bounded: a disturbance that outlasts mag_max_rejection_s makes
// the headings invalid (HEADING_FIELD_ANOMALY) rather than follow the magnet.
TEST_F(FilterStageTest, ADisturbanceLongerThanTheCoastingBoundIsAnAnomaly) {
  StageOptions o;
  o.filter.mag_max_rejection_s = 3.0;
  HeadingStage st(o, [this](const char* r) { ++rejects_[r]; });
  st.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(st, 30);
  bud_.extra = [](double) { return Eigen::Vector3d(8, 0, 10).eval(); };
  bud_.run(st, 32);
  EXPECT_EQ(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()));
  bud_.run(st, 40);
  EXPECT_GT(bud_.count(msg::HEADING_FIELD_ANOMALY), 0);
  EXPECT_LT(bud_.worst_valid_error(), 2.0);
}

msg::CalibrationHealth health(uint32_t version, msg::HealthState state) {
  msg::CalibrationHealth h;
  h.device_id("u/left");
  h.state(state);
  h.calibration_version(version);
  return h;
}

// While the drift monitor holds the calibration INVALID (an audio edge before
// the interference model applies: the field is off by a few uT, within the
// filter's own norm and dip gates), the filter does not learn the field: the
// heading coasts on the gyro instead of following the wrong field, and when
// the verdict lifts the heading carries on, right and valid at once.
TEST_F(FilterStageTest, AFieldHeldInvalidIsNotLearnedAndTheHeadingCarriesOnWhenItLifts) {
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(stage_, 30);
  ASSERT_LT(bud_.worst_valid_error(), 1.0);
  stage_.on_health(health(1, msg::HEALTH_INVALID), 0);
  bud_.extra = [](double) { return Eigen::Vector3d(0, 7, 0).eval(); };  // ~20 deg of heading, |B| +1 %
  bud_.run(stage_, 38);
  ASSERT_EQ(bud_.count(msg::HEADING_HEALTH_INVALID), static_cast<int>(bud_.headings.size()));
  double worst = 0, worst_mag = 0;
  for (size_t i = 0; i < bud_.headings.size(); ++i) {
    worst = std::max(worst, std::abs(domain::angle_diff_deg(bud_.headings[i].heading_deg(), bud_.truth[i])));
    worst_mag = std::max(worst_mag, std::abs(domain::angle_diff_deg(bud_.headings[i].mag_heading_deg(), bud_.truth[i])));
  }
  EXPECT_GT(worst_mag, 15.0);  // the field was that wrong...
  EXPECT_LT(worst, 1.5);       // ...and the heading did not follow it
  bud_.extra = [](double) { return Eigen::Vector3d::Zero().eval(); };
  stage_.on_health(health(1, msg::HEALTH_VALID), 0);
  bud_.run(stage_, 45);
  EXPECT_EQ(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()));
  EXPECT_LT(bud_.worst_valid_error(), 1.5);
}

// A new calibration that moves the offsets: the corrected field is learned
// at once, not coasted through as a disturbance on the old heading.
TEST_F(FilterStageTest, ANewCalibrationIsLearnedAtOnce) {
  bud_.offset_ut = Eigen::Vector3d(12, -8, 5);
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);  // wrong by the whole offset
  bud_.run(stage_, 20);
  stage_.on_calibration(committed(2, bud_.offset_ut), 0);
  bud_.run(stage_, 22);
  ASSERT_FALSE(bud_.headings.empty());
  EXPECT_GT(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()) / 2);
  EXPECT_LT(bud_.worst_valid_error(), 2.0);
  // A refit that moves the offsets by less than filter_restart_offset_ut keeps the state.
  stage_.on_calibration(committed(3, bud_.offset_ut + Eigen::Vector3d(0.5, 0, 0)), 0);
  bud_.run(stage_, 24);
  EXPECT_EQ(bud_.count(msg::HEADING_OK), static_cast<int>(bud_.headings.size()));
}

// A bud pitched nose up by 20 deg and rolled by -10 deg, facing 50 deg: the
// filter's tilt gives the heading, pitch and roll of the Heading and of the
// Orientation (a sign error of the up direction would show here, not on a
// level bud).
TEST_F(FilterStageTest, ATiltedBudsHeadingPitchAndRoll) {
  stage_.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  const double pitch = 20 * M_PI / 180, roll = -10 * M_PI / 180, yaw = 50 * M_PI / 180;
  // Body -> world (north, west, up): heading clockwise = a turn of −yaw about up, nose up =
  // a turn of −pitch about the body's y (left) axis, right ear down = +roll about x.
  const Eigen::Quaterniond q = Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
  const Eigen::Vector3d up = q.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d field = q.conjugate() * Eigen::Vector3d(19, 0, -46);
  std::vector<msg::Heading> hs;
  std::vector<msg::Orientation> os;
  for (int64_t t = 1'000'000'000LL; t < 11'000'000'000LL; t += 50'000'000LL) {
    msg::ImuBatch imu;
    imu.device_id("u/left");
    msg::MagBatch mag;
    mag.device_id("u/left");
    for (int k = 0; k < 5; ++k) {
      msg::ImuSample s;
      s.sample_time_ns(t + k * 10'000'000LL);
      s.accel_x_mps2(static_cast<float>(9.80665 * up.x()));
      s.accel_y_mps2(static_cast<float>(9.80665 * up.y()));
      s.accel_z_mps2(static_cast<float>(9.80665 * up.z()));
      imu.samples().push_back(s);
      msg::MagSample m;
      m.sample_time_ns(t + k * 10'000'000LL + 1);
      m.x_ut(static_cast<float>(field.x()));
      m.y_ut(static_cast<float>(field.y()));
      m.z_ut(static_cast<float>(field.z()));
      mag.samples().push_back(m);
    }
    if (auto o = stage_.on_imu(imu, t)) os.push_back(*o);
    for (const auto& h : stage_.on_mag(mag, t)) hs.push_back(h);
  }
  ASSERT_TRUE(hs.back().valid()) << hs.back().invalid_reason();
  EXPECT_NEAR(hs.back().heading_deg(), 50.0, 0.5);
  EXPECT_NEAR(hs.back().mag_heading_deg(), 50.0, 0.5);
  EXPECT_NEAR(hs.back().pitch_deg(), 20.0, 0.5);
  EXPECT_NEAR(hs.back().roll_deg(), -10.0, 0.5);
  ASSERT_FALSE(os.empty());
  EXPECT_NEAR(os.back().heading_deg(), 50.0, 0.5);
  EXPECT_NEAR(os.back().pitch_deg(), 20.0, 0.5);
  EXPECT_NEAR(os.back().roll_deg(), -10.0, 0.5);
}

// The bridge's clock restarts (a run of samples going back 1000 s): the device
// starts a new timeline on both streams, and its orientations keep coming.
TEST_F(FilterStageTest, AClockResetStartsANewTimelineForBothStreams) {
  StageOptions o;
  o.time_reset_after = 3;
  HeadingStage st(o, [this](const char* r) { ++rejects_[r]; });
  st.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(st, 1010);  // from 1 s to 1011 s of the bud's clock
  bud_.orientations.clear();
  TurningBud again;  // the same motion, its clock from 1 s again
  again.run(st, 20);
  EXPECT_EQ(rejects_["imu_time_reset"], 1);
  EXPECT_EQ(rejects_["mag_time_backwards"], 0);  // the IMU noticed first; the magnetometer follows it
  EXPECT_NEAR(static_cast<double>(again.orientations.size()), 198.0, 4.0);
  EXPECT_GT(again.count(msg::HEADING_OK), static_cast<int>(again.headings.size()) / 2);
}

TEST_F(FilterStageTest, CompassPublishesOrientationWithoutAMagneticModel) {
  HeadingStage st(compass(), [this](const char* r) { ++rejects_[r]; });
  st.on_calibration(committed(1, Eigen::Vector3d::Zero()), 0);
  bud_.run(st, 5);
  ASSERT_FALSE(bud_.orientations.empty());
  EXPECT_EQ(bud_.orientations.back().mag_state(), msg::MAG_FIELD_NOT_ESTIMATED);
  for (const auto& h : bud_.headings) EXPECT_EQ(h.mag_heading_deg(), h.heading_deg());
}

TEST_F(FilterStageTest, ZeroAccelerometerReadingsAreRejected) {
  msg::ImuBatch b;
  b.device_id("u/left");
  msg::ImuSample s;
  s.sample_time_ns(1'000'000'000LL);
  b.samples().push_back(s);
  EXPECT_FALSE(stage_.on_imu(b, 1'000'000'000LL).has_value());
  EXPECT_EQ(rejects_["imu_zero_accel"], 1);
}

}  // namespace
}  // namespace earmag::heading
