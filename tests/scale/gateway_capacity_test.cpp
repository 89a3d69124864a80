// A gateway at the scale it is sized for, as an operator runs it: `earmag run`
// with the calibration pipeline, `earmag sim --live` playing many users into
// it over UDP loopback, `earmag status` reading what the host says it got.
//
// - Within capacity, every raw batch the simulator published (its own
//   recording of them, --out beside --live) reaches the host's one reader of
//   the topic, every device flows through the heading stage, and the only
//   loss the host reports is the simulator's modelled packet loss, counted to
//   the packet from the gaps in the published packet_sequence.
// - Past capacity, the host refuses the extra devices by name, and says so on
//   diagnostics/ingress, in `earmag status` and when it stops.
#include "earmag/messages.hpp"
#include "support/cli_runner.h"
#include "support/gateway_observations.h"
#include "support/test_env.h"
#include "util/subprocess.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <csignal>
#include <map>
#include <set>
#include <string>

namespace earmag {
namespace {

using test::run_cli;

const std::string kDomain = std::to_string(test::kDomain);

std::string gateway_config(const test::TempDir& dir, const std::string& ns, int devices, int users) {
  return dir.write(ns + ".yaml",
                   "host:\n  id: " + ns + "\n  domain_id: " + kDomain + "\n  profile_file: " +
                       test::loopback_profile() + "\n  namespace: " + ns +
                       "\n  capacity: { devices: " + std::to_string(devices) +
                       ", users: " + std::to_string(users) +
                       " }\nplugins:\n  - plugin: unlock_events\n  - plugin: reference_checks\n"
                       "  - plugin: offset_fit\n  - plugin: drift_monitor\n  - plugin: heading\n"
                       "  - plugin: lr_fusion\n");
}

std::map<std::string, nlohmann::json> ingress(const std::string& ns) { return test::ingress_by_topic(kDomain, ns); }

class GatewayScale : public ::testing::Test {
 protected:
  void start_host(const std::string& config) {
    auto h = Subprocess::start({{test::earmag_binary(), "run", "--config", config},
                                dir_.path() + "/host.out", dir_.path() + "/host.err"});
    ASSERT_TRUE(h) << h.error().message;
    host_.emplace(std::move(*h));
    ASSERT_TRUE(test::wait_until([&] {
      return test::read_file(dir_.path() + "/host.err").find("running 6 plugin(s)") != std::string::npos;
    }, 30)) << test::read_file(dir_.path() + "/host.err");
  }
  std::string stop_host() {
    host_->signal(SIGINT);
    EXPECT_EQ(host_->wait(30), 0);
    return test::read_file(dir_.path() + "/host.err");
  }
  test::TempDir dir_;
  std::optional<Subprocess> host_;
};

TEST_F(GatewayScale, FortyUsersWithinCapacityLoseNothingInDds) {
  const std::string ns = "scale40";
  start_host(gateway_config(dir_, ns, 96, 48));
  const std::string rec = dir_.path() + "/sim.mcap";
  // Wild-outdoor models the radio link's packet loss before the bridge.
  auto sim = run_cli({"sim", "--scenario", "wild-outdoor", "--users", "40", "--duration", "30",
                      "--rate", "3", "--live", "--out", rec, "--wait-for", "1", "--domain", kDomain,
                      "--namespace", ns, "-q"}, 120);
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  const test::PublishedMag sent = test::published_mag(rec);
  ASSERT_EQ(sent.batches.size(), 80u);
  ASSERT_GT(sent.missing, 0u) << "the scenario should model packet loss";

  // The diagnostics are a snapshot a second old at most, and under load the
  // last batches may still be on their way: read them again until everything
  // sent is in, or 15 s have passed (then the comparison below says what is missing).
  auto in = ingress(ns);
  for (int i = 0; i < 5 && in.count(ns + "/raw/mag") &&
                  in.at(ns + "/raw/mag")["received"].get<uint64_t>() < sent.total; ++i)
    in = ingress(ns);
  ASSERT_TRUE(in.count(ns + "/raw/mag")) << "no ingress diagnostics for raw/mag";
  const auto& mag = in.at(ns + "/raw/mag");
  EXPECT_EQ(mag["received"].get<uint64_t>(), sent.total);
  EXPECT_EQ(mag["dds_lost"].get<uint64_t>(), 0u);
  EXPECT_EQ(mag["dds_rejected_instances"].get<uint64_t>(), 0u);
  EXPECT_EQ(mag["over_capacity"].get<uint64_t>(), 0u);
  EXPECT_EQ(mag["admitted"].get<uint64_t>(), 80u);
  EXPECT_EQ(mag["capacity"].get<uint64_t>(), 96u);
  // The bridge-side loss, to the packet.
  EXPECT_EQ(mag["missing_packets"].get<uint64_t>(), sent.missing);
  EXPECT_FALSE(mag["worst"].empty());
  // One DDS reader feeds every stage that reads raw/mag.
  EXPECT_EQ(mag["readers"].get<uint64_t>(), 3u);
  EXPECT_EQ(mag["delivered"].get<uint64_t>(), 3 * sent.total);
  // Every device made it through the heading stage (Fast DDS's default limits stopped at 10).
  ASSERT_TRUE(in.count(ns + "/heading"));
  EXPECT_EQ(in.at(ns + "/heading")["admitted"].get<uint64_t>(), 80u);
  EXPECT_EQ(in.at(ns + "/heading")["dds_lost"].get<uint64_t>(), 0u);

  const std::string log = stop_host();
  EXPECT_NE(log.find("data was lost during this run"), std::string::npos) << log;
  EXPECT_NE(log.find("missing packets"), std::string::npos) << log;
  EXPECT_EQ(log.find("over capacity"), std::string::npos) << log;
}

TEST_F(GatewayScale, PastCapacityTheHostNamesTheDevicesItRefused) {
  const std::string ns = "scalecap";
  start_host(gateway_config(dir_, ns, 20, 10));
  auto sim = run_cli({"sim", "--scenario", "small-angles", "--users", "16", "--duration", "20",
                      "--rate", "4", "--live", "--wait-for", "1", "--domain", kDomain,
                      "--namespace", ns, "-q"}, 120);
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  auto in = ingress(ns);
  ASSERT_TRUE(in.count(ns + "/raw/mag"));
  const auto& mag = in.at(ns + "/raw/mag");
  EXPECT_EQ(mag["admitted"].get<uint64_t>(), 20u);
  EXPECT_GT(mag["over_capacity"].get<uint64_t>(), 0u);
  // 32 devices against 20 places: at least 12 are named (the list keeps 16).
  std::set<std::string> refused;
  for (const auto& id : mag["refused"]) refused.insert(id.get<std::string>());
  EXPECT_GE(refused.size(), 12u);
  for (const auto& id : refused) EXPECT_EQ(id.rfind("u", 0), 0u) << id;
  ASSERT_TRUE(in.count(ns + "/phone/state"));
  EXPECT_EQ(in.at(ns + "/phone/state")["admitted"].get<uint64_t>(), 10u);
  EXPECT_GT(in.at(ns + "/phone/state")["over_capacity"].get<uint64_t>(), 0u);

  const auto table = run_cli({"status", "--domain", kDomain, "--namespace", ns, "--wait", "3"});
  EXPECT_NE(table.out.find("INPUT TOPIC"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("over capacity (20; refused u"), std::string::npos) << table.out;

  const std::string log = stop_host();
  EXPECT_NE(log.find("at capacity (20 devices): refused 'u"), std::string::npos) << log;
  EXPECT_NE(log.find("data was lost during this run"), std::string::npos) << log;
  EXPECT_NE(log.find(ns + "/raw/mag: "), std::string::npos) << log;
}

}  // namespace
}  // namespace earmag
