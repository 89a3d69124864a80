// A gateway split over hosts on DDS itself (docs/deployment.md): three
// `earmag run` processes and a Fast DDS discovery server
// (fast-discovery-server, Debian package fastdds-tools), every participant a
// client of it, `earmag sim --live` playing 60 users into the domain
// (wild-outdoor: walking, music from 30 s in, the radio link's packet loss).
//
// - Host A serves shard 0 of 2, host B shard 1 of 2, host C is B's hot
//   standby: the same shard at a lower ownership strength, its pipeline on
//   topics of its own, only its headings on the shared ones.
// - Every user is served by exactly one shard: each host's readers take
//   exactly its shard's devices (FNV-1a of the user id, dds/user_shard.h),
//   every batch the simulator published for them, nothing lost in DDS.
// - kill -9 of B: the fused headings of B's users continue, from C, within
//   2 s, and C holds every reference B had accepted (it checked them itself).
#include "dds/dds_context.h"
#include "dds/typed_endpoints.h"
#include "dds/user_shard.h"
#include "earmag/messages.hpp"
#include "support/cli_runner.h"
#include "support/gateway_observations.h"
#include "support/test_env.h"
#include "util/subprocess.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

namespace earmag {
namespace {

using Clock = std::chrono::steady_clock;
const std::string kDomain = std::to_string(test::kDomain);
constexpr int kUsers = 60;
const std::string kNs = "so";

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A host of the pipeline of deploy/gateway.yaml. A standby's pipeline runs
// under a namespace of its own; the inputs and the headings it shares are
// remapped to the domain's (docs/deployment.md, "Hot standby").
std::string host_config(const test::TempDir& dir, const std::string& id, const std::string& profile,
                        uint32_t shard, uint32_t strength, bool standby) {
  std::string text = "host:\n  id: " + id + "\n  domain_id: " + kDomain + "\n  profile_file: " + profile +
                     "\n  namespace: " + (standby ? kNs + "/standby" : kNs) +
                     "\n  capacity: { devices: 160, users: 80 }\n  shard: { index: " + std::to_string(shard) +
                     ", count: 2 }\n  ownership_strength: " + std::to_string(strength) + "\n  lease_s: 1\n" +
                     "  authority: { calibration: offset_fit, calibration/interference: interference_fit }\n";
  if (standby) {
    text += "  remap:\n";
    for (const char* t : {"raw/mag", "raw/imu", "phone/state", "phone/event", "heading", "heading/fused"})
      text += std::string("    ") + t + ": /" + kNs + "/" + t + "\n";
  }
  text += "site: { latitude_deg: 52.2, longitude_deg: 0.12 }\nplugins:\n";
  for (const char* p : {"unlock_events", "reference_checks", "offset_fit", "interference_fit", "drift_monitor",
                        "heading", "lr_fusion"})
    text += std::string("  - plugin: ") + p + "\n";
  return dir.write(id + ".yaml", text);
}

// Accepted references as (device, phone sample time), with when they arrived.
using RefKey = std::tuple<std::string, int64_t>;

class ScaleOut : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto server_bin = find_on_path("fast-discovery-server");
    ASSERT_TRUE(server_bin) << server_bin.error().message << " (Debian package fastdds-tools, scripts/deps.txt)";
    // Below the RTPS ports of every domain, one per test domain (as discovery_server_test.sh).
    const std::string port = std::to_string(7399 - static_cast<int>(test::kDomain));
    std::string profile = test::read_file(test::source_dir() + "/deploy/profiles/discovery_client.xml");
    const size_t at = profile.find("<port>11811</port>");
    ASSERT_NE(at, std::string::npos) << "the client profile names no server port";
    profile.replace(at, 18, "<port>" + port + "</port>");
    profile_ = dir_.write("client.xml", profile);
    auto server = Subprocess::start({{*server_bin, "-i", "0", "-l", "127.0.0.1", "-p", port},
                                     dir_.path() + "/server.out", dir_.path() + "/server.err"});
    ASSERT_TRUE(server) << server.error().message;
    server_.emplace(std::move(*server));

    dds::ParticipantOptions o;
    o.domain_id = test::kDomain;
    o.profile_file = profile_;
    o.capacity.devices = 160;
    o.capacity.users = 80;
    auto ctx = dds::DdsContext::create(o);
    ASSERT_TRUE(ctx) << ctx.error().message;
    ctx_ = std::move(*ctx);
    auto fused = dds::make_fused_reader(*ctx_, kNs + "/heading/fused", [this](const msg::FusedHeading& f, int64_t) {
      std::lock_guard<std::mutex> lock(m_);
      auto& u = fused_[f.user_id().to_string()];
      u.arrivals.push_back(since(t0_));
      u.valid_at.push_back(f.valid());
      u.sample_times.push_back(f.sample_time_ns());
    });
    ASSERT_TRUE(fused) << fused.error().message;
    fused_reader_ = std::move(*fused);
    for (const auto& [topic, into] : {std::pair{kNs + "/calibration/reference", &primary_refs_},
                                      std::pair{kNs + "/standby/calibration/reference", &standby_refs_}}) {
      auto* set = into;
      auto r = dds::make_typed_reader<msg::CalibrationReference>(*ctx_, topic, [this, set](const msg::CalibrationReference& ref, int64_t) {
        if (!ref.accepted()) return;
        std::lock_guard<std::mutex> lock(m_);
        set->emplace(RefKey{ref.device_id().to_string(), ref.sample_time_ns()}, since(t0_));
      });
      ASSERT_TRUE(r) << r.error().message;
      ref_readers_.push_back(std::move(*r));
    }
  }
  void TearDown() override {
    fused_reader_.reset();
    ref_readers_.clear();
    ctx_.reset();
  }

  Subprocess start_host(const std::string& id, uint32_t shard, uint32_t strength, bool standby) {
    auto h = Subprocess::start({{test::earmag_binary(), "run", "--config",
                                 host_config(dir_, id, profile_, shard, strength, standby)},
                                dir_.path() + "/" + id + ".out", dir_.path() + "/" + id + ".err"});
    EXPECT_TRUE(h) << h.error().message;
    return std::move(*h);
  }
  bool running(const std::string& id) {
    return test::read_file(dir_.path() + "/" + id + ".err").find("running 7 plugin(s)") != std::string::npos;
  }

  struct Fused {
    std::vector<double> arrivals;  // s since t0_
    std::vector<bool> valid_at;
    std::vector<int64_t> sample_times;
  };
  test::TempDir dir_;
  std::string profile_;
  std::optional<Subprocess> server_;
  std::unique_ptr<dds::DdsContext> ctx_;
  std::unique_ptr<dds::DdsReader> fused_reader_;
  std::vector<std::unique_ptr<dds::DdsReader>> ref_readers_;
  Clock::time_point t0_ = Clock::now();
  std::mutex m_;
  std::map<std::string, Fused> fused_;
  std::map<RefKey, double> primary_refs_, standby_refs_;
};

TEST_F(ScaleOut, ThreeHostsServeEachUserOnceAndTheStandbyTakesOverWithinTwoSeconds) {
  std::set<std::string> shard_users[2];
  for (int u = 0; u < kUsers; ++u) shard_users[dds::shard_of("u" + std::to_string(u), 2)].insert("u" + std::to_string(u));
  ASSERT_FALSE(shard_users[0].empty());
  ASSERT_FALSE(shard_users[1].empty());

  Subprocess a = start_host("a", 0, 100, false);
  std::optional<Subprocess> b(start_host("b", 1, 100, false));
  Subprocess c = start_host("c", 1, 50, true);
  ASSERT_TRUE(test::wait_until([&] { return running("a") && running("b") && running("c"); }, 60))
      << test::read_file(dir_.path() + "/a.err") << test::read_file(dir_.path() + "/b.err")
      << test::read_file(dir_.path() + "/c.err");

  // 60 users, 70 simulated seconds at 2x: 35 s; B dies 20 s in.
  const std::string rec = dir_.path() + "/sim.mcap";
  auto sim = Subprocess::start({{test::earmag_binary(), "sim", "--scenario", "wild-outdoor", "--users",
                                 std::to_string(kUsers), "--duration", "70", "--rate", "2", "--live", "--out", rec,
                                 "--wait-for", "3", "--domain", kDomain, "--namespace", kNs, "--profile", profile_,
                                 "-q"},
                                dir_.path() + "/sim.out", dir_.path() + "/sim.err"});
  ASSERT_TRUE(sim) << sim.error().message;
  std::this_thread::sleep_for(std::chrono::seconds(14));
  // What B reads, while it lives.
  const auto b_in = test::ingress_by_topic(kDomain, kNs, "b", profile_);
  ASSERT_TRUE(b_in.count(kNs + "/raw/mag")) << "no ingress diagnostics from host b";
  EXPECT_EQ(b_in.at(kNs + "/raw/mag")["admitted"].get<uint64_t>(), 2 * shard_users[1].size());
  std::this_thread::sleep_for(std::chrono::seconds(2));
  b->signal(SIGKILL);
  const double killed_at = since(t0_);
  EXPECT_EQ(b->wait(10), 128 + SIGKILL);
  b.reset();
  ASSERT_EQ(sim->wait(120), 0) << test::read_file(dir_.path() + "/sim.err");

  // Every device of a shard reached its hosts, and only those.
  const test::PublishedMag sent = test::published_mag(rec);
  ASSERT_EQ(sent.batches.size(), 2u * kUsers);
  uint64_t sent_to[2] = {0, 0};
  for (const auto& [device, n] : sent.batches) sent_to[dds::shard_of(device, 2)] += n;
  for (const auto& [ns, host, shard] : {std::tuple{kNs, std::string("a"), 0}, std::tuple{kNs + "/standby", std::string("c"), 1}}) {
    auto in = test::ingress_by_topic(kDomain, ns, host, profile_);
    for (int i = 0; i < 5 && in.count(ns + "/raw/mag") == 0; ++i) in = test::ingress_by_topic(kDomain, ns, host, profile_);
    // The inputs of the standby are the domain's topics.
    const std::string mag = kNs + "/raw/mag";
    ASSERT_TRUE(in.count(mag)) << "no ingress diagnostics of " << mag << " from host " << host;
    EXPECT_EQ(in.at(mag)["admitted"].get<uint64_t>(), 2 * shard_users[shard].size()) << host;
    EXPECT_EQ(in.at(mag)["received"].get<uint64_t>(), sent_to[shard]) << host;
    for (const auto& [topic, e] : in) {
      EXPECT_EQ(e["dds_lost"].get<uint64_t>(), 0u) << host << " " << topic;
      EXPECT_EQ(e["dds_rejected_instances"].get<uint64_t>() + e["dds_rejected_samples"].get<uint64_t>() +
                    e["dds_rejected_per_instance"].get<uint64_t>(), 0u) << host << " " << topic;
      EXPECT_EQ(e["over_capacity"].get<uint64_t>(), 0u) << host << " " << topic;
    }
  }

  std::lock_guard<std::mutex> lock(m_);
  double worst_of_shard[2] = {0, 0};
  size_t after[2] = {0, 0}, valid_after_n[2] = {0, 0};
  // Every user had valid fused headings, from one host at a time: with both
  // B and C heard (no exclusive ownership) every sample would come twice. B's
  // users went on after B died, from C, with no gap longer than 2 s, and as
  // valid as they were: C had its own calibrations. "As valid" is judged
  // against A's users over the same seconds, not sample by sample: the music
  // of wild-outdoor starts for every user about when B dies, and the few
  // seconds before its interference model holds every host's headings INVALID
  // alike (a user valid before and invalid just after says nothing about C).
  for (int s = 0; s < 2; ++s)
    for (const auto& user : shard_users[s]) {
      ASSERT_TRUE(fused_.count(user)) << user << " had no fused heading";
      const auto& f = fused_.at(user);
      EXPECT_GT(std::count(f.valid_at.begin(), f.valid_at.end(), true), 0) << user;
      std::set<int64_t> seen;
      size_t twice = 0;
      std::optional<bool> valid_before;
      bool valid_after = false;
      double worst = 0;
      for (size_t i = 0; i < f.arrivals.size(); ++i) {
        // At a user's start the first writer heard owns the instance until a
        // stronger one writes: C's first few samples may come before B's.
        if (f.arrivals[i] > f.arrivals.front() + 2 && f.arrivals[i] < killed_at - 0.5 &&
            !seen.insert(f.sample_times[i]).second)
          ++twice;
        if (f.arrivals[i] < killed_at) valid_before = f.valid_at[i];
        if (f.arrivals[i] > killed_at + 2) {
          ++after[s];
          valid_after_n[s] += f.valid_at[i];
          valid_after = valid_after || f.valid_at[i];
        }
        if (i > 0 && f.arrivals[i] > killed_at - 1) worst = std::max(worst, f.arrivals[i] - f.arrivals[i - 1]);
      }
      EXPECT_EQ(twice, 0u) << user << ": fused headings of one sample time from two hosts";
      if (valid_before && *valid_before) {
        EXPECT_TRUE(valid_after) << user << " was valid before host b died, never after";
      }
      EXPECT_GT(f.arrivals.back(), killed_at + 10) << user << ": no fused heading after host b died";
      worst_of_shard[s] = std::max(worst_of_shard[s], worst);
      EXPECT_LE(worst, 2.0) << user << " (shard " << s << "): " << worst << " s without a fused heading after host b died";
    }
  std::printf("scale_out_test: longest silence of a fused heading after host b died: %.2f s (its users), %.2f s (host a's)\n",
              worst_of_shard[1], worst_of_shard[0]);
  ASSERT_GT(after[0], 0u);
  ASSERT_GT(after[1], 0u);
  const double share_a = double(valid_after_n[0]) / after[0], share_b = double(valid_after_n[1]) / after[1];
  std::printf("scale_out_test: valid fused headings from 2 s after host b died: %.1f %% (its users, from c), %.1f %% (host a's)\n",
              100 * share_b, 100 * share_a);
  // Without calibrations of its own C would publish NO_CALIBRATION until new
  // references came: a share near zero, far outside this margin.
  EXPECT_GT(share_b, share_a - 0.15) << "host c's users were less valid than host a's after b died";
  // No reference lost: every reference B accepted, C had accepted itself.
  size_t b_refs = 0;
  for (const auto& [key, when] : primary_refs_) {
    if (dds::shard_of(std::get<0>(key), 2) != 1 || when > killed_at) continue;
    ++b_refs;
    EXPECT_TRUE(standby_refs_.count(key)) << std::get<0>(key) << " at " << std::get<1>(key)
                                           << ": accepted by host b, not by its standby";
  }
  EXPECT_GT(b_refs, shard_users[1].size()) << "too few references to tell";
  EXPECT_EQ(c.terminate(15), 0) << test::read_file(dir_.path() + "/c.err");
  EXPECT_EQ(a.terminate(15), 0) << test::read_file(dir_.path() + "/a.err");
}

}  // namespace
}  // namespace earmag
