// The SDK's stage harness (earmag/testing/stage_harness.hpp) behaves as the
// host does where a partner's test relies on it: parameters refused as a
// config would be, writes suppressed outside activation, timers on the manual
// clock, rejections counted, a plugin's exception reported. Driven through the
// real probe plugin's and heading plugin's shared objects.
#include "earmag/testing/stage_harness.hpp"

#include "support/test_env.h"

#include <gtest/gtest.h>

#include <map>

namespace earmag::testing {
namespace {

msg::MagBatch batch(const std::string& dev, uint32_t seq, int samples) {
  msg::MagBatch b;
  b.device_id(dev);
  b.packet_sequence(seq);
  for (int i = 0; i < samples; ++i) b.samples().push_back(msg::MagSample{});
  return b;
}

class Harness : public ::testing::Test {
 protected:
  PluginLibrary probe_ = PluginLibrary::open(test::test_plugin("probe"));
};

TEST_F(Harness, ParametersAreCheckedLikeAConfig) {
  {
    StageHarness h(probe_.table());
    EXPECT_EQ(h.set("no_such", "1").configure(), "no parameter 'no_such'");
  }
  {
    StageHarness h(probe_.table());
    EXPECT_EQ(h.set("gain", "11").configure(), "gain: '11' is out of range");
  }
  {
    StageHarness h(probe_.table());
    EXPECT_EQ(h.set("work_us", "1.5").configure(), "work_us: '1.5' is not an integer");
  }
  {
    StageHarness h(probe_.table());
    EXPECT_EQ(h.set("enabled", "yes").configure(), "enabled: 'yes' is not true or false");
  }
  StageHarness h(probe_.table());
  ASSERT_EQ(h.set("label", "L").configure(), "");
  EXPECT_EQ(h.resolved_params().at("label"), "L");
  EXPECT_EQ(h.resolved_params().at("gain"), "1.0");  // the declared default
}

TEST_F(Harness, PublishesOnlyWhileActiveAndCountsTheRest) {
  StageHarness h(probe_.table());
  ASSERT_EQ(h.configure(), "");
  EXPECT_EQ(h.suppressed_writes(), 1u);  // the probe publishes from on_configure
  ASSERT_EQ(h.activate(), "");
  h.set_time(5'000);
  ASSERT_EQ(h.deliver("raw/mag", batch("u/left", 1, 3)), "");
  ASSERT_EQ(h.deliver("raw/mag", batch("u/left", 2, 0)), "");
  const auto out = h.published<msg::Heading>("heading");
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].device_id(), "u/left");
  EXPECT_EQ(out[0].sample_time_ns(), 5'000);  // ctx.now_ns() is the manual clock
  EXPECT_EQ(out[1].heading_deg(), 2.0f);
  EXPECT_EQ(h.rejects("empty_batch"), 1u);
  ASSERT_EQ(h.deactivate(), "");
  EXPECT_EQ(h.suppressed_writes(), 2u);  // and from on_deactivate
  EXPECT_EQ(h.publication_count("heading"), 2u);
}

TEST_F(Harness, TimersFireAsTheClockPassesThem) {
  StageHarness h(probe_.table());
  ASSERT_EQ(h.set("timer_period_ms", "100").configure(), "");
  ASSERT_EQ(h.activate(), "");
  ASSERT_EQ(h.advance(350'000'000), "");  // 100, 200, 300 ms
  ASSERT_EQ(h.deliver("raw/mag", batch("u/left", 1, 1)), "");
  EXPECT_EQ(h.published<msg::Heading>("heading").back().calibration_version(), 3u);
  ASSERT_EQ(h.advance(50'000'000), "");  // 400 ms
  ASSERT_EQ(h.deliver("raw/mag", batch("u/left", 2, 1)), "");
  EXPECT_EQ(h.published<msg::Heading>("heading").back().calibration_version(), 4u);
  EXPECT_THROW(h.set_time(0), std::logic_error);
  // A UNIX start time set after configure would fire 1.7e10 times: an error, not a hang.
  EXPECT_THROW(h.set_time(1'767'225'600'000'000'000), std::logic_error);
}

TEST_F(Harness, ReportsWhatThePluginThrowsAndUndeclaredTopics) {
  StageHarness h(probe_.table());
  ASSERT_EQ(h.set("poison_sequence", "7").configure(), "");
  ASSERT_EQ(h.activate(), "");
  EXPECT_EQ(h.deliver("raw/mag", batch("u/left", 7, 1)), "on_data failed: on_data: poisoned batch 7");
  EXPECT_EQ(h.deliver("raw/imu", batch("u/left", 1, 1)), "the plugin has no reader on 'raw/imu'");
  // A subscription to a topic the plugin did not declare fails its configure, as in the host.
  StageHarness undeclared(probe_.table());
  EXPECT_EQ(undeclared.set("subscribe_also", "raw/other").configure(),
            "configure failed: configure: cannot subscribe to 'raw/other'");
  ASSERT_FALSE(undeclared.log().empty());  // and the harness says why, as the host logs it
  EXPECT_EQ(undeclared.log().back().second, "'raw/other' [earmag::msg::MagBatch] is not a declared input");
}

TEST_F(Harness, DrivesARealStage) {
  PluginLibrary heading = PluginLibrary::open(test::plugin_dir() + "/libearmag_heading.so");
  StageHarness h(heading.table());
  ASSERT_EQ(h.configure(), "");
  ASSERT_EQ(h.activate(), "");
  msg::MagBatch b = batch("u0/left", 1, 1);
  b.samples()[0].x_ut(std::nanf(""));
  ASSERT_EQ(h.deliver("raw/mag", b), "");
  EXPECT_EQ(h.publication_count("heading"), 0u);
  EXPECT_GE(h.all_rejects().size(), 1u);  // the NaN is counted, under the stage's own reason
  EXPECT_THROW(PluginLibrary::open(test::test_plugin_dir() + "/libearmag_not_a_plugin.so"),
               std::runtime_error);
}

// The shipped plugins' schemas (earmag/params.hpp) check at configure what
// the host's range check cannot: cross-field rules and choices.
TEST(RealPlugins, RefuseWhatTheirSchemaForbids) {
  auto configure = [](const char* plugin, std::map<std::string, std::string> params) {
    PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_" + plugin + ".so");
    StageHarness h(lib.table());
    for (const auto& [k, v] : params) h.set(k, v);
    return h.configure();
  };
  EXPECT_EQ(configure("lr_fusion", {{"flag_threshold_deg", "5"}}),
            "configure failed: configure: unflag_threshold_deg must not exceed flag_threshold_deg");
  EXPECT_EQ(configure("offset_fit", {{"robust_loss", "tukey"}}),
            "configure failed: configure: robust_loss: 'tukey' is not one of huber, cauchy, none");
  EXPECT_EQ(configure("reference_checks", {{"radio_policy", "maybe"}}),
            "configure failed: configure: radio_policy: 'maybe' is not one of reject, accept, flag");
  EXPECT_EQ(configure("offset_fit", {{"robust_loss", "cauchy"}}), "");
}

// The site and the input limits are host-wide settings, read through the
// context: not parameters, checked by the plugin's schema when they arrive.
TEST(RealPlugins, ReadHostSettingsThroughTheContext) {
  auto configure = [](const char* plugin, std::map<std::string, std::string> params,
                      std::map<std::string, std::string> host) {
    PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_" + plugin + ".so");
    StageHarness h(lib.table());
    for (const auto& [k, v] : params) h.set(k, v);
    for (const auto& [k, v] : host) h.set_host_setting(k, v);
    return h.configure();
  };
  EXPECT_EQ(configure("offset_fit", {}, {{"site.latitude_deg", "-33.9"}, {"limits.max_clock_skew_s", "30"}}), "");
  EXPECT_EQ(configure("reference_checks", {}, {{"site.decimal_year", "2040"}}),
            "configure failed: configure: site: decimal_year: a fixed date must lie within WMM2025's validity "
            "(2025.0-2030.0)");
  EXPECT_EQ(configure("reference_checks", {}, {{"site.latitude_deg", "95"}}),
            "configure failed: configure: host setting site.latitude_deg = 95 is out of range [-90, 90]");
  EXPECT_EQ(configure("heading", {}, {{"limits.max_field_ut", "lots"}}),
            "configure failed: configure: parameter 'limits.max_field_ut': 'lots' is not a number");
  // Not a parameter of any plugin any more.
  EXPECT_NE(configure("offset_fit", {{"latitude_deg", "-33.9"}}, {}).find("latitude_deg"), std::string::npos);
}

}  // namespace
}  // namespace earmag::testing
