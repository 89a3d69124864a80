// The earmag command as a user runs it: exit codes, one-line errors, output.
#include "dds/typed_endpoints.h"
#include "support/cli_runner.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <csignal>
#include <thread>

namespace earmag {
namespace {

using test::run_cli;

std::string bad(const std::string& name) { return test::source_dir() + "/tests/config/bad/" + name; }

class Cli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::add_test_plugins_to_search_path(); }
};

TEST_F(Cli, VersionAndHelp) {
  auto v = run_cli({"--version"});
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_EQ(v.out.rfind("earmag 2.0.0 (plugin ABI 4)", 0), 0u) << v.out;
  for (const char* sub : {"run", "plugins", "echo", "status", "demo", "field"}) {
    auto h = run_cli({sub, "--help"});
    EXPECT_EQ(h.exit_code, 0) << sub;
    EXPECT_NE(h.out.find("Usage"), std::string::npos) << sub << ": " << h.out;
  }
}

TEST_F(Cli, UsageErrorsExit2) {
  EXPECT_EQ(run_cli({}).exit_code, 2);
  EXPECT_EQ(run_cli({"frobnicate"}).exit_code, 2);
  EXPECT_EQ(run_cli({"run"}).exit_code, 2);  // --config is required
  EXPECT_EQ(run_cli({"echo", "raw/mag", "--domain", "999"}).exit_code, 2);
}

TEST_F(Cli, RunWithMissingPluginFailsWithOneLine) {
  auto r = run_cli({"run", "--config", bad("plugin_not_found.yaml")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.err.rfind("earmag run: " + bad("plugin_not_found.yaml") + ":5: plugin 'headng' not found", 0), 0u)
      << r.err;
  EXPECT_EQ(test::line_count(r.err), 1u) << r.err;
}

TEST_F(Cli, RunWithUnknownKeyFailsWithOneLine) {
  auto r = run_cli({"run", "--config", bad("unknown_host_key.yaml")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.err, "earmag run: " + bad("unknown_host_key.yaml") +
                       ":3: unknown key 'domian_id' in host (allowed: id, domain_id, profile_file, "
                       "profile, namespace, diagnostics_period_s, queue_capacity, workers, wake_coalesce_us, watchdog_s, capacity, plugin_path, authority, "
            "security, shard, ownership_strength, lease_s, remap)\n");
}

TEST_F(Cli, RunWithBadParameterIsAConfigError) {
  auto r = run_cli({"run", "--config", bad("param_out_of_range.yaml")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.err, "earmag run: " + bad("param_out_of_range.yaml") +
                       ":6: heading.max_tilt_deg = 95 is out of range [10, 89]\n");
}

TEST_F(Cli, RunWithWrongAbiPluginFailsWithOneLine) {
  auto r = run_cli({"run", "--config", bad("plugin_wrong_abi.yaml")});
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_NE(r.err.find(":4: plugin 'abi_wrong_version': "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("plugin ABI mismatch: built for ABI 99, this host speaks ABI 4"), std::string::npos);
  EXPECT_EQ(test::line_count(r.err), 1u) << r.err;
}

TEST_F(Cli, RunWithThrowingConfigureFailsWithOneLine) {
  test::TempDir dir;
  const std::string cfg = dir.write("c.yaml", "host:\n  domain_id: " + std::to_string(test::kDomain) +
                                                  "\n  profile_file: " + test::loopback_profile() +
                                                  "\nplugins:\n  - plugin: throwing_configure\n");
  auto r = run_cli({"--log-level", "warn", "run", "--config", cfg});
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_EQ(r.err, "earmag run: " + cfg + ":5: plugin 'throwing_configure' (throwing_configure): configure "
                   "failed: configure: calibration store /nonexistent is not writable\n");
}

TEST_F(Cli, RunForADurationExitsZero) {
  test::TempDir dir;
  const std::string cfg = dir.write("c.yaml", "host:\n  domain_id: " + std::to_string(test::kDomain) +
                                                  "\n  profile_file: " + test::loopback_profile() +
                                                  "\nplugins:\n  - plugin: heading\n");
  auto r = run_cli({"run", "--config", cfg, "--duration", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("DDS participant on domain " + std::to_string(test::kDomain) + ", profile 'earmag' from " +
                       test::loopback_profile()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stopped cleanly"), std::string::npos);
}

TEST_F(Cli, PluginsListsNameVersionAbiAndPorts) {
  auto r = run_cli({"plugins", "--json", "--dir", test::plugin_dir()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto all = nlohmann::json::parse(r.out);
  nlohmann::json j;
  for (const auto& p : all) {
    EXPECT_FALSE(p.contains("error")) << p.dump();  // every installed plugin loads
    if (p.contains("name") && p["name"] == "heading") j = p;
  }
  ASSERT_FALSE(j.is_null()) << r.out;
  EXPECT_EQ(j["version"], "3.0.0");  // 3: one HeadingBatch per magnetometer batch on `heading`
  EXPECT_EQ(j["abi"], 4);  // 4: HeadingBatch
  EXPECT_EQ(j["inputs"][0]["topic"], "raw/mag");
  EXPECT_EQ(j["outputs"][0]["type"], "earmag::msg::HeadingBatch");

  // A directory named with --dir is what the caller asked about: one plugin
  // in it that does not load fails the command (exit 4), the listing still complete.
  auto broken = run_cli({"plugins", "--json", "--dir", test::test_plugin_dir()});
  ASSERT_EQ(broken.exit_code, 4);
  const auto b = nlohmann::json::parse(broken.out);
  int errors = 0, ok = 0;
  for (const auto& p : b) (p.contains("error") ? errors : ok)++;
  EXPECT_EQ(ok, 2);      // probe, throwing_configure
  EXPECT_EQ(errors, 7);  // the deliberately broken ones, each with its reason

  auto cfg = run_cli({"plugins", "--config", bad("plugin_missing_symbols.yaml")});
  EXPECT_EQ(cfg.exit_code, 4);
  EXPECT_NE(cfg.err.find("missing: activate, on_data, on_timer"), std::string::npos) << cfg.err;
}

// docs/parameters.md is the plugins' own declarations, regenerated; a plugin
// whose parameters change without the page fails here.
TEST_F(Cli, TheParameterReferenceIsTheDeclarations) {
  auto r = run_cli({"plugins", "--markdown", "--dir", test::plugin_dir()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, test::read_file(test::source_dir() + "/docs/parameters.md"))
      << "regenerate: build/bin/earmag plugins --markdown --dir build/plugins > docs/parameters.md";
}

TEST_F(Cli, EchoPrintsJsonLines) {
  dds::ParticipantOptions o;
  o.domain_id = test::kDomain;
  o.profile_file = test::loopback_profile();
  auto ctx = dds::DdsContext::create(o);
  ASSERT_TRUE(ctx);
  auto w = dds::TypedWriter<msg::MagBatch>::create(**ctx, "echo-ns/raw/mag");
  ASSERT_TRUE(w);
  std::atomic<bool> stop{false};
  std::thread pub([&] {
    uint32_t seq = 0;
    while (!stop) {
      msg::MagBatch b;
      b.device_id("u9/left");
      b.packet_sequence(seq++);
      msg::MagSample s;
      s.sample_time_ns(123);
      s.x_ut(1.5f);
      b.samples().push_back(s);
      (void)w->write(b);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  auto r = run_cli({"echo", "raw/mag", "--count", "2", "--timeout", "30", "--domain",
                    std::to_string(test::kDomain), "--namespace", "echo-ns"});
  stop = true;
  pub.join();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::line_count(r.out), 2u) << r.out;
  const auto j = nlohmann::json::parse(r.out.substr(0, r.out.find('\n')));
  EXPECT_EQ(j["device_id"], "u9/left");
  EXPECT_EQ(j["samples"][0]["x_ut"], 1.5);
  EXPECT_EQ(j["samples"][0]["sample_time_ns"], 123);
}

TEST_F(Cli, EchoNeedsATypeForUnknownTopics) {
  auto r = run_cli({"echo", "some/private/topic", "--timeout", "0.1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("pass --type"), std::string::npos);
}

TEST_F(Cli, StatusWithoutHostsExits6) {
  auto r = run_cli({"status", "--domain", std::to_string(test::kDomain), "--namespace", "nobody-here",
                    "--wait", "0.5"});
  EXPECT_EQ(r.exit_code, 6);
  EXPECT_NE(r.err.find("no host published diagnostics"), std::string::npos) << r.err;
}

TEST_F(Cli, FieldPrintsTheWorldMagneticModel) {
  auto r = run_cli({"field", "--lat", "52.2", "--lon", "0.12", "--date", "2026.5", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["model"], "WMM-2025");
  // Cambridge, UK: about 49 µT total, 66-67° inclination, declination near 1° E.
  EXPECT_NEAR(j["total_nt"].get<double>(), 49000, 1000);
  EXPECT_NEAR(j["inclination_deg"].get<double>(), 66.5, 1.5);
  EXPECT_NEAR(j["declination_deg"].get<double>(), 1.0, 1.5);
  EXPECT_EQ(run_cli({"field", "--lat", "52", "--lon", "0", "--date", "2031"}).exit_code, 2);
}

}  // namespace
// Every file a command reads is a regular file: a device (/dev/zero never
// ends) or a FIFO (its open would wait for a writer, its read forever) is a
// one-line error at once, not a hang, a crash or an exhausted memory.
TEST_F(Cli, DevicesAndFifosAsInputAreOneLineErrors) {
  test::TempDir dir;
  const std::string fifo = dir.path() + "/in.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string config = test::source_dir() + "/deploy/gateway.yaml";
  const std::string out = dir.path() + "/out.mcap";
  for (const std::string& input : {std::string("/dev/zero"), fifo}) {
    const std::vector<std::vector<std::string>> commands = {
        {"eval", input},
        {"replay", input, "--lockstep", "--config", config, "--out", out},
        {"run", "--config", input},
        {"sim", "--scenario", input, "--out", out},
    };
    for (const auto& args : commands) {
      SCOPED_TRACE(args[0] + " " + input);
      const auto r = run_cli(args, 10);
      EXPECT_GT(r.exit_code, 0);  // not 0, not killed by the timeout (-1) or a signal
      EXPECT_NE(r.err.find(input + ": "), std::string::npos) << r.err;
      EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
      EXPECT_LE(std::count(r.err.begin(), r.err.end(), '\n'), 2) << r.err;
    }
  }
}

// A batch command that does not poll for signals (here a lockstep replay of
// 20 simulated minutes) still ends within a second of SIGINT, with 130.
TEST_F(Cli, LockstepReplayEndsPromptlyOnSigint) {
  test::TempDir dir;
  const std::string in = dir.path() + "/in.mcap";
  ASSERT_EQ(run_cli({"sim", "--scenario", "wild-outdoor", "--duration", "1200", "--out", in, "-q"}, 120).exit_code, 0);
  auto p = Subprocess::start({{test::earmag_binary(), "--log-level", "error", "replay", in, "--lockstep", "--config",
                               test::source_dir() + "/deploy/gateway.yaml", "--out", dir.path() + "/out.mcap", "-q"},
                              dir.path() + "/stdout", dir.path() + "/stderr"});
  ASSERT_TRUE(p) << p.error().message;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ASSERT_TRUE(p->running()) << "the replay ended before the signal: make the recording longer";
  const auto sent = std::chrono::steady_clock::now();
  p->signal(SIGINT);
  const int rc = p->wait(5);
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  EXPECT_EQ(rc, 130);
  EXPECT_LT(took_s, 1.0);
  EXPECT_NE(test::read_file(dir.path() + "/stderr").find("earmag replay: interrupted"), std::string::npos);
}

// A timed replay waiting for its next message (a gap in the recording, here
// stretched by --rate 0.001 to seconds) still ends within a second of SIGINT.
TEST_F(Cli, TimedReplayEndsPromptlyOnSigintWhileWaitingForAMessage) {
  test::TempDir dir;
  const std::string in = dir.path() + "/in.mcap";
  ASSERT_EQ(run_cli({"sim", "--scenario", "static", "--duration", "5", "--out", in, "-q"}, 60).exit_code, 0);
  auto p = Subprocess::start({{test::earmag_binary(), "--log-level", "error", "replay", in, "--rate", "0.001",
                               "--domain", std::to_string(test::kDomain), "--namespace", "timed-replay-sigint", "-q"},
                              dir.path() + "/stdout", dir.path() + "/stderr"});
  ASSERT_TRUE(p) << p.error().message;
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  ASSERT_TRUE(p->running()) << test::read_file(dir.path() + "/stderr");
  const auto sent = std::chrono::steady_clock::now();
  p->signal(SIGINT);
  const int rc = p->wait(30);
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  EXPECT_EQ(rc, 130) << test::read_file(dir.path() + "/stderr");
  EXPECT_LT(took_s, 1.0);
}

}  // namespace earmag
