// Every shipped plugin, through the SDK's stage harness (as a partner's stage
// is tested): it configures with its declared defaults, activates, and takes
// a malformed message on each of its inputs (an id no device or user has, a
// NaN) without failing, counting a rejection for each: never a crash, never
// silently lost data. And the host-wide blocks a plugin lists (its table's
// host_settings) are what it reads.
#include "earmag/testing/stage_harness.hpp"

#include "earmag/domain/host_settings.h"

#include "support/test_env.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <limits>
#include <map>

namespace earmag::testing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A malformed message of each input type, as CDR bytes.
std::map<std::string, std::function<std::vector<uint8_t>()>> bad_inputs() {
  return {
      {"earmag::msg::MagBatch", [] {
         msg::MagBatch b;
         b.device_id("nobody");
         b.samples().push_back(msg::MagSample{});
         b.samples()[0].x_ut(kNaN);
         return sdk::cdr_encode(b);
       }},
      {"earmag::msg::ImuBatch", [] {
         msg::ImuBatch b;
         b.device_id("nobody");
         b.samples().push_back(msg::ImuSample{});
         b.samples()[0].accel_x_mps2(kNaN);
         return sdk::cdr_encode(b);
       }},
      {"earmag::msg::PhoneState", [] {
         msg::PhoneState s;
         s.user_id("");
         s.heading_deg(kNaN);
         return sdk::cdr_encode(s);
       }},
      {"earmag::msg::PhoneEvent", [] {
         msg::PhoneEvent e;
         e.user_id("");
         return sdk::cdr_encode(e);
       }},
      {"earmag::msg::AlignmentCandidate", [] {
         msg::AlignmentCandidate c;
         c.user_id("");
         c.phone_heading_deg(kNaN);
         return sdk::cdr_encode(c);
       }},
      {"earmag::msg::CalibrationReference", [] {
         msg::CalibrationReference r;
         r.device_id("nobody");
         r.accepted(true);
         r.phone_heading_deg(kNaN);
         return sdk::cdr_encode(r);
       }},
      {"earmag::msg::Calibration", [] {
         msg::Calibration c;
         c.device_id("nobody");
         c.offset_x_ut(kNaN);
         return sdk::cdr_encode(c);
       }},
      {"earmag::msg::CalibrationHealth", [] {
         msg::CalibrationHealth h;
         h.device_id("nobody");
         return sdk::cdr_encode(h);
       }},
      {"earmag::msg::Heading", [] {
         msg::Heading h;
         h.device_id("nobody");
         h.heading_deg(kNaN);
         return sdk::cdr_encode(h);
       }},
      {"earmag::msg::HeadingBatch", [] {
         msg::Heading h;
         h.device_id("somebody/left");  // not the batch's device
         h.heading_deg(kNaN);
         msg::HeadingBatch b;
         b.device_id("nobody");
         b.headings().push_back(h);
         return sdk::cdr_encode(b);
       }},
      {"earmag::msg::Orientation", [] {
         msg::Orientation o;
         o.device_id("nobody");
         o.qw(kNaN);
         o.tilt_valid(true);  // claims a tilt (an orientation without one is a normal message, not malformed)
         o.heading_valid(true);
         return sdk::cdr_encode(o);
       }},
      {"earmag::msg::InterferenceModel", [] {
         msg::InterferenceModel m;
         m.device_id("nobody");
         return sdk::cdr_encode(m);
       }},
  };
}

TEST(EveryPlugin, RefusesMalformedInputWithACounter) {
  const auto bad = bad_inputs();
  int plugins = 0;
  for (const auto& entry : std::filesystem::directory_iterator(test::plugin_dir())) {
    if (entry.path().extension() != ".so") continue;
    PluginLibrary lib = PluginLibrary::open(entry.path().string());
    const earmag_plugin_v1* t = lib.table();
    SCOPED_TRACE(t->name);
    StageHarness h(t);
    h.set_time(1'767'225'600'000'000'000);  // 2026-01-01: a clock the stages find plausible
    ASSERT_EQ(h.configure(), "");
    ASSERT_EQ(h.activate(), "");
    ++plugins;
    if (std::string(t->name) == "null_sink") continue;  // reads and drops by design (benchmarks)
    for (uint32_t i = 0; i < t->input_count; ++i) {
      const std::string type = t->inputs[i].type_name, topic = t->inputs[i].topic;
      ASSERT_TRUE(bad.count(type)) << "no malformed " << type << " for " << topic;
      const uint64_t before = h.total_rejects();
      EXPECT_EQ(h.deliver_cdr(topic, bad.at(type)()), "") << topic;
      EXPECT_GT(h.total_rejects(), before) << t->name << " took a malformed " << type << " on " << topic
                                                << " without counting it";
    }
  }
  EXPECT_GE(plugins, 13);
}

// The blocks a plugin's table lists are the ones it reads: an out-of-range
// value of one of a listed block's settings is refused at configure, and one
// of a block it does not list changes nothing.
TEST(EveryPlugin, ReadsTheHostBlocksItLists) {
  const auto& host = domain::host_setting_params();
  int readers = 0;
  for (const auto& entry : std::filesystem::directory_iterator(test::plugin_dir())) {
    if (entry.path().extension() != ".so") continue;
    PluginLibrary lib = PluginLibrary::open(entry.path().string());
    const earmag_plugin_v1* t = lib.table();
    SCOPED_TRACE(t->name);
    const std::string listed = t->host_settings ? std::string(",") + t->host_settings + "," : "";
    readers += !listed.empty();
    for (const char* block : {domain::kSiteBlock, domain::kLimitsBlock}) {
      const bool lists = listed.find(std::string(",") + block + ",") != std::string::npos;
      bool refused = false;
      for (uint32_t i = 0; i < host.count(); ++i) {
        const earmag_param_decl& d = host.decls()[i];
        if (std::string(d.name).rfind(std::string(block) + ".", 0) != 0) continue;
        StageHarness h(t);
        h.set_time(1'767'225'600'000'000'000);
        h.set_host_setting(d.name, sdk::shortest_text(d.max_value + 1));
        const std::string why = h.configure();
        if (!lists) {
          EXPECT_EQ(why, "") << d.name << " refused by a plugin that does not list " << block;
        }
        refused = refused || why.find(std::string("host setting ") + d.name) != std::string::npos;
      }
      if (lists) {
        EXPECT_TRUE(refused) << t->name << " lists " << block << ": but reads none of its settings";
      }
    }
  }
  EXPECT_GE(readers, 10);
}

}  // namespace
}  // namespace earmag::testing
