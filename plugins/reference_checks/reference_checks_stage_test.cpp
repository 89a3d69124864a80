// The data checks: each reject reason triggered by a constructed case and not by
// a clean one; waiting for coverage and timeouts; bounded buffers; bad inputs.
#include "reference_checks_stage.h"
#include "earmag/domain/expected_field.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>

#include <cmath>
#include <functional>
#include <limits>
#include <map>

namespace earmag::reference_checks {
namespace {

constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;  // 2026-01-01T00:00:00Z
constexpr int64_t kMs = 1'000'000;
constexpr double kDeg = M_PI / 180.0;
// WMM2025 at Cambridge UK (52.2 N, 0.12 E, 0 km) on 2026.0 (docs/simulation.md).
constexpr double kH = 19.17, kZ = 45.43, kF = 49.31;

// What a bud senses at time t: heading (deg) and pitch (deg) of a level-ish
// head, the gyro rate, the radio flag.
struct Motion {
  std::function<double(int64_t)> heading = [](int64_t) { return 123.0; };
  std::function<double(int64_t)> pitch = [](int64_t) { return 0.0; };
  std::function<double(int64_t)> gyro = [](int64_t) { return 0.01; };  // rad/s, about z
  std::function<bool(int64_t)> radio = [](int64_t) { return false; };
  double offset[3] = {30, -20, 10};  // hard iron, uT
};

FieldReference cambridge() { return *FieldReference::create(52.2, 0.12, 0.0, 2026.0); }

class ChecksTest : public ::testing::Test {
 protected:
  ChecksTest() : stage_(StageOptions{}, cambridge(), counter()) {}
  ReferenceChecksStage::Reject counter() {
    return [this](const char* r) { ++rejects_[r]; };
  }

  static msg::MagBatch mag_batch(const std::string& dev, int64_t t0, const Motion& m, int n = 4) {
    msg::MagBatch b;
    b.device_id(dev);
    b.user_id(dev.substr(0, dev.find('/')));
    b.radio_active(m.radio(t0));
    for (int i = 0; i < n; ++i) {
      const int64_t t = t0 + i * 12'500'000LL;  // 80 Hz
      const double h = m.heading(t) * kDeg, p = m.pitch(t) * kDeg;
      // Field (H north, Z down) in a body at heading h, pitched up by p (FLU).
      const double fx = kH * std::cos(h), fy = kH * std::sin(h), fz = -kZ;
      msg::MagSample s;
      s.sample_time_ns(t);
      s.x_ut(static_cast<float>(fx * std::cos(p) + fz * std::sin(p) + m.offset[0]));
      s.y_ut(static_cast<float>(fy + m.offset[1]));
      s.z_ut(static_cast<float>(-fx * std::sin(p) + fz * std::cos(p) + m.offset[2]));
      b.samples().push_back(s);
    }
    return b;
  }
  static msg::ImuBatch imu_batch(const std::string& dev, int64_t t0, const Motion& m, int n = 5) {
    msg::ImuBatch b;
    b.device_id(dev);
    b.user_id(dev.substr(0, dev.find('/')));
    for (int i = 0; i < n; ++i) {
      const int64_t t = t0 + i * 10'000'000LL;  // 100 Hz
      msg::ImuSample s;
      s.sample_time_ns(t);
      s.accel_x_mps2(0.1f);
      s.accel_z_mps2(9.8f);
      s.gyro_z_radps(static_cast<float>(m.gyro(t)));
      b.samples().push_back(s);
    }
    return b;
  }
  // 50 ms packets of both streams of one bud over [from, to).
  std::vector<msg::CalibrationReference> feed(ReferenceChecksStage& st, const std::string& dev, int64_t from,
                                              int64_t to, const Motion& m = Motion{}) {
    std::vector<msg::CalibrationReference> all;
    for (int64_t t = from; t < to; t += 50 * kMs) {
      auto a = st.on_mag(mag_batch(dev, t, m), t + 50 * kMs);
      all.insert(all.end(), a.begin(), a.end());
      auto b = st.on_imu(imu_batch(dev, t, m), t + 50 * kMs);
      all.insert(all.end(), b.begin(), b.end());
    }
    return all;
  }
  std::vector<msg::CalibrationReference> feed_both(ReferenceChecksStage& st, int64_t from, int64_t to,
                                                   const Motion& m = Motion{}) {
    auto a = feed(st, "u0/left", from, to, m);
    auto b = feed(st, "u0/right", from, to, m);
    a.insert(a.end(), b.begin(), b.end());
    return a;
  }

  // A clean candidate: window [tc - 250 ms, tc + 250 ms], portrait tilted back 40 deg.
  static msg::AlignmentCandidate candidate(int64_t tc, uint64_t id = 7) {
    msg::AlignmentCandidate c;
    c.user_id("u0");
    c.candidate_id(id);
    c.sample_time_ns(tc);
    c.window_start_ns(tc - 250 * kMs);
    c.window_end_ns(tc + 250 * kMs);
    c.receive_time_ns(tc + 300 * kMs);
    c.source(msg::CANDIDATE_UNLOCK);
    c.phone_heading_deg(123.0f);
    c.phone_heading_spread_deg(1.0f);
    c.phone_heading_accuracy_deg(5.0f);
    c.phone_field_magnitude_ut(static_cast<float>(kF));
    c.phone_gravity_x_mps2(0.2f);
    c.phone_gravity_y_mps2(static_cast<float>(9.81 * std::cos(40 * kDeg)));
    c.phone_gravity_z_mps2(static_cast<float>(9.81 * std::sin(40 * kDeg)));
    c.phone_sample_count(11);
    return c;
  }

  // Data for both buds over [tc - 2 s, tc + 1 s), then the candidate: the verdicts.
  std::vector<msg::CalibrationReference> run(ReferenceChecksStage& st, const msg::AlignmentCandidate& c,
                                             const Motion& m = Motion{}) {
    const int64_t tc = c.sample_time_ns();
    feed_both(st, tc - 2000 * kMs, tc + 1000 * kMs, m);
    return st.on_candidate(c, tc + 1000 * kMs);
  }
  std::vector<msg::CalibrationReference> run(const msg::AlignmentCandidate& c, const Motion& m = Motion{}) {
    return run(stage_, c, m);
  }

  const int64_t tc_ = kT0 + 10'000 * kMs;
  std::map<std::string, int> rejects_;
  ReferenceChecksStage stage_;
};

void expect_reason(const std::vector<msg::CalibrationReference>& rs, msg::RejectReason reason,
                   const char* detail_part = nullptr) {
  ASSERT_EQ(rs.size(), 2u);
  for (const auto& r : rs) {
    EXPECT_EQ(r.reason(), reason) << r.device_id().to_string() << ": " << r.detail().to_string();
    EXPECT_EQ(r.accepted(), reason == msg::REJECT_NONE) << r.detail().to_string();
    if (detail_part != nullptr) {
      EXPECT_NE(r.detail().to_string().find(detail_part), std::string::npos) << r.detail().to_string();
    }
  }
}

TEST(FieldReferenceTest, WmmAtTheGateway) {
  auto f = FieldReference::create(52.2, 0.12, 0.0, 2026.0);
  ASSERT_TRUE(f);
  auto e = f->at(0);  // a fixed date ignores the time
  ASSERT_TRUE(e);
  EXPECT_NEAR(e->total_ut, kF, 0.05);
  EXPECT_NEAR(e->horizontal_ut, kH, 0.05);
  auto automatic = FieldReference::create(52.2, 0.12, 0.0, 0.0);
  ASSERT_TRUE(automatic);
  EXPECT_NEAR(automatic->at(kT0)->total_ut, e->total_ut, 1e-6);
  EXPECT_FALSE(FieldReference::create(52.2, 0.12, 0.0, 2031.0)) << "outside WMM2025's validity";
  EXPECT_FALSE(FieldReference::create(95.0, 0.12, 0.0, 2026.0));
}

// The date the expected field is evaluated at (the domain library's, as every stage uses it).
TEST(DecimalYear, FromUnixTime) {
  EXPECT_DOUBLE_EQ(domain::decimal_year_from_unix_ns(kT0), 2026.0);
  EXPECT_NEAR(domain::decimal_year_from_unix_ns(kT0 + 182LL * 86400 * 1'000'000'000LL), 2026.0 + 182.0 / 365.0, 1e-9);
  EXPECT_NEAR(domain::decimal_year_from_unix_ns(kT0 + 43200LL * 1'000'000'000LL), 2026.0 + 0.5 / 365.0, 1e-9);
}

TEST(Summary, YawChordIsOffsetFreeAndNoiseSmoothed) {
  SampleRing<MagPoint> mag({10, 2048, 40});
  SampleRing<ImuPoint> imu({10, 2048, 40});
  // A 30 deg yaw across the window, with a large hard-iron offset and a
  // 2 uT 20 Hz speaker tone on top.
  for (int i = 0; i <= 80; ++i) {
    const double s = i / 80.0;
    const double h = (100 + 30 * s) * kDeg;
    const double tone = 2.0 * std::sin(2 * M_PI * 20 * i * 0.0125);
    (void)mag.offer({kT0 + i * 12'500'000LL, static_cast<float>(kH * std::cos(h) + 40 + tone),
                     static_cast<float>(kH * std::sin(h) - 35), static_cast<float>(-kZ + 12), false});
  }
  const WindowSummary w = summarize(mag, imu, kT0, kT0 + 1000 * kMs, 0.05, kH);
  EXPECT_EQ(w.mag_count, 81u);
  EXPECT_NEAR(w.mag_heading_change_deg, 30.0, 2.0);
  // Still field with the same tone: smoothing keeps it from looking like motion.
  SampleRing<MagPoint> still({10, 2048, 40});
  for (int i = 0; i <= 80; ++i) {
    const double tone = 2.0 * std::sin(2 * M_PI * 20 * i * 0.0125 + 0.3);
    (void)still.offer({kT0 + i * 12'500'000LL, static_cast<float>(kH + tone), 0.0f, static_cast<float>(-kZ), false});
  }
  EXPECT_LT(summarize(still, imu, kT0, kT0 + 1000 * kMs, 0.05, kH).mag_heading_change_deg, 1.0);
  EXPECT_GT(summarize(still, imu, kT0, kT0 + 1000 * kMs, 0.0, kH).mag_heading_change_deg, 10.0)
      << "without smoothing the tone alone would use half of the 20 deg budget";
}

TEST_F(ChecksTest, CleanCandidateAcceptedForBothBuds) {
  auto rs = run(candidate(tc_));
  expect_reason(rs, msg::REJECT_NONE, "accepted");
  EXPECT_EQ(rs[0].device_id().to_string(), "u0/left");
  EXPECT_EQ(rs[1].device_id().to_string(), "u0/right");
  for (const auto& r : rs) {
    EXPECT_EQ(r.user_id().to_string(), "u0");
    EXPECT_EQ(r.candidate_id(), 7u);
    EXPECT_EQ(r.sample_time_ns(), tc_);
    EXPECT_FALSE(r.radio_active());
    EXPECT_FLOAT_EQ(r.phone_heading_deg(), 123.0f);
    // Raw field at heading 123 plus the offset, averaged over the window.
    EXPECT_NEAR(r.mean_field_x_ut(), kH * std::cos(123 * kDeg) + 30, 1e-3);
    EXPECT_NEAR(r.mean_field_y_ut(), kH * std::sin(123 * kDeg) - 20, 1e-3);
    EXPECT_NEAR(r.mean_field_z_ut(), -kZ + 10, 1e-3);
    EXPECT_NEAR(r.mean_gravity_z_mps2(), 9.8, 1e-5);
    // The 0.01 rad/s gyro turns the 0.1 m/s² x component by up to 0.02 rad over the 2 s before tc.
    EXPECT_NEAR(r.mean_gravity_x_mps2(), 0.1, 1e-4);
    EXPECT_EQ(r.sample_count(), 41u);  // 80 Hz over 0.5 s, both ends included
    EXPECT_LT(r.field_spread_ut(), 1e-3);
    EXPECT_NEAR(r.max_gyro_radps(), 0.01, 1e-6);
  }
  EXPECT_TRUE(rejects_.empty());
  EXPECT_EQ(stage_.pending("u0"), 0u);
}

// The heading stage's attitude (topic orientation) around the reference gives
// its up direction; without one around it (too far apart, none, or not
// wanted) the accelerometer span does.
msg::Orientation tilted(const std::string& dev, int64_t t, double pitch_deg) {
  // Body -> world: a pitch about the body y axis (nose up positive: a turn of −pitch about y).
  const Eigen::Quaterniond q(Eigen::AngleAxisd(-pitch_deg * kDeg, Eigen::Vector3d::UnitY()));
  msg::Orientation o;
  o.device_id(dev);
  o.user_id(dev.substr(0, dev.find('/')));
  o.sample_time_ns(t);
  o.qw(static_cast<float>(q.w()));
  o.qx(static_cast<float>(q.x()));
  o.qy(static_cast<float>(q.y()));
  o.qz(static_cast<float>(q.z()));
  o.tilt_valid(true);
  return o;
}

TEST_F(ChecksTest, UpDirectionFromTheHeadingStagesAttitude) {
  // An attitude for a bud never heard of is not kept (it takes no place in the table).
  stage_.on_orientation(tilted("u0/left", tc_ - 5000 * kMs, 10.0), tc_);
  EXPECT_EQ(stage_.device_count(), 0u);
  feed_both(stage_, tc_ - 2000 * kMs, tc_ + 1000 * kMs);
  for (int64_t t = tc_ - 2000 * kMs; t < tc_ + 1000 * kMs; t += 100 * kMs) {
    stage_.on_orientation(tilted("u0/left", t, 10.0), t);
    if (t < tc_ - 100 * kMs || t > tc_ + 100 * kMs) stage_.on_orientation(tilted("u0/right", t, 10.0), t);
  }
  auto rs = stage_.on_candidate(candidate(tc_), tc_ + 1000 * kMs);
  expect_reason(rs, msg::REJECT_NONE);
  const auto& left = rs[0].device_id().to_string() == "u0/left" ? rs[0] : rs[1];
  const auto& right = rs[0].device_id().to_string() == "u0/left" ? rs[1] : rs[0];
  // Nose up 10 deg: up in the body is (sin 10°, 0, cos 10°), scaled to g.
  EXPECT_NEAR(left.mean_gravity_x_mps2(), 9.80665 * std::sin(10 * kDeg), 1e-4);
  EXPECT_NEAR(left.mean_gravity_y_mps2(), 0.0, 1e-4);
  EXPECT_NEAR(left.mean_gravity_z_mps2(), 9.80665 * std::cos(10 * kDeg), 1e-4);
  // The right bud's orientations leave a 0.3 s hole around the reference: its accelerometer span.
  EXPECT_NEAR(right.mean_gravity_x_mps2(), 0.1, 1e-4);
  EXPECT_NEAR(right.mean_gravity_z_mps2(), 9.8, 1e-5);

  StageOptions o;
  o.use_orientation = false;
  ReferenceChecksStage off(o, cambridge(), counter());
  feed_both(off, tc_ - 2000 * kMs, tc_ + 1000 * kMs);
  for (int64_t t = tc_ - 2000 * kMs; t < tc_ + 1000 * kMs; t += 100 * kMs)
    off.on_orientation(tilted("u0/left", t, 10.0), t);
  for (const auto& r : off.on_candidate(candidate(tc_), tc_ + 1000 * kMs))
    EXPECT_NEAR(r.mean_gravity_x_mps2(), 0.1, 1e-4);
}

TEST_F(ChecksTest, BadOrientationsRejectedAndCounted) {
  msg::Orientation o = tilted("u0/left", tc_, 0);
  o.qw(std::numeric_limits<float>::quiet_NaN());
  stage_.on_orientation(o, tc_);
  o = tilted("u0/left", tc_, 0);
  o.qw(0.5f);  // not unit
  stage_.on_orientation(o, tc_);
  o = tilted("u0/left", tc_ + 3'000'000 * kMs, 0);  // 50 minutes from the host clock
  stage_.on_orientation(o, tc_);
  EXPECT_EQ(rejects_["orientation_not_finite"], 1);
  EXPECT_EQ(rejects_["orientation_not_unit"], 1);
  EXPECT_EQ(rejects_["orientation_time_implausible"], 1);
  o = tilted("u0/left", tc_, 0);
  o.tilt_valid(false);  // no tilt yet: nothing to keep, nothing wrong
  stage_.on_orientation(o, tc_);
  EXPECT_EQ(rejects_.size(), 3u);
}

// While a bud's attitude flows, its reference waits for one past the
// reference's time (a heading stage in another process lags), then judges
// with it; the timeout judges without it.
TEST_F(ChecksTest, AReferenceWaitsForTheAttitudeThatFlows) {
  for (int64_t t = tc_ - 2000 * kMs; t < tc_ + 1000 * kMs; t += 50 * kMs) {
    stage_.on_mag(mag_batch("u0/left", t, Motion{}), t + 50 * kMs);
    stage_.on_imu(imu_batch("u0/left", t, Motion{}), t + 50 * kMs);
    if (t < tc_ - 100 * kMs) stage_.on_orientation(tilted("u0/left", t, 10.0), t + 50 * kMs);
  }
  EXPECT_TRUE(stage_.on_candidate(candidate(tc_), tc_ + 1000 * kMs).empty());  // waits
  const auto rs = stage_.on_orientation(tilted("u0/left", tc_ + 100 * kMs, 10.0), tc_ + 1100 * kMs);
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].device_id().to_string(), "u0/left");
  // Interpolated between tc - 150 ms and tc + 100 ms: the same 10 deg.
  EXPECT_NEAR(rs[0].mean_gravity_x_mps2(), 9.80665 * std::sin(10 * kDeg), 1e-3);
}

TEST_F(ChecksTest, WaitsUntilBothStreamsCoverTheWindow) {
  const int64_t tc = tc_;
  feed_both(stage_, tc - 2000 * kMs, tc + 100 * kMs);
  EXPECT_TRUE(stage_.on_candidate(candidate(tc), tc + 300 * kMs).empty());
  EXPECT_EQ(stage_.pending("u0"), 1u);
  // Left: magnetometer reaches the end, IMU not yet.
  Motion m;
  EXPECT_TRUE(stage_.on_mag(mag_batch("u0/left", tc + 100 * kMs, m, 16), tc + 300 * kMs).empty());
  auto left = stage_.on_imu(imu_batch("u0/left", tc + 100 * kMs, m, 16), tc + 300 * kMs);
  ASSERT_EQ(left.size(), 1u);
  EXPECT_EQ(left[0].device_id().to_string(), "u0/left");
  EXPECT_TRUE(left[0].accepted());
  EXPECT_EQ(stage_.pending("u0"), 1u);  // still waiting for the right bud
  auto right = feed(stage_, "u0/right", tc + 100 * kMs, tc + 400 * kMs);
  ASSERT_EQ(right.size(), 1u);
  EXPECT_EQ(right[0].device_id().to_string(), "u0/right");
  EXPECT_EQ(stage_.pending("u0"), 0u);
  EXPECT_TRUE(stage_.tick(tc + 60'000 * kMs).empty()) << "nothing is published twice";
}

TEST_F(ChecksTest, FieldMagnitudeAgainstWmm) {
  msg::AlignmentCandidate c = candidate(tc_);
  c.phone_field_magnitude_ut(static_cast<float>(1.4 * kF));  // the simulator's anomaly
  expect_reason(run(c), msg::REJECT_FIELD_MAGNITUDE, "WMM 49.3 uT");
  EXPECT_EQ(rejects_["reference_field_magnitude"], 2);
  // 20 % low is within the 25 % tolerance; 30 % is not.
  ReferenceChecksStage st(StageOptions{}, cambridge(), counter());
  c = candidate(tc_);
  c.phone_field_magnitude_ut(static_cast<float>(0.8 * kF));
  expect_reason(run(st, c), msg::REJECT_NONE);
  ReferenceChecksStage low(StageOptions{}, cambridge(), counter());
  c.phone_field_magnitude_ut(static_cast<float>(0.7 * kF));
  expect_reason(run(low, c), msg::REJECT_FIELD_MAGNITUDE);
}

TEST_F(ChecksTest, LandscapeUpsideDownAndFlat) {
  struct Case {
    const char* what;
    float gx, gy, gz;
    msg::RejectReason want;
  };
  const Case cases[] = {
      {"landscape right", 9.2f, 0.8f, 3.0f, msg::REJECT_LANDSCAPE},
      {"landscape left", -9.2f, 0.8f, 3.0f, msg::REJECT_LANDSCAPE},
      {"upside down", 0.3f, -8.0f, 5.0f, msg::REJECT_LANDSCAPE},
      {"flat", 0.3f, 0.5f, 9.8f, msg::REJECT_LANDSCAPE},
      {"portrait upright", 0.0f, 9.8f, 0.3f, msg::REJECT_NONE},
      {"portrait tilted back 60 deg", 0.5f, 4.9f, 8.5f, msg::REJECT_NONE},
      {"portrait rolled 30 deg", 4.2f, 7.3f, 4.0f, msg::REJECT_NONE},
  };
  for (const Case& k : cases) {
    ReferenceChecksStage st(StageOptions{}, cambridge(), counter());
    msg::AlignmentCandidate c = candidate(tc_);
    c.phone_gravity_x_mps2(k.gx);
    c.phone_gravity_y_mps2(k.gy);
    c.phone_gravity_z_mps2(k.gz);
    SCOPED_TRACE(k.what);
    expect_reason(run(st, c), k.want);
  }
}

TEST_F(ChecksTest, PhoneAccuracyReportedAndSpread) {
  msg::AlignmentCandidate c = candidate(tc_);
  c.phone_heading_accuracy_deg(30.0f);
  expect_reason(run(c), msg::REJECT_PHONE_ACCURACY, "accuracy 30.0");

  ReferenceChecksStage unknown(StageOptions{}, cambridge(), counter());
  c = candidate(tc_);
  c.phone_heading_accuracy_deg(-1.0f);  // not reported: no reason to refuse
  expect_reason(run(unknown, c), msg::REJECT_NONE);

  ReferenceChecksStage spread(StageOptions{}, cambridge(), counter());
  c = candidate(tc_);
  c.phone_heading_spread_deg(12.0f);
  expect_reason(run(spread, c), msg::REJECT_PHONE_ACCURACY, "phone moved");
  EXPECT_EQ(rejects_["reference_phone_accuracy"], 4);
}

TEST_F(ChecksTest, HeadTurnRejectedWalkingBobAccepted) {
  // A 40 deg minimum-jerk turn over 0.5 s centred on the candidate (the
  // simulator's head-turn unlock): the yaw rate peaks at 1.875 x 80 deg/s.
  const int64_t tc = tc_;
  auto sfrac = [tc](int64_t t) {
    const double s = std::clamp((static_cast<double>(t - tc) * 1e-9 + 0.25) / 0.5, 0.0, 1.0);
    return s;
  };
  Motion turn;
  turn.heading = [sfrac](int64_t t) {
    const double s = sfrac(t);
    return 123.0 + 40.0 * (10 * s * s * s - 15 * s * s * s * s + 6 * s * s * s * s * s);
  };
  turn.gyro = [sfrac](int64_t t) {
    const double s = sfrac(t);
    return -(40.0 * kDeg / 0.5) * (30 * s * s - 60 * s * s * s + 30 * s * s * s * s);  // clockwise: -z
  };
  expect_reason(run(candidate(tc), turn), msg::REJECT_HEAD_MOVEMENT, "gyro");

  // Walking: 1 deg pitch bob at 1.8 Hz, its rate 0.2 rad/s peak (about y,
  // reported here on z: only |gyro| matters).
  ReferenceChecksStage st(StageOptions{}, cambridge(), counter());
  Motion walk;
  walk.pitch = [](int64_t t) { return 1.0 * std::sin(2 * M_PI * 1.8 * static_cast<double>(t % 1'000'000'000'000LL) * 1e-9); };
  walk.gyro = [](int64_t t) {
    return 1.0 * kDeg * 2 * M_PI * 1.8 * std::cos(2 * M_PI * 1.8 * static_cast<double>(t % 1'000'000'000'000LL) * 1e-9);
  };
  auto rs = run(st, candidate(tc), walk);
  expect_reason(rs, msg::REJECT_NONE);
  EXPECT_GT(rs[0].max_gyro_radps(), 0.19f);
}

TEST_F(ChecksTest, HeadMovementSeenByTheMagnetometerAlone) {
  // The field turns 40 deg while the gyro reports nothing (a gyro that
  // saturated or stuck): the magnetometer check still catches it.
  const int64_t tc = tc_;
  Motion m;
  m.heading = [tc](int64_t t) { return t < tc ? 100.0 : 140.0; };
  expect_reason(run(candidate(tc), m), msg::REJECT_HEAD_MOVEMENT, "field changed");
  // And a gyro spike alone (a tap on the bud) is enough too.
  ReferenceChecksStage st(StageOptions{}, cambridge(), counter());
  Motion tap;
  tap.gyro = [tc](int64_t t) { return std::abs(t - tc) < 20 * kMs ? 3.0 : 0.0; };
  expect_reason(run(st, candidate(tc), tap), msg::REJECT_HEAD_MOVEMENT, "gyro 3.00");
}

TEST_F(ChecksTest, RadioPolicies) {
  const int64_t tc = tc_;
  Motion radio;
  radio.radio = [tc](int64_t t) { return t >= tc && t < tc + 50 * kMs; };  // one packet in the window
  expect_reason(run(candidate(tc), radio), msg::REJECT_RADIO_ACTIVE, "radio");
  EXPECT_TRUE(run(candidate(tc + 20'000 * kMs, 8)).at(0).accepted()) << "clean window under reject";

  StageOptions flag;
  flag.radio_policy = RadioPolicy::kFlag;
  ReferenceChecksStage st(flag, cambridge(), counter());
  auto rs = run(st, candidate(tc), radio);
  expect_reason(rs, msg::REJECT_NONE, "flagged");
  EXPECT_TRUE(rs[0].radio_active());
  EXPECT_TRUE(rs[1].radio_active());

  StageOptions accept;
  accept.radio_policy = RadioPolicy::kAccept;
  ReferenceChecksStage acc(accept, cambridge(), counter());
  rs = run(acc, candidate(tc), radio);
  expect_reason(rs, msg::REJECT_NONE);
  EXPECT_FALSE(rs[0].radio_active());

  // A radio packet just outside the window does not count.
  ReferenceChecksStage outside(StageOptions{}, cambridge(), counter());
  Motion before;
  before.radio = [tc](int64_t t) { return t < tc - 300 * kMs; };
  expect_reason(run(outside, candidate(tc), before), msg::REJECT_NONE);
}

TEST_F(ChecksTest, TooFewSamples) {
  const int64_t tc = tc_;
  // Lossy radio: 6 magnetometer samples in the window, 8 needed.
  for (const char* dev : {"u0/left", "u0/right"})
    for (int64_t t = tc - 2000 * kMs; t < tc + 1000 * kMs; t += 50 * kMs) {
      const bool in_window = t >= tc - 250 * kMs && t < tc + 250 * kMs;
      // In the window every other packet is lost, and the rest carry one sample.
      const int n = !in_window ? 4 : ((t - tc) / (50 * kMs)) % 2 == 0 ? 1 : 0;
      stage_.on_mag(mag_batch(dev, t, Motion{}, n), t);
      stage_.on_imu(imu_batch(dev, t, Motion{}), t);
    }
  auto rs = stage_.on_candidate(candidate(tc), tc + 1000 * kMs);
  expect_reason(rs, msg::REJECT_TOO_FEW_SAMPLES, "mag");
  EXPECT_LT(rs[0].sample_count(), 8u);
  EXPECT_EQ(rejects_["reference_too_few_samples"], 2);
}

TEST_F(ChecksTest, TimeoutJudgesWithWhatIsThere) {
  const int64_t tc = tc_;
  feed(stage_, "u0/left", tc - 2000 * kMs, tc + 1000 * kMs);
  feed(stage_, "u0/right", tc - 2000 * kMs, tc + 50 * kMs);  // the right bud went quiet mid-window
  auto now = tc + 1000 * kMs;
  auto rs = stage_.on_candidate(candidate(tc), now);
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].device_id().to_string(), "u0/left");
  EXPECT_TRUE(stage_.tick(now + 1999 * kMs).empty()) << "before the 2 s timeout";
  rs = stage_.tick(now + 2000 * kMs);
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].device_id().to_string(), "u0/right");
  // 300 ms of the 500 ms window: 24 samples, enough; the head was still.
  EXPECT_TRUE(rs[0].accepted()) << rs[0].detail().to_string();
  EXPECT_EQ(rs[0].sample_count(), 24u);
  EXPECT_EQ(stage_.pending("u0"), 0u);
}

TEST_F(ChecksTest, StaleWhenTheBudStoppedOrTheWindowLeftTheBuffer) {
  const int64_t tc = tc_;
  feed(stage_, "u0/left", tc - 2000 * kMs, tc + 1000 * kMs);
  feed(stage_, "u0/right", tc - 5000 * kMs, tc - 3000 * kMs);  // in its case since 3 s before
  auto now = tc + 1000 * kMs;
  EXPECT_EQ(stage_.on_candidate(candidate(tc), now).size(), 1u);
  auto rs = stage_.tick(now + 2000 * kMs);
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].reason(), msg::REJECT_STALE);
  EXPECT_NE(rs[0].detail().to_string().find("since 2.8 s before"), std::string::npos) << rs[0].detail().to_string();
  EXPECT_EQ(rejects_["reference_stale"], 1);

  // A window 12 s old, out of the 10 s buffer.
  ReferenceChecksStage st(StageOptions{}, cambridge(), counter());
  feed_both(st, tc - 15'000 * kMs, tc + 1000 * kMs);
  rs = st.on_candidate(candidate(tc - 12'000 * kMs), tc + 1000 * kMs);
  expect_reason(rs, msg::REJECT_STALE, "older than the buffered");
}

TEST_F(ChecksTest, GapSpanningTheWindowIsStaleWhenDataResume) {
  // Both buds in their case from 5 s before to 1 s after the window: when
  // they come back the window is "covered", but by nothing.
  const int64_t tc = tc_;
  feed_both(stage_, tc - 8000 * kMs, tc - 5000 * kMs);
  EXPECT_TRUE(stage_.on_candidate(candidate(tc), tc + 500 * kMs).empty());
  auto rs = feed_both(stage_, tc + 1250 * kMs, tc + 1500 * kMs);
  expect_reason(rs, msg::REJECT_STALE, "no mag samples from 4.8 s before to 1.0 s after the window");
  EXPECT_EQ(rs[0].sample_count(), 0u);
}

TEST_F(ChecksTest, CandidateWithoutBudsTimesOut) {
  msg::AlignmentCandidate c = candidate(tc_);
  c.user_id("nobody");
  EXPECT_TRUE(stage_.on_candidate(c, tc_).empty());
  EXPECT_EQ(stage_.pending("nobody"), 1u);
  EXPECT_TRUE(stage_.tick(tc_ + 3000 * kMs).empty());
  EXPECT_EQ(rejects_["candidate_no_devices"], 1);
  EXPECT_EQ(stage_.pending("nobody"), 0u);
}

TEST_F(ChecksTest, InvalidCandidates) {
  feed_both(stage_, tc_ - 2000 * kMs, tc_ + 1000 * kMs);
  const int64_t now = tc_ + 1000 * kMs;
  std::vector<std::pair<const char*, std::function<void(msg::AlignmentCandidate&)>>> bad = {
      {"nan heading", [](auto& c) { c.phone_heading_deg(std::numeric_limits<float>::quiet_NaN()); }},
      {"heading 360", [](auto& c) { c.phone_heading_deg(360.0f); }},
      {"inf gravity", [](auto& c) { c.phone_gravity_y_mps2(std::numeric_limits<float>::infinity()); }},
      {"id 0", [](auto& c) { c.candidate_id(0); }},
      {"inverted window", [](auto& c) { c.window_end_ns(c.window_start_ns() - 1); }},
      {"centre outside", [](auto& c) { c.sample_time_ns(c.window_end_ns() + 1); }},
      {"window too long", [](auto& c) { c.window_start_ns(c.window_end_ns() - 6'000 * kMs); c.sample_time_ns(c.window_end_ns() - 3'000 * kMs); }},
      {"no phone samples", [](auto& c) { c.phone_sample_count(0); }},
      {"unknown source", [](auto& c) { c.source(static_cast<msg::CandidateSource>(5)); }},
      {"negative spread", [](auto& c) { c.phone_heading_spread_deg(-1.0f); }},
  };
  uint64_t id = 100;
  for (auto& [what, mutate] : bad) {
    msg::AlignmentCandidate c = candidate(tc_, id++);
    mutate(c);
    SCOPED_TRACE(what);
    auto rs = stage_.on_candidate(c, now);
    expect_reason(rs, msg::REJECT_INVALID_INPUT, "invalid candidate");
  }
  EXPECT_EQ(rejects_["candidate_invalid"], static_cast<int>(bad.size()));
  EXPECT_EQ(rejects_["reference_invalid_input"], 2 * static_cast<int>(bad.size()));
  // A malformed user id cannot be addressed to any bud: counted only.
  msg::AlignmentCandidate c = candidate(tc_, 200);
  c.user_id("u0/left");
  EXPECT_TRUE(stage_.on_candidate(c, now).empty());
  c.user_id("");
  EXPECT_TRUE(stage_.on_candidate(c, now).empty());
  EXPECT_EQ(rejects_["bad_user_id"], 2);
}

TEST_F(ChecksTest, DuplicateCandidateIgnored) {
  auto rs = run(candidate(tc_, 42));
  EXPECT_EQ(rs.size(), 2u);
  EXPECT_TRUE(stage_.on_candidate(candidate(tc_, 42), tc_ + 1100 * kMs).empty());
  EXPECT_EQ(rejects_["candidate_duplicate"], 1);
  EXPECT_EQ(stage_.on_candidate(candidate(tc_, 43), tc_ + 1100 * kMs).size(), 2u);
}

TEST_F(ChecksTest, SeveralFailuresNamedInTheDetail) {
  msg::AlignmentCandidate c = candidate(tc_);
  c.phone_field_magnitude_ut(70.0f);
  c.phone_gravity_x_mps2(9.5f);
  c.phone_gravity_y_mps2(0.5f);
  auto rs = run(c);
  expect_reason(rs, msg::REJECT_FIELD_MAGNITUDE);
  const std::string d = rs[0].detail().to_string();
  EXPECT_NE(d.find("also: landscape"), std::string::npos) << d;
  EXPECT_LE(d.size(), 128u);
  EXPECT_EQ(rejects_["reference_field_magnitude"], 2);
  EXPECT_EQ(rejects_.count("reference_landscape"), 0u) << "each reference counts under its reason only";
}

TEST_F(ChecksTest, BadSamplesRejectedAndCounted) {
  Motion m;
  msg::MagBatch b = mag_batch("u0/left", kT0, m);
  b.samples()[0].x_ut(std::numeric_limits<float>::quiet_NaN());
  b.samples()[1].y_ut(5000.0f);
  stage_.on_mag(b, kT0);
  EXPECT_EQ(stage_.mag_buffered("u0/left"), 2u);
  stage_.on_mag(mag_batch("u0/left", kT0 - 100 * kMs, m, 2), kT0);  // back in time
  stage_.on_mag(mag_batch("u0/left", kT0 + 7200LL * 1000 * kMs, m, 1), kT0);
  msg::ImuBatch i = imu_batch("u0/left", kT0, m);
  i.samples()[0].gyro_x_radps(std::numeric_limits<float>::infinity());
  i.samples()[1].accel_z_mps2(500.0f);
  i.samples()[2].gyro_y_radps(50.0f);
  stage_.on_imu(i, kT0);
  stage_.on_imu(imu_batch("u0/left", kT0, m, 1), kT0);  // repeated time
  for (const char* id : {"u0", "u0/middle", "/left", "a/b/left"}) stage_.on_mag(mag_batch(id, kT0, m), kT0);
  msg::MagBatch other = mag_batch("u0/right", kT0, m);
  other.user_id("u1");
  stage_.on_mag(other, kT0);
  EXPECT_EQ(rejects_["mag_not_finite"], 1);
  EXPECT_EQ(rejects_["mag_out_of_range"], 1);
  EXPECT_EQ(rejects_["mag_time_backwards"], 2);
  EXPECT_EQ(rejects_["mag_time_implausible"], 1);
  EXPECT_EQ(rejects_["imu_not_finite"], 1);
  EXPECT_EQ(rejects_["imu_out_of_range"], 2);
  EXPECT_EQ(rejects_["imu_time_backwards"], 1);
  EXPECT_EQ(rejects_["bad_device_id"], 4);
  EXPECT_EQ(rejects_["user_mismatch"], 1);
  EXPECT_EQ(stage_.imu_buffered("u0/left"), 2u);
}

TEST_F(ChecksTest, ClockResetRestartsTheBuffer) {
  StageOptions o;
  o.mag_buffer.time_reset_after = 3;
  ReferenceChecksStage st(o, cambridge(), counter());
  Motion m;
  st.on_mag(mag_batch("u0/left", kT0 + 1000 * kMs, m, 4), kT0);
  st.on_mag(mag_batch("u0/left", kT0, m, 4), kT0);  // 2 refused, the 3rd resets
  EXPECT_EQ(rejects_["mag_time_backwards"], 2);
  EXPECT_EQ(rejects_["mag_time_reset"], 1);
  EXPECT_EQ(st.mag_buffered("u0/left"), 2u);
}

TEST_F(ChecksTest, BuffersAndTablesBounded) {
  // 60 s at 80 / 100 Hz into a 10 s buffer.
  feed(stage_, "u0/left", kT0, kT0 + 60'000 * kMs);
  EXPECT_LE(stage_.mag_buffered("u0/left"), 801u);
  EXPECT_GE(stage_.mag_buffered("u0/left"), 799u);
  EXPECT_LE(stage_.imu_buffered("u0/left"), 1001u);

  StageOptions o;
  o.mag_buffer.max_samples = 64;
  o.max_devices = 2;
  o.max_pending_per_user = 2;
  ReferenceChecksStage st(o, cambridge(), counter());
  feed(st, "u0/left", kT0, kT0 + 5000 * kMs);
  EXPECT_EQ(st.mag_buffered("u0/left"), 64u);
  feed(st, "u0/right", kT0, kT0 + 100 * kMs);
  feed(st, "u1/left", kT0, kT0 + 100 * kMs);
  EXPECT_EQ(st.device_count(), 2u);
  EXPECT_GT(rejects_["too_many_devices"], 0);
  // Candidates waiting for data beyond what has arrived pile up to the bound.
  for (uint64_t k = 0; k < 3; ++k) st.on_candidate(candidate(kT0 + 20'000 * kMs, 10 + k), kT0 + 20'000 * kMs);
  EXPECT_EQ(st.pending("u0"), 2u);
  EXPECT_EQ(rejects_["too_many_pending_candidates"], 1);
}

TEST_F(ChecksTest, IdleBudGetsNoReferences) {
  StageOptions o;
  o.device_idle_timeout_s = 30;
  ReferenceChecksStage st(o, cambridge(), counter());
  feed(st, "u0/right", kT0, kT0 + 1000 * kMs);  // last heard of at kT0 + 1 s
  const int64_t tc = kT0 + 60'000 * kMs;
  feed(st, "u0/left", tc - 2000 * kMs, tc + 1000 * kMs);
  auto rs = st.on_candidate(candidate(tc), tc + 1000 * kMs);
  ASSERT_EQ(rs.size(), 1u);
  EXPECT_EQ(rs[0].device_id().to_string(), "u0/left");
  EXPECT_TRUE(st.tick(tc + 5000 * kMs).empty());
}

}  // namespace
}  // namespace earmag::reference_checks
