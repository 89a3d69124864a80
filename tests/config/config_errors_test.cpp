// One bad config file per error case (tests/config/bad/), each expecting its
// message with file and line. Plugin-level checks (parameters, loading) go
// through Host::prepare, the same path `earmag run` takes.
#include "config/host_config.h"
#include "host/host.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <set>
#include <vector>

namespace earmag {
namespace {

struct BadCase {
  const char* file;
  const char* expected;  // substring of the message, starting with ":line: "
};

std::string bad(const std::string& name) { return test::source_dir() + "/tests/config/bad/" + name; }

// Loads through the whole pre-start path: parse, then load plugins and check params.
std::string first_error(const std::string& path) {
  auto cfg = config::load_host_config(path);
  if (!cfg) return cfg.error().message;
  auto host = host::Host::prepare(*cfg);
  if (!host) return host.error().message;
  return "";
}

class BadConfig : public ::testing::TestWithParam<BadCase> {
 protected:
  static void SetUpTestSuite() { test::add_test_plugins_to_search_path(); }
};

TEST_P(BadConfig, FailsWithFileLineAndReason) {
  const BadCase& c = GetParam();
  const std::string path = bad(c.file);
  const std::string message = first_error(path);
  ASSERT_FALSE(message.empty()) << c.file << " was accepted";
  EXPECT_EQ(message.find(path + c.expected), 0u) << "got: " << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << "not one line: " << message;
}

INSTANTIATE_TEST_SUITE_P(
    EveryCase, BadConfig,
    ::testing::Values(
        BadCase{"unknown_top_level_key.yaml", ":3: unknown key 'plugin' in top level (allowed: host, site, limits, plugins)"},
        BadCase{"site_unknown_key.yaml", ":4: unknown key 'latitude' in site (allowed: latitude_deg, longitude_deg, altitude_km, decimal_year)"},
        BadCase{"site_out_of_range.yaml", ":4: site.latitude_deg = 95 is out of range [-90, 90]"},
        BadCase{"limits_wrong_type.yaml", ":4: limits.max_clock_skew_s must be a number, got 'soon'"},
        BadCase{"site_date_outside_model.yaml", ":3: site: decimal_year: a fixed date must lie within WMM2025's validity (2025.0-2030.0)"},
        BadCase{"namespace_too_long.yaml", ":3: host.namespace must be at most 255 characters without spaces"},
        BadCase{"param_text_too_long.yaml", ":6: probe.label is longer than 4096 characters"},
        BadCase{"site_in_plugin_params.yaml", ":8: plugin 'offset_fit' (offset_fit) has no parameter 'latitude_deg': it is a host-wide setting, set it in the config's site: block"},
        BadCase{"site_not_a_map.yaml", ":3: 'site' must be a map"},
        BadCase{"param_nested_unknown.yaml", ":7: plugin 'probe' (probe) has no parameter 'nested.levle' (declared: "},
        BadCase{"unknown_host_key.yaml", ":3: unknown key 'domian_id' in host"},
        BadCase{"domain_not_integer.yaml", ":3: host.domain_id must be an integer, got 'three'"},
        BadCase{"domain_out_of_range.yaml", ":3: host.domain_id = 300 is out of range [0, 232]"},
        BadCase{"profile_missing.yaml", ":2: DDS profile file not found: "},
        BadCase{"profile_not_given.yaml", ":2: host.profile_file is required"},
        BadCase{"security_missing.yaml", ":3: host.security: no identity directory "},
        BadCase{"plugin_not_found.yaml", ":5: plugin 'headng' not found (looked for libearmag_headng.so in: "},
        BadCase{"plugin_key_missing.yaml", ":4: plugins[0]: missing required key 'plugin'"},
        BadCase{"plugins_not_a_list.yaml", ":4: 'plugins' must be a list"},
        BadCase{"plugins_empty.yaml", ":3: 'plugins' is empty: nothing to run"},
        BadCase{"duplicate_instance_name.yaml", ":5: duplicate plugin instance name 'heading'"},
        BadCase{"duplicate_key.yaml", ":4: duplicate key 'domain_id' in host"},
        BadCase{"invalid_yaml.yaml", ":6: invalid YAML: "},
        BadCase{"period_not_number.yaml", ":3: host.diagnostics_period_s must be a number, got 'often'"},
        BadCase{"watchdog_out_of_range.yaml", ":3: host.watchdog_s = -1 is out of range [0, 3600]"},
        BadCase{"wake_coalesce_out_of_range.yaml", ":3: host.wake_coalesce_us = 200000 is out of range [0, 100000]"},
        BadCase{"authority_not_an_instance.yaml", ":3: host.authority.calibration: 'offset fit' is not a plugin instance name (1..64 characters without spaces or '/')"},
        BadCase{"namespace_slash.yaml", ":3: host.namespace must not start or end with '/'"},
        BadCase{"remap_not_a_map.yaml", ":5: plugins[0].remap must be a map"},
        BadCase{"unknown_plugin_key.yaml", ":5: unknown key 'parameters' in plugins[0] (allowed: name, plugin, params, remap)"},
        BadCase{"param_unknown.yaml", ":7: plugin 'heading' (heading) has no parameter 'gravity_tau' (declared: "},
        BadCase{"param_wrong_type.yaml", ":6: heading.max_tilt_deg must be a number, got 'steep'"},
        BadCase{"param_out_of_range.yaml", ":6: heading.max_tilt_deg = 95 is out of range [10, 89]"},
        BadCase{"param_bool_wrong.yaml", ":6: heading.estimate_mag_latency must be true or false"},
        BadCase{"param_int_not_integer.yaml", ":6: heading.max_devices must be an integer, got '10.5'"},
        BadCase{"plugin_wrong_abi.yaml", ":4: plugin 'abi_wrong_version': "},
        BadCase{"plugin_missing_symbols.yaml", ":4: plugin 'missing_symbols': "},
        BadCase{"plugin_not_earmag.yaml", ":4: plugin 'not_a_plugin': "},
        BadCase{"remap_unknown_topic.yaml", ":6: plugin 'heading' (heading) has no topic 'raw/mgg' to remap (its topics: raw/mag, "},
        BadCase{"remap_bad_target.yaml", ":6: remap target '/' is not a topic name"},
        BadCase{"param_key_not_scalar.yaml", ":6: parameter name must be a string"},
        BadCase{"capacity_not_a_map.yaml", ":3: host.capacity must be a map (devices, users, ...)"},
        BadCase{"capacity_unknown_key.yaml", ":4: unknown key 'device' in host.capacity (allowed: devices, users, diagnostics, idle_timeout_s)"},
        BadCase{"capacity_out_of_range.yaml", ":4: host.capacity.devices = 0 is out of range [1, 100000]"},
        BadCase{"capacity_not_integer.yaml", ":5: host.capacity.users must be an integer, got 'many'"},
        BadCase{"shard_not_a_map.yaml", ":3: host.shard must be a map { index, count }"},
        BadCase{"shard_incomplete.yaml", ":3: host.shard needs both index and count"},
        BadCase{"shard_index_out_of_range.yaml", ":3: host.shard.index = 2 is out of range [0, 1]"},
        BadCase{"ownership_strength_out_of_range.yaml", ":3: host.ownership_strength = 0 is out of range [1, 1000000]"},
        BadCase{"lease_out_of_range.yaml", ":3: host.lease_s = 0.1 is out of range [0.5, 3600]"},
        BadCase{"host_remap_bad_target.yaml", ":3: remap target '/' is not a topic name"}),
    [](const ::testing::TestParamInfo<BadCase>& param_info) {
      std::string n = param_info.param.file;
      return n.substr(0, n.find('.'));
    });

TEST(BadConfigDetail, LoaderReasonsReachTheMessage) {
  test::add_test_plugins_to_search_path();
  EXPECT_NE(first_error(bad("plugin_wrong_abi.yaml")).find("plugin ABI mismatch: built for ABI 99, this host speaks ABI 4"),
            std::string::npos);
  EXPECT_NE(first_error(bad("plugin_missing_symbols.yaml")).find("missing: activate, on_data, on_timer"),
            std::string::npos);
  EXPECT_NE(first_error(bad("plugin_not_earmag.yaml")).find("is not an earmag plugin"), std::string::npos);
}

TEST(BadConfigDetail, EveryBadFileHasACase) {
  // A bad file without an expectation would be dead weight; keep the two in step.
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(test::source_dir() + "/tests/config/bad"))
    files += e.path().extension() == ".yaml";
  EXPECT_EQ(files, 51u);
}

// site: and limits: are the host's: every declared setting kept with the
// config's value or its default, for the plugins' contexts (what reaches a
// plugin: lifecycle_test's HostSettingsReachThePluginThroughItsContext).
TEST(GoodConfig, SiteAndLimitsAreHostSettings) {
  auto cfg = config::load_host_config(test::source_dir() + "/tests/config/good/site.yaml");
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->host_settings.at("site.latitude_deg"), "-33.899999999999999");
  EXPECT_EQ(cfg->host_settings.at("site.longitude_deg"), "18.399999999999999");
  EXPECT_EQ(cfg->host_settings.at("site.decimal_year"), "2026.5");
  EXPECT_EQ(cfg->host_settings.at("site.altitude_km"), "0");  // not in site: the default
  EXPECT_EQ(cfg->host_settings.at("limits.max_clock_skew_s"), "30");
  EXPECT_EQ(cfg->host_settings.at("limits.max_field_ut"), "1000");
  EXPECT_EQ(cfg->host_settings.size(), 6u);
  EXPECT_EQ(cfg->host_blocks_set, (std::set<std::string>{"site", "limits"}));
  // Not plugin parameters: nothing of them is passed as one.
  for (const auto& p : cfg->plugins) {
    auto lib = host::PluginLibrary::open(p.library_path);
    ASSERT_TRUE(lib) << lib.error().message;
    auto params = config::resolve_params(p, cfg->file, (*lib)->table());
    ASSERT_TRUE(params) << params.error().message;
    for (const auto& [name, value] : *params)
      EXPECT_TRUE(name != "latitude_deg" && name != "max_clock_skew_s" && name != "max_field_ut") << p.name << " " << name;
  }
  // The plugins say which blocks they read.
  auto checks = host::PluginLibrary::open(cfg->plugins[0].library_path);
  ASSERT_TRUE(checks);
  EXPECT_EQ((*checks)->host_settings(), (std::vector<std::string>{"site", "limits"}));
}

// A host's plugin instances are capped (each local reader is matched with
// each local writer at start): past the cap, an error at once, not a start
// that takes minutes.
TEST(BadConfigDetail, TooManyPluginInstances) {
  std::string text = "host:\n  profile_file: " + test::source_dir() + "/deploy/profiles/udp_loopback.xml\nplugins:\n";
  for (size_t i = 0; i <= config::kMaxPluginInstances; ++i)
    text += "  - { plugin: null_sink, name: n" + std::to_string(i) + " }\n";
  auto cfg = config::parse_host_config(text, "many.yaml");
  ASSERT_FALSE(cfg);
  EXPECT_EQ(cfg.error().message,
            "many.yaml:4: 'plugins' has 257 instances, more than 256 (a host's limit: split them over hosts)");
}

TEST(GoodConfig, HostSettingsDefaultWithoutSiteOrLimits) {
  auto cfg = config::load_host_config(test::source_dir() + "/tests/config/good/full.yaml");
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_TRUE(cfg->host_blocks_set.empty());
  EXPECT_EQ(cfg->host_settings.at("site.latitude_deg"), "52.2");  // the declaration's default
  EXPECT_EQ(cfg->host_settings.at("limits.max_clock_skew_s"), "600");
}

// A group's parameters written nested or dotted name the same parameter.
TEST(GoodConfig, GroupedParametersNestedOrDotted) {
  test::add_test_plugins_to_search_path();
  auto cfg = config::load_host_config(test::source_dir() + "/tests/config/good/nested.yaml");
  ASSERT_TRUE(cfg) << cfg.error().message;
  ASSERT_EQ(cfg->plugins.size(), 2u);
  for (const auto& [p, expected] : {std::pair{&cfg->plugins[0], "3"}, std::pair{&cfg->plugins[1], "4"}}) {
    auto lib = host::PluginLibrary::open(p->library_path);
    ASSERT_TRUE(lib) << lib.error().message;
    auto params = config::resolve_params(*p, cfg->file, (*lib)->table());
    ASSERT_TRUE(params) << params.error().message;
    const std::map<std::string, std::string> resolved(params->begin(), params->end());
    EXPECT_EQ(resolved.at("nested.level"), expected);
  }
}

TEST(GoodConfig, EveryKeyIsRead) {
  auto cfg = config::load_host_config(test::source_dir() + "/tests/config/good/full.yaml");
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->host_id, "gateway-7");
  EXPECT_EQ(cfg->domain_id, 42u);
  EXPECT_EQ(cfg->profile_name, "earmag");
  EXPECT_EQ(cfg->topic_namespace, "site-a");
  EXPECT_DOUBLE_EQ(cfg->diagnostics_period_s, 0.5);
  EXPECT_EQ(cfg->queue_capacity, 128u);
  EXPECT_EQ(cfg->wake_coalesce_us, 250u);
  EXPECT_EQ(cfg->capacity.devices, 300u);
  EXPECT_EQ(cfg->capacity.users, 120u);
  EXPECT_EQ(cfg->capacity.diagnostics, 64u);
  EXPECT_DOUBLE_EQ(cfg->capacity_idle_timeout_s, 90.0);
  ASSERT_EQ(cfg->plugin_path.size(), 1u);
  EXPECT_EQ(cfg->plugin_path[0], test::source_dir() + "/tests/plugins");
  ASSERT_EQ(cfg->plugins.size(), 1u);
  const auto& p = cfg->plugins[0];
  EXPECT_EQ(p.name, "heading-left");
  EXPECT_EQ(p.library_path, test::plugin_dir() + "/libearmag_heading.so");
  EXPECT_EQ(p.remaps.at("raw/mag"), "bridge/raw/mag");
  EXPECT_EQ(p.where, test::source_dir() + "/tests/config/good/full.yaml:18");
  EXPECT_EQ(cfg->shard, (dds::Shard{1, 3}));
  EXPECT_EQ(cfg->ownership_strength, 40u);
  EXPECT_DOUBLE_EQ(cfg->lease_s, 2.5);
  EXPECT_EQ(cfg->remaps.at("raw/imu"), "/bridge/raw/imu");

  auto lib = host::PluginLibrary::open(p.library_path);
  ASSERT_TRUE(lib) << lib.error().message;
  auto params = config::resolve_params(p, cfg->file, (*lib)->table());
  ASSERT_TRUE(params) << params.error().message;
  std::map<std::string, std::string> m(params->begin(), params->end());
  EXPECT_EQ(m.at("estimate_mag_latency"), "false");
  EXPECT_EQ(m.at("max_tilt_deg"), "60");
  EXPECT_EQ(m.at("max_devices"), "16");
  EXPECT_EQ(m.at("tau_acc_s"), "2");
  EXPECT_EQ(m.at("mag_heading_noise_deg"), "3");  // a default, as the schema writes it (shortest form)
  EXPECT_EQ(params->size(), (*lib)->table().param_count);
}

TEST(ConfigText, DefaultsApply) {
  test::TempDir dir;
  const std::string path = dir.write("c.yaml", "host:\n  profile_file: " + test::loopback_profile() +
                                                   "\nplugins:\n  - plugin: heading\n");
  auto cfg = config::load_host_config(path);
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->domain_id, 0u);
  EXPECT_EQ(cfg->topic_namespace, "earmag");
  EXPECT_EQ(cfg->profile_name, "earmag");
  EXPECT_FALSE(cfg->host_id.empty());
  EXPECT_EQ(cfg->plugins.at(0).name, "heading");
  EXPECT_EQ(cfg->capacity.devices, 1024u);
  EXPECT_EQ(cfg->capacity.users, 512u);
  EXPECT_EQ(cfg->workers, 2u);
  EXPECT_EQ(cfg->wake_coalesce_us, 1000u);
  EXPECT_TRUE(cfg->shard.everyone());
  EXPECT_EQ(cfg->ownership_strength, 100u);
  EXPECT_EQ(cfg->lease_s, 0.0);
  EXPECT_TRUE(cfg->remaps.empty());
}

TEST(ConfigText, CapacityDevicesAloneGivesTwoBudsPerUser) {
  test::TempDir dir;
  const std::string path = dir.write("c.yaml", "host:\n  profile_file: " + test::loopback_profile() +
                                                   "\n  capacity: { devices: 401 }\nplugins:\n  - plugin: heading\n");
  auto cfg = config::load_host_config(path);
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->capacity.devices, 401u);
  EXPECT_EQ(cfg->capacity.users, 201u);
}

TEST(ConfigText, MissingFileNamed) {
  auto cfg = config::load_host_config("/nonexistent/gateway.yaml");
  ASSERT_FALSE(cfg);
  EXPECT_EQ(cfg.error().message, "/nonexistent/gateway.yaml: cannot read config file: cannot open: No such file or directory");
}

}  // namespace
}  // namespace earmag
