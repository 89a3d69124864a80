// `earmag run` as a separate process, fed over UDP loopback DDS by this test:
// raw magnetometer, IMU and calibration in, headings with the expected values
// out; a plugin that throws is isolated and shows on diagnostics; SIGINT and
// SIGTERM shut the host down cleanly.
#include "dds/typed_endpoints.h"
#include "support/cli_runner.h"
#include "support/test_env.h"
#include "util/subprocess.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <csignal>
#include <cmath>
#include <map>
#include <optional>
#include <mutex>

namespace earmag {
namespace {

constexpr double kDeg = M_PI / 180.0;
const Eigen::Vector3d kFieldWorld(19.0, 0.0, -46.0);  // north, west, up (µT)
const Eigen::Vector3d kOffset(31.0, -24.0, 17.0);
constexpr double kGainY = 0.95;  // sensor y gain; the calibration's R is 1/0.95

Eigen::Matrix3d pose(double heading_deg, double pitch_up_deg, double roll_right_deg) {
  return (Eigen::AngleAxisd(-heading_deg * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-pitch_up_deg * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_right_deg * kDeg, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch()).count();
}

class HostProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    config_ = dir_.write("host.yaml",
        "host:\n"
        "  id: it-host\n"
        "  domain_id: " + std::to_string(test::kDomain) + "\n"
        "  profile_file: " + test::loopback_profile() + "\n"
        "  namespace: it\n"
        "  diagnostics_period_s: 0.2\n"
        // One worker: a hung plugin would hold the whole pool without the watchdog.
        "  workers: 1\n"
        "  watchdog_s: 1\n"
        // Calibrations only from the writer tagged "fitter" (this test's cal_).
        "  authority: { calibration: fitter }\n"
        "plugins:\n"
        // The per-sample compass: every pose's heading is exact from its first
        // sample (the orientation filter would settle over seconds).
        "  - name: heading\n"
        "    plugin: compass_heading\n"
        "  - plugin: " + test::test_plugin("probe") + "\n"
        "    params: { poison_sequence: 13 }\n"
        "    remap: { heading: probe/heading }\n"
        "  - name: stuck\n"
        "    plugin: " + test::test_plugin("probe") + "\n"
        "    params: { hang_sequence: 21 }\n"
        "    remap: { heading: stuck/heading }\n");
    start_host();

    dds::ParticipantOptions o;
    o.domain_id = test::kDomain;
    o.profile_file = test::loopback_profile();
    auto ctx = dds::DdsContext::create(o);
    ASSERT_TRUE(ctx) << ctx.error().message;
    ctx_ = std::move(*ctx);
    mag_ = std::make_unique<dds::TypedWriter<msg::MagBatch>>(
        std::move(*dds::TypedWriter<msg::MagBatch>::create(*ctx_, "it/raw/mag")));
    imu_ = std::make_unique<dds::TypedWriter<msg::ImuBatch>>(
        std::move(*dds::TypedWriter<msg::ImuBatch>::create(*ctx_, "it/raw/imu")));
    cal_ = std::make_unique<dds::TypedWriter<msg::Calibration>>(
        std::move(*dds::TypedWriter<msg::Calibration>::create(*ctx_, "it/calibration", "fitter")));
    headings_ = std::move(*dds::make_heading_reader(
        *ctx_, "it/heading", [this](const msg::Heading& h, int64_t) {
          std::lock_guard<std::mutex> lock(m_);
          by_time_[h.sample_time_ns()] = h;
        }));
    diagnostics_ = std::move(*dds::make_typed_reader<msg::Diagnostics>(
        *ctx_, "it/diagnostics", [this](const msg::Diagnostics& d, int64_t) {
          std::lock_guard<std::mutex> lock(m_);
          diag_[d.plugin().to_string()] = d;
        }));
    ASSERT_TRUE(test::wait_until(
        [&] {
          if (!host_->running()) return true;  // fail now, with the host's message
          // One DDS reader per topic per host, fanned out to heading and probe.
          return mag_->raw().matched_readers() >= 1 && imu_->raw().matched_readers() >= 1 &&
                 cal_->raw().matched_readers() >= 1 && headings_->matched_writers() >= 1;
        },
        30) && host_->running())
        << "host did not match (exit code " << host_->wait(0) << "); its log:\n"
        << test::read_file(dir_.path() + "/host.err");
  }

  void start_host(const std::string& log = "host.err") {
    auto host = Subprocess::start({{test::earmag_binary(), "run", "--config", config_}, "", dir_.path() + "/" + log});
    ASSERT_TRUE(host) << host.error().message;
    host_ = std::make_unique<Subprocess>(std::move(*host));
  }

  void TearDown() override {
    headings_.reset();
    diagnostics_.reset();
    mag_.reset();
    imu_.reset();
    cal_.reset();
    ctx_.reset();
    if (host_ && host_->running()) {
      EXPECT_EQ(host_->terminate(15), 0);
    }
  }

  // The calibration of this test's sensor model (kOffset, kGainY), committed.
  static msg::Calibration true_calibration(const std::string& device, uint32_t version) {
    msg::Calibration c;
    c.device_id(device);
    c.version(version);
    c.state(msg::CALIBRATION_COMMITTED);
    c.offset_x_ut(static_cast<float>(kOffset.x()));
    c.offset_y_ut(static_cast<float>(kOffset.y()));
    c.offset_z_ut(static_cast<float>(kOffset.z()));
    c.scale_ratio(static_cast<float>(1.0 / kGainY));
    c.residual_deg(0.8f);
    return c;
  }

  void publish_calibration(const std::string& device) { ASSERT_TRUE(cal_->write(true_calibration(device, 4))); }

  // One IMU batch at rest in pose r, then a magnetometer batch in the same
  // pose; returns the magnetometer sample times. Each pose starts 1 s of
  // sample time after the previous one: a bud that stopped sending and came
  // back in a new pose, so gravity restarts from the accelerometer instead of
  // easing towards it (the sensor "teleports" with no gyro signal).
  std::vector<int64_t> publish_pose(const std::string& device, const Eigen::Matrix3d& r,
                                    uint32_t seq) {
    const int64_t t0 = next_t0_;
    next_t0_ += 1'000'000'000LL;
    msg::ImuBatch imu;
    const std::string user = device.substr(0, device.find('/'));
    imu.device_id(device);
    imu.user_id(user);
    const Eigen::Vector3d up = r.transpose() * Eigen::Vector3d(0, 0, 9.81);
    for (int k = 0; k < 5; ++k) {
      msg::ImuSample s;
      s.sample_time_ns(t0 + k * 10'000'000LL);
      s.accel_x_mps2(static_cast<float>(up.x()));
      s.accel_y_mps2(static_cast<float>(up.y()));
      s.accel_z_mps2(static_cast<float>(up.z()));
      imu.samples().push_back(s);
    }
    EXPECT_TRUE(imu_->write(imu));
    std::this_thread::sleep_for(std::chrono::milliseconds(30));  // gravity first
    Eigen::Vector3d raw = r.transpose() * kFieldWorld;
    raw.y() *= kGainY;
    raw += kOffset;
    msg::MagBatch mag;
    mag.device_id(device);
    mag.user_id(user);
    mag.packet_sequence(seq);
    std::vector<int64_t> times;
    for (int k = 0; k < 4; ++k) {
      msg::MagSample s;
      s.sample_time_ns(t0 + 45'000'000LL + k * 12'500'000LL);
      s.x_ut(static_cast<float>(raw.x()));
      s.y_ut(static_cast<float>(raw.y()));
      s.z_ut(static_cast<float>(raw.z()));
      mag.samples().push_back(s);
      times.push_back(s.sample_time_ns());
    }
    EXPECT_TRUE(mag_->write(mag));
    return times;
  }

  // Publishes the pose until all four headings of one batch come back valid.
  // The heading of the last sample of a pose, valid or not. Best effort: the
  // first batch after discovery may be lost, so retry.
  std::optional<msg::Heading> any_heading_for(const std::string& device, const Eigen::Matrix3d& r) {
    std::optional<msg::Heading> got;
    for (uint32_t attempt = 0; attempt < 50 && !got; ++attempt) {
      const auto times = publish_pose(device, r, attempt);
      test::wait_until([&] {
        std::lock_guard<std::mutex> lock(m_);
        if (auto it = by_time_.find(times.back()); it != by_time_.end()) got = it->second;
        return got.has_value();
      }, 0.5);
    }
    return got;
  }

  std::vector<msg::Heading> headings_for(const std::string& device, const Eigen::Matrix3d& r) {
    for (uint32_t attempt = 0; attempt < 100; ++attempt) {
      const auto times = publish_pose(device, r, 100 + attempt);
      std::vector<msg::Heading> got;
      test::wait_until([&] {
        std::lock_guard<std::mutex> lock(m_);
        got.clear();
        for (int64_t t : times) {
          if (auto it = by_time_.find(t); it != by_time_.end()) got.push_back(it->second);
        }
        return got.size() == times.size();
      }, 0.5);
      bool all_valid = got.size() == times.size();
      for (const auto& h : got) all_valid = all_valid && h.valid();
      if (all_valid) return got;
    }
    return {};
  }

  test::TempDir dir_;
  std::string config_;
  int64_t next_t0_ = now_ns();
  std::unique_ptr<Subprocess> host_;
  std::unique_ptr<dds::DdsContext> ctx_;
  std::unique_ptr<dds::TypedWriter<msg::MagBatch>> mag_;
  std::unique_ptr<dds::TypedWriter<msg::ImuBatch>> imu_;
  std::unique_ptr<dds::TypedWriter<msg::Calibration>> cal_;
  std::unique_ptr<dds::DdsReader> headings_;
  std::unique_ptr<dds::DdsReader> diagnostics_;
  std::mutex m_;
  std::map<int64_t, msg::Heading> by_time_;
  std::map<std::string, msg::Diagnostics> diag_;
};

TEST_F(HostProcess, PublishesCalibratedTiltCompensatedHeadings) {
  publish_calibration("u1/left");
  struct Pose { double heading, pitch, roll; };
  for (const Pose p : {Pose{10, 0, 0}, Pose{100, 0, 0}, Pose{359.5, 0, 0}, Pose{200, 25, -15},
                       Pose{75, -30, 20}}) {
    const auto hs = headings_for("u1/left", pose(p.heading, p.pitch, p.roll));
    ASSERT_EQ(hs.size(), 4u) << "no valid headings for pose " << p.heading;
    for (const auto& h : hs) {
      double err = std::fmod(h.heading_deg() - p.heading + 540.0, 360.0) - 180.0;
      EXPECT_NEAR(err, 0.0, 0.05) << "pose " << p.heading << "/" << p.pitch << "/" << p.roll;
      EXPECT_GE(h.heading_deg(), 0.0f);
      EXPECT_LT(h.heading_deg(), 360.0f);
      EXPECT_NEAR(h.pitch_deg(), p.pitch, 0.05);
      EXPECT_NEAR(h.roll_deg(), p.roll, 0.05);
      EXPECT_EQ(h.calibration_version(), 4u);
      EXPECT_EQ(h.device_id().to_string(), "u1/left");
      EXPECT_GT(h.uncertainty_deg(), 0.7f);
      EXPECT_LT(h.uncertainty_deg(), 10.0f);
    }
  }
}

TEST_F(HostProcess, UncalibratedDeviceHeadingsAreInvalid) {
  const std::optional<msg::Heading> got = any_heading_for("u2/right", pose(45, 0, 0));
  ASSERT_TRUE(got);
  EXPECT_FALSE(got->valid());
  EXPECT_EQ(got->invalid_reason(), msg::HEADING_NO_CALIBRATION);
}

TEST_F(HostProcess, ThrowingPluginIsIsolatedAndReported) {
  publish_calibration("u1/left");
  ASSERT_EQ(headings_for("u1/left", pose(30, 0, 0)).size(), 4u);
  publish_pose("u1/left", pose(30, 0, 0), 13);  // the probe throws on sequence 13
  ASSERT_TRUE(test::wait_until([&] {
    std::lock_guard<std::mutex> lock(m_);
    return diag_.count("probe") && diag_["probe"].state() == msg::PLUGIN_ERROR;
  }, 10)) << test::read_file(dir_.path() + "/host.err");
  {
    std::lock_guard<std::mutex> lock(m_);
    const msg::Diagnostics& d = diag_["probe"];
    EXPECT_EQ(d.errors(), 1u);
    EXPECT_EQ(d.last_error().to_string(), "on_data: poisoned batch 13");
    EXPECT_EQ(d.host_id().to_string(), "it-host");
    EXPECT_EQ(diag_["heading"].state(), msg::PLUGIN_ACTIVE);
    EXPECT_EQ(diag_["heading"].errors(), 0u);
  }
  // The host and the heading plugin keep running.
  EXPECT_TRUE(host_->running());
  EXPECT_EQ(headings_for("u1/left", pose(120, 0, 0)).size(), 4u);

  // `earmag status` sees the same.
  const auto st = test::run_cli({"status", "--domain", std::to_string(test::kDomain), "--namespace", "it",
                                 "--wait", "3"});
  EXPECT_EQ(st.exit_code, 0) << st.err;
  EXPECT_NE(st.out.find("probe"), std::string::npos) << st.out;
  EXPECT_NE(st.out.find("ERROR"), std::string::npos) << st.out;
  EXPECT_NE(st.out.find("last error: on_data: poisoned batch 13"), std::string::npos) << st.out;
}

// The injection of issue 15: a calibration of a higher version from a writer
// the config does not name (a replayed recording, another tool, a second
// fitter) was applied by the heading stage. With host.authority it is refused
// and counted with its source, and the named fitter's calibrations still apply.
TEST_F(HostProcess, CalibrationsFromAWriterTheConfigDoesNotNameAreRefusedAndCounted) {
  auto foreign = dds::TypedWriter<msg::Calibration>::create(*ctx_, "it/calibration");  // no tag
  auto impostor = dds::TypedWriter<msg::Calibration>::create(*ctx_, "it/calibration", "offset_fit");
  ASSERT_TRUE(foreign && impostor);
  ASSERT_TRUE(test::wait_until([&] { return foreign->raw().matched_readers() >= 1 && impostor->raw().matched_readers() >= 1; }, 10));
  const msg::Calibration c = true_calibration("u1/left", 4242);
  ASSERT_TRUE(foreign->write(c));
  ASSERT_TRUE(impostor->write(c));
  // Both refused: the heading stage has no calibration, headings stay invalid.
  ASSERT_TRUE(test::wait_until([&] {
    std::lock_guard<std::mutex> lock(m_);
    if (!diag_.count("heading")) return false;
    bool foreign_seen = false, impostor_seen = false;
    for (const auto& r : diag_["heading"].rejected()) {
      foreign_seen = foreign_seen || (r.reason().to_string() == "host:unauthorized:(foreign)" && r.count() >= 1);
      impostor_seen = impostor_seen || (r.reason().to_string() == "host:unauthorized:offset_fit" && r.count() >= 1);
    }
    return foreign_seen && impostor_seen;
  }, 10)) << test::read_file(dir_.path() + "/host.err");
  const std::optional<msg::Heading> got = any_heading_for("u1/left", pose(30, 0, 0));
  ASSERT_TRUE(got);
  EXPECT_FALSE(got->valid()) << "a refused calibration was applied";
  EXPECT_EQ(got->invalid_reason(), msg::HEADING_NO_CALIBRATION);
  const std::string log = test::read_file(dir_.path() + "/host.err");
  EXPECT_NE(log.find("refused a sample on it/calibration from writer '(foreign)': host.authority accepts 'fitter' only"),
            std::string::npos) << log;
  // The named writer's calibration (a lower version) applies.
  publish_calibration("u1/left");
  EXPECT_EQ(headings_for("u1/left", pose(60, 0, 0)).size(), 4u);
}

// The fitter restarts without its state (a new writer, numbering from 1
// again) while the host keeps running: its later calibration is applied over
// the higher version the heading stage holds (issue 15: no lockout).
TEST_F(HostProcess, AFitterThatRestartsItsNumberingIsNotLockedOut) {
  msg::Calibration c = true_calibration("u1/left", 7);
  c.receive_time_ns(now_ns());
  ASSERT_TRUE(cal_->write(c));
  auto before = headings_for("u1/left", pose(30, 0, 0));
  ASSERT_EQ(before.size(), 4u);
  EXPECT_EQ(before.back().calibration_version(), 7u);

  cal_.reset();  // the fitter dies with its durable sample
  cal_ = std::make_unique<dds::TypedWriter<msg::Calibration>>(
      std::move(*dds::TypedWriter<msg::Calibration>::create(*ctx_, "it/calibration", "fitter")));
  ASSERT_TRUE(test::wait_until([&] { return cal_->raw().matched_readers() >= 1; }, 10));
  c.version(1);
  c.receive_time_ns(now_ns());
  ASSERT_TRUE(cal_->write(c));
  std::optional<msg::Heading> renumbered;
  for (int attempt = 0; attempt < 20 && !renumbered; ++attempt) {
    for (const auto& h : headings_for("u1/left", pose(60, 0, 0)))
      if (h.calibration_version() == 1u) renumbered = h;
  }
  ASSERT_TRUE(renumbered) << "the heading stage kept version 7: the restarted fitter is locked out";
  EXPECT_TRUE(renumbered->valid());
}

// A host that restarts learns the named writer's tag from discovery before
// that writer's durable calibration reaches it: the calibration applies at
// once, with no new publication (were the tag late, it would be refused as
// "(undiscovered)" and the heading stage would stay without it).
TEST_F(HostProcess, ARestartedHostTakesTheNamedWritersDurableCalibration) {
  publish_calibration("u1/left");
  ASSERT_EQ(headings_for("u1/left", pose(30, 0, 0)).size(), 4u);
  for (int round = 1; round <= 3; ++round) {
    ASSERT_EQ(host_->terminate(15), 0);
    const std::string log = "host." + std::to_string(round) + ".err";
    start_host(log);
    ASSERT_TRUE(test::wait_until([&] {
      return mag_->raw().matched_readers() >= 1 && imu_->raw().matched_readers() >= 1 &&
             headings_->matched_writers() >= 1;
    }, 30)) << test::read_file(dir_.path() + "/" + log);
    EXPECT_EQ(headings_for("u1/left", pose(30 + 40 * round, 0, 0)).size(), 4u) << "round " << round;
    const std::string text = test::read_file(dir_.path() + "/" + log);
    EXPECT_EQ(text.find("refused a sample"), std::string::npos) << text;
  }
}

TEST_F(HostProcess, HungPluginIsIsolatedAndTheHostGoesOn) {
  publish_calibration("u1/left");
  ASSERT_EQ(headings_for("u1/left", pose(30, 0, 0)).size(), 4u);
  publish_pose("u1/left", pose(30, 0, 0), 21);  // the stuck probe never returns from sequence 21
  ASSERT_TRUE(test::wait_until([&] {
    std::lock_guard<std::mutex> lock(m_);
    return diag_.count("stuck") && diag_["stuck"].state() == msg::PLUGIN_ERROR;
  }, 15)) << test::read_file(dir_.path() + "/host.err");
  {
    std::lock_guard<std::mutex> lock(m_);
    const std::string why = diag_["stuck"].last_error().to_string();
    EXPECT_EQ(why.rfind("on_data has not returned for ", 0), 0u) << why;
    EXPECT_NE(why.find("hung"), std::string::npos) << why;
    EXPECT_EQ(diag_["heading"].state(), msg::PLUGIN_ACTIVE);
  }
  // The one worker was given up with the hung call; a new one serves the rest.
  EXPECT_TRUE(host_->running());
  EXPECT_EQ(headings_for("u1/left", pose(120, 0, 0)).size(), 4u);
  // And the host still stops cleanly, without waiting for the hung call.
  host_->signal(SIGTERM);
  EXPECT_EQ(host_->wait(20), 0);
  const std::string log = test::read_file(dir_.path() + "/host.err");
  EXPECT_NE(log.find("plugin 'stuck' is hung: left to the end of the process"), std::string::npos) << log;
  EXPECT_NE(log.find("stopped cleanly"), std::string::npos) << log;
}

TEST_F(HostProcess, SigintShutsDownCleanly) {
  host_->signal(SIGINT);
  EXPECT_EQ(host_->wait(20), 0);
  const std::string log = test::read_file(dir_.path() + "/host.err");
  EXPECT_NE(log.find("stopping (SIGINT)"), std::string::npos) << log;
  EXPECT_NE(log.find("stopped cleanly"), std::string::npos) << log;
}

TEST_F(HostProcess, SigtermShutsDownCleanly) {
  host_->signal(SIGTERM);
  EXPECT_EQ(host_->wait(20), 0);
  EXPECT_NE(test::read_file(dir_.path() + "/host.err").find("stopping (SIGTERM)"), std::string::npos);
}

}  // namespace
}  // namespace earmag
