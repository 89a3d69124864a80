// The host's guarantees, checked from inside a plugin (the probe) over real
// DDS on this test's own domain: outputs suppressed until active, callbacks
// serialized, failures isolated, the host clock, and the shutdown order.

#include "dds/typed_endpoints.h"
#include "host/host.h"
#include "host/plugin_instance.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace earmag::host {
namespace {

class Lifecycle : public ::testing::Test {
 protected:
  void SetUp() override {
    dds::ParticipantOptions o;
    o.domain_id = test::kDomain;
    o.profile_file = test::loopback_profile();
    auto ctx = dds::DdsContext::create(o);
    ASSERT_TRUE(ctx) << ctx.error().message;
    ctx_ = std::move(*ctx);
    transport_ = std::make_unique<DdsTransport>(*ctx_);
    timers_ = std::make_unique<LiveTimerService>(clock_);
    auto reader = dds::make_typed_reader<msg::Heading>(
        *ctx_, "t/heading", [this](const msg::Heading& h, int64_t) {
          std::lock_guard<std::mutex> lock(m_);
          outputs_.push_back(h);
        });
    ASSERT_TRUE(reader) << reader.error().message;
    reader_ = std::move(*reader);
    // The heading stages publish a HeadingBatch per magnetometer batch: the
    // tests running them remap their output here (the probe's is a Heading).
    auto stage = dds::make_heading_reader(*ctx_, "t/stage/heading", [this](const msg::Heading& h, int64_t) {
      std::lock_guard<std::mutex> lock(m_);
      outputs_.push_back(h);
    });
    ASSERT_TRUE(stage) << stage.error().message;
    stage_reader_ = std::move(*stage);
  }
  void TearDown() override {
    instances_.clear();
    executor_.reset();  // after the instances whose strands run on it
    reader_.reset();
    stage_reader_.reset();
    timers_.reset();
    transport_.reset();
    ctx_.reset();
  }

  PluginInstance& make(const std::string& plugin, const std::string& name,
                       std::vector<std::pair<std::string, std::string>> params = {},
                       const Clock* clock = nullptr, uint32_t capacity = 4096,
                       const std::map<std::string, std::string>* host_settings = nullptr) {
    auto lib = PluginLibrary::open(test::test_plugin(plugin));
    EXPECT_TRUE(lib) << lib.error().message;
    HostServices s;
    s.transport = transport_.get();
    s.clock = clock ? clock : &clock_;
    s.timers = timers_.get();
    s.topics = dds::TopicNames("t");
    s.queue_capacity = capacity;
    s.host_settings = host_settings;
    s.executor = executor_.get();
    instances_.push_back(std::make_unique<PluginInstance>(name, *lib, s, std::map<std::string, std::string>{}));
    params_[instances_.back().get()] = std::move(params);
    return *instances_.back();
  }
  // Every declared param with its default, overridden by `over`.
  static std::vector<std::pair<std::string, std::string>> probe_params(
      std::map<std::string, std::string> over = {}) {
    std::map<std::string, std::string> p = {
        {"poison_sequence", "-1"}, {"timer_period_ms", "0"}, {"work_us", "0"}, {"label", "probe"},
        {"gain", "1"},             {"enabled", "true"},      {"subscribe_also", ""}};
    for (auto& [k, v] : over) p[k] = v;
    return {p.begin(), p.end()};
  }
  static std::vector<uint8_t> batch(uint32_t seq, int samples = 1, const std::string& device = "u/left") {
    msg::MagBatch b;
    b.device_id(device);
    b.packet_sequence(seq);
    for (int i = 0; i < samples; ++i) b.samples().push_back(msg::MagSample());
    return sdk::cdr_encode(b);
  }
  size_t outputs() {
    std::lock_guard<std::mutex> lock(m_);
    return outputs_.size();
  }
  // The probe advertises (handle 1) before it subscribes (handle 2).
  static constexpr earmag_handle kProbeReader = 2;

  SystemClock clock_;
  std::unique_ptr<dds::DdsContext> ctx_;
  std::unique_ptr<DdsTransport> transport_;
  std::unique_ptr<TimerService> timers_;
  std::unique_ptr<dds::DdsReader> reader_;
  std::unique_ptr<dds::DdsReader> stage_reader_;  // t/stage/heading
  std::unique_ptr<Executor> executor_;  // set before make(): pooled strands; none: a thread each
  std::vector<std::unique_ptr<PluginInstance>> instances_;
  std::map<PluginInstance*, std::vector<std::pair<std::string, std::string>>> params_;
  std::mutex m_;
  std::vector<msg::Heading> outputs_;
};

TEST_F(Lifecycle, StatesFollowTheLifecycle) {
  PluginInstance& p = make("probe", "p");
  EXPECT_EQ(p.state(), msg::PLUGIN_UNCONFIGURED);
  EXPECT_FALSE(p.activate());  // not configured yet
  ASSERT_TRUE(p.configure(probe_params()));
  EXPECT_EQ(p.state(), msg::PLUGIN_INACTIVE);
  EXPECT_FALSE(p.configure(probe_params()));  // only once
  ASSERT_TRUE(p.activate());
  EXPECT_EQ(p.state(), msg::PLUGIN_ACTIVE);
  ASSERT_TRUE(p.deactivate());
  EXPECT_EQ(p.state(), msg::PLUGIN_INACTIVE);
  ASSERT_TRUE(p.cleanup());
  EXPECT_EQ(p.state(), msg::PLUGIN_UNCONFIGURED);
  p.shutdown();
  EXPECT_EQ(p.state(), msg::PLUGIN_FINALIZED);
}

TEST_F(Lifecycle, OutputsSuppressedUntilActive) {
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params()));
  // The probe published once from on_configure: counted, not sent.
  EXPECT_EQ(p.snapshot().suppressed, 1u);
  // Inputs while inactive are dropped with a reason, not delivered.
  p.deliver(kProbeReader, batch(1), 0);
  EXPECT_EQ(p.snapshot().dropped, 1u);
  EXPECT_EQ(p.snapshot().rejected.at("host:inactive"), 1u);
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(test::wait_until([&] { return reader_->matched_writers() > 0; }, 10));
  p.deliver(kProbeReader, batch(2), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 1; }, 10));
  {
    std::lock_guard<std::mutex> lock(m_);
    EXPECT_EQ(outputs_[0].user_id().to_string(), "probe");  // not the configure-time sample
  }
  EXPECT_EQ(p.snapshot().published, 1u);
  EXPECT_EQ(p.snapshot().received, 1u);
  ASSERT_TRUE(p.deactivate());
  p.deliver(kProbeReader, batch(3), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(outputs(), 1u);
}

// The config's site: and limits: reach a plugin through its context
// (earmag_host_api.host_setting), not its parameters.
TEST_F(Lifecycle, HostSettingsReachThePluginThroughItsContext) {
  const std::map<std::string, std::string> settings = {{"site.latitude_deg", "-33.9"}};
  PluginInstance& p = make("probe", "p", {}, nullptr, 4096, &settings);
  ASSERT_TRUE(p.configure(probe_params({{"label_from_host_setting", "site.latitude_deg"}})));
  ASSERT_TRUE(p.activate());
  PluginInstance& q = make("probe", "q", {}, nullptr, 4096, &settings);
  ASSERT_TRUE(q.configure(probe_params({{"label_from_host_setting", "limits.max_field_ut"}})));
  ASSERT_TRUE(q.activate());
  ASSERT_TRUE(test::wait_until([&] { return reader_->matched_writers() > 0; }, 10));
  p.deliver(kProbeReader, batch(1), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 1; }, 10));
  // Another device: heading is exclusively owned (docs/topics.md), and of two
  // writers of one device at the same strength a reader hears only one.
  q.deliver(kProbeReader, batch(2, 1, "v/left"), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 2; }, 10));
  std::lock_guard<std::mutex> lock(m_);
  EXPECT_EQ(outputs_[0].user_id().to_string(), "-33.9");
  EXPECT_EQ(outputs_[1].user_id().to_string(), "(unset)");  // a setting the host does not have
}

TEST_F(Lifecycle, SuppressedAgainAfterDeactivate) {
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params()));
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(p.deactivate());  // the probe publishes from on_deactivate
  EXPECT_EQ(p.snapshot().suppressed, 2u);
  EXPECT_EQ(p.snapshot().published, 0u);
}

TEST_F(Lifecycle, ReactivationKeepsTimers) {
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params({{"timer_period_ms", "5"}})));
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(test::wait_until([&] { return reader_->matched_writers() > 0; }, 10));
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  p.deliver(kProbeReader, batch(1), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 1; }, 10));
  ASSERT_TRUE(p.deactivate());
  ASSERT_TRUE(p.activate());
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  p.deliver(kProbeReader, batch(2), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 2; }, 10));
  std::lock_guard<std::mutex> lock(m_);
  EXPECT_GT(outputs_[0].calibration_version(), 0u);
  EXPECT_GT(outputs_[1].calibration_version(), outputs_[0].calibration_version());
}

TEST_F(Lifecycle, CleanupThenConfigureStartsFresh) {
  // A reconfigured instance has one reader per input and a new plugin object:
  // a sample published once over DDS arrives once, counted from 1 again.
  auto w = dds::TypedWriter<msg::MagBatch>::create(*ctx_, "t/raw/mag");
  ASSERT_TRUE(w);
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params()));
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(p.deactivate());
  ASSERT_TRUE(p.cleanup());
  EXPECT_TRUE(p.input_topics().empty());
  ASSERT_TRUE(p.configure(probe_params()));
  ASSERT_TRUE(p.activate());
  ASSERT_EQ(p.input_topics().size(), 1u);
  ASSERT_TRUE(test::wait_until([&] { return w->raw().matched_readers() == 1 && reader_->matched_writers() > 0; }, 10));
  msg::MagBatch b;
  b.device_id("u/left");
  b.samples().push_back(msg::MagSample());
  ASSERT_TRUE(w->write(b));
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 1; }, 10));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(outputs(), 1u);
  EXPECT_EQ(p.snapshot().received, 1u);
  std::lock_guard<std::mutex> lock(m_);
  EXPECT_EQ(outputs_[0].heading_deg(), 1.0f);
}

TEST_F(Lifecycle, DurableInputPublishedBeforeActivationArrives) {
  // A calibration published while the heading stage is configured but not
  // yet active (another plugin restoring it) must reach it once active.
  auto cal = dds::TypedWriter<msg::Calibration>::create(*ctx_, "t/calibration");
  auto imu = dds::TypedWriter<msg::ImuBatch>::create(*ctx_, "t/raw/imu");
  auto mag = dds::TypedWriter<msg::MagBatch>::create(*ctx_, "t/raw/mag");
  ASSERT_TRUE(cal && imu && mag);
  // The compass: one IMU and one magnetometer sample give a valid heading.
  auto lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_compass_heading.so");
  ASSERT_TRUE(lib);
  HostServices s;
  s.transport = transport_.get();
  s.clock = &clock_;
  s.timers = timers_.get();
  s.topics = dds::TopicNames("t");
  PluginInstance heading("h", *lib, s, {{"heading", "stage/heading"}});
  std::vector<std::pair<std::string, std::string>> params;
  for (uint32_t i = 0; i < (*lib)->table().param_count; ++i)
    params.emplace_back((*lib)->table().params[i].name, (*lib)->table().params[i].default_value);
  ASSERT_TRUE(heading.configure(params));
  msg::Calibration c;
  c.device_id("u/left");
  c.version(9);
  c.state(msg::CALIBRATION_COMMITTED);
  c.scale_ratio(1.0f);
  ASSERT_TRUE(cal->write(c));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(heading.activate());
  ASSERT_TRUE(test::wait_until([&] {
    return imu->raw().matched_readers() == 1 && mag->raw().matched_readers() == 1 &&
           stage_reader_->matched_writers() > 0;
  }, 10));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the durable sample's delivery
  const int64_t t0 = clock_.now_ns();
  msg::ImuBatch ib;
  ib.device_id("u/left");
  msg::ImuSample is;
  is.sample_time_ns(t0);
  is.accel_z_mps2(9.81f);
  ib.samples().push_back(is);
  ASSERT_TRUE(imu->write(ib));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  msg::MagBatch mb;
  mb.device_id("u/left");
  msg::MagSample ms;
  ms.sample_time_ns(t0 + 10'000'000);
  ms.x_ut(19.0f);
  ms.z_ut(-46.0f);
  mb.samples().push_back(ms);
  ASSERT_TRUE(mag->write(mb));
  ASSERT_TRUE(test::wait_until([&] { return outputs() >= 1; }, 10));
  std::lock_guard<std::mutex> lock(m_);
  EXPECT_TRUE(outputs_.back().valid()) << "reason " << outputs_.back().invalid_reason();
  EXPECT_EQ(outputs_.back().calibration_version(), 9u);
  heading.shutdown();
}

TEST_F(Lifecycle, CallbacksAreSerialized) {
  // Eight threads deliver at once, timers fire meanwhile, each callback busy
  // for 50 µs: the probe would notice any overlap.
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params({{"timer_period_ms", "1"}, {"work_us", "50"}})));
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(test::wait_until([&] { return reader_->matched_writers() > 0; }, 10));
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 50; ++i) {
        p.deliver(kProbeReader, batch(static_cast<uint32_t>(i)), 0);
        // Paced, so timer firings queue up between deliveries, not behind all of them.
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    });
  for (auto& t : threads) t.join();
  ASSERT_TRUE(test::wait_until([&] { return p.snapshot().received == 400; }, 20));
  ASSERT_TRUE(test::wait_until([&] { return outputs() >= 390; }, 10));  // best effort over loopback
  std::lock_guard<std::mutex> lock(m_);
  uint32_t timers = 0;
  for (const auto& h : outputs_) {
    EXPECT_EQ(h.pitch_deg(), 0.0f) << "two callbacks ran at once";
    timers = std::max(timers, h.calibration_version());
  }
  EXPECT_GT(timers, 0u);  // the timer did fire in between
  EXPECT_EQ(p.snapshot().errors, 0u);
}

TEST_F(Lifecycle, FailingCallbackIsolatesOnlyThatPlugin) {
  PluginInstance& bad = make("probe", "bad", probe_params({{"poison_sequence", "7"}, {"label", "bad"}}));
  PluginInstance& good = make("probe", "good", probe_params({{"label", "good"}}));
  ASSERT_TRUE(bad.configure(params_[&bad]));
  ASSERT_TRUE(good.configure(params_[&good]));
  ASSERT_TRUE(bad.activate());
  ASSERT_TRUE(good.activate());
  bad.deliver(kProbeReader, batch(7), 0);
  ASSERT_TRUE(test::wait_until([&] { return bad.state() == msg::PLUGIN_ERROR; }, 5));
  const InstanceSnapshot s = bad.snapshot();
  EXPECT_EQ(s.errors, 1u);
  EXPECT_EQ(s.last_error, "on_data: poisoned batch 7");
  // Isolated: further input is dropped with a reason; its neighbour carries on.
  bad.deliver(kProbeReader, batch(8), 0);
  EXPECT_EQ(bad.snapshot().rejected.at("host:in_error"), 1u);
  good.deliver(kProbeReader, batch(7), 0);
  ASSERT_TRUE(test::wait_until([&] { return good.snapshot().received == 1; }, 5));
  EXPECT_EQ(good.state(), msg::PLUGIN_ACTIVE);
  EXPECT_EQ(good.snapshot().errors, 0u);
}

// A callback that never returns (a deadlock in a plugin) used to hold its
// worker for good: with one worker, every other plugin of the host stopped
// with it, silently, and shutdown waited forever. The watchdog isolates it.
TEST_F(Lifecycle, WatchdogIsolatesAHungCallbackAndTheOthersGoOn) {
  executor_ = std::make_unique<Executor>(1);  // one worker: the hung call holds the whole pool
  PluginInstance& hung = make("probe", "hung", probe_params({{"hang_sequence", "3"}, {"label", "hung"}}));
  PluginInstance& good = make("probe", "good", probe_params({{"label", "good"}}));
  ASSERT_TRUE(hung.configure(params_[&hung]));
  ASSERT_TRUE(good.configure(params_[&good]));
  ASSERT_TRUE(hung.activate());
  ASSERT_TRUE(good.activate());
  auto steady_ns = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
  constexpr int64_t kLimitNs = 300'000'000;
  hung.deliver(kProbeReader, batch(3), 0);
  ASSERT_TRUE(test::wait_until([&] { return hung.snapshot().received == 1; }, 5));
  good.deliver(kProbeReader, batch(1), 0);
  EXPECT_FALSE(hung.watchdog(steady_ns(), kLimitNs));  // not yet past the limit
  ASSERT_TRUE(test::wait_until([&] { return hung.watchdog(steady_ns(), kLimitNs); }, 5));
  EXPECT_TRUE(hung.hung());
  EXPECT_EQ(hung.state(), msg::PLUGIN_ERROR);
  const InstanceSnapshot s = hung.snapshot();
  EXPECT_EQ(s.errors, 1u);
  EXPECT_EQ(s.last_error.rfind("on_data has not returned for ", 0), 0u) << s.last_error;
  EXPECT_FALSE(hung.watchdog(steady_ns(), kLimitNs));  // reported once
  // A new worker runs the rest: the neighbour's queued batch, and more.
  ASSERT_TRUE(test::wait_until([&] { return good.snapshot().received == 1; }, 5));
  good.deliver(kProbeReader, batch(2), 0);
  ASSERT_TRUE(test::wait_until([&] { return good.snapshot().received == 2; }, 5));
  EXPECT_EQ(good.state(), msg::PLUGIN_ACTIVE);
  EXPECT_EQ(executor_->threads(), 1u);
  hung.deliver(kProbeReader, batch(4), 0);
  EXPECT_EQ(hung.snapshot().rejected.at("host:in_error"), 1u);
  // Shutdown does not wait for the hung call; the instance (and its library)
  // is left alive for it, as the host leaves it.
  hung.shutdown();
  EXPECT_EQ(hung.state(), msg::PLUGIN_FINALIZED);
  for (auto& inst : instances_)
    if (inst.get() == &hung) (void)inst.release();
}

TEST_F(Lifecycle, FailingConfigureReported) {
  PluginInstance& p = make("throwing_configure", "tc");
  Status s = p.configure({});
  ASSERT_FALSE(s);
  EXPECT_EQ(s.message(), "plugin 'tc' (throwing_configure): configure failed: configure: "
                         "calibration store /nonexistent is not writable");
  EXPECT_EQ(p.state(), msg::PLUGIN_UNCONFIGURED);
  EXPECT_EQ(p.snapshot().last_error, s.message());
}

TEST_F(Lifecycle, PluginReadsOnlyTheHostClock) {
  ManualClock manual;
  manual.advance_to(1'700'000'000'123'456'789);
  PluginInstance& p = make("probe", "p", {}, &manual);
  ASSERT_TRUE(p.configure(probe_params()));
  ASSERT_TRUE(p.activate());
  ASSERT_TRUE(test::wait_until([&] { return reader_->matched_writers() > 0; }, 10));
  p.deliver(kProbeReader, batch(1), 0);
  ASSERT_TRUE(test::wait_until([&] { return outputs() == 1; }, 10));
  std::lock_guard<std::mutex> lock(m_);
  EXPECT_EQ(outputs_[0].sample_time_ns(), 1'700'000'000'123'456'789);
}

TEST_F(Lifecycle, FullQueueDropsAreCounted) {
  PluginInstance& p = make("probe", "p", {}, nullptr, /*capacity=*/16);
  ASSERT_TRUE(p.configure(probe_params({{"work_us", "2000"}})));
  ASSERT_TRUE(p.activate());
  for (int i = 0; i < 200; ++i) p.deliver(kProbeReader, batch(static_cast<uint32_t>(i)), 0);
  const InstanceSnapshot s = p.snapshot();
  ASSERT_GT(s.rejected.count("host:queue_full"), 0u);
  p.shutdown();
  const InstanceSnapshot after = p.snapshot();
  // Nothing vanishes: every sample was processed or counted as dropped.
  EXPECT_EQ(after.received + after.dropped, 200u);
}

TEST_F(Lifecycle, RejectionsCountedByReason) {
  PluginInstance& p = make("probe", "p");
  ASSERT_TRUE(p.configure(probe_params()));
  ASSERT_TRUE(p.activate());
  p.deliver(kProbeReader, batch(1, /*samples=*/0), 0);
  p.deliver(kProbeReader, {0x00, 0x01, 0x00, 0x00, 0xff}, 0);  // truncated CDR
  ASSERT_TRUE(test::wait_until([&] { return p.snapshot().received == 2; }, 5));
  const InstanceSnapshot s = p.snapshot();
  EXPECT_EQ(s.rejected.at("empty_batch"), 1u);
  EXPECT_EQ(s.rejected.at("malformed_cdr"), 1u);
  EXPECT_EQ(p.state(), msg::PLUGIN_ACTIVE);
}

TEST_F(Lifecycle, UndeclaredTopicRefusedAtConfigure) {
  PluginInstance& p = make("probe", "p");
  Status s = p.configure(probe_params({{"subscribe_also", "raw/imu"}}));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.message(), "plugin 'p' (probe): configure failed: configure: cannot subscribe to "
                         "'raw/imu': 'raw/imu' is not a declared input of probe (declared: raw/mag)");
}

TEST_F(Lifecycle, RemapsApplyToDeclaredTopics) {
  auto lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_heading.so");
  ASSERT_TRUE(lib);
  HostServices s;
  s.transport = transport_.get();
  s.clock = &clock_;
  s.topics = dds::TopicNames("t");
  PluginInstance heading("h", *lib, s, {{"raw/mag", "other/raw/mag"}, {"heading", "stage/heading"}});
  std::vector<std::pair<std::string, std::string>> params;
  for (uint32_t i = 0; i < (*lib)->table().param_count; ++i)
    params.emplace_back((*lib)->table().params[i].name, (*lib)->table().params[i].default_value);
  ASSERT_TRUE(heading.configure(params));
  const auto inputs = heading.input_topics();
  EXPECT_NE(std::find(inputs.begin(), inputs.end(), "t/other/raw/mag"), inputs.end());
  EXPECT_NE(std::find(inputs.begin(), inputs.end(), "t/raw/imu"), inputs.end());
  heading.shutdown();
}

}  // namespace
}  // namespace earmag::host
