// The same recording through the same stages two ways, with the same result:
// (a) lockstep, every plugin in this process; (b) timed over loopback DDS into
// three `earmag run` hosts, one per part of the chain (detection and checks |
// fitting and drift | heading and fusion), recorded by `earmag record`. The
// accepted references must be the same, the committed calibrations within
// 0.1 µT, and the heading error figures within 0.2° (issue 5). What differs
// between the two is only the transport, the threads and the clock: real DDS
// between processes, the wall clock instead of the recorded one.
#include "config/host_config.h"
#include "support/recorded_messages.h"
#include "earmag/messages.hpp"
#include "eval/recording_metrics.h"
#include "mcap/mcap_reader.h"
#include "recording/recording_writer.h"
#include "replay/lockstep_replay.h"
#include "sim/simulator.h"
#include "support/sim_recording.h"
#include "support/test_env.h"
#include "support/cli_runner.h"
#include "util/subprocess.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <csignal>
#include <map>
#include <set>
#include <thread>

namespace earmag {
namespace {

constexpr double kDurationS = 90;

std::string host_config(const test::TempDir& dir, const std::string& name, const std::string& plugins) {
  return dir.write(name + ".yaml", "host:\n  id: " + name + "\n  domain_id: " + std::to_string(test::kDomain) +
                                       "\n  profile_file: " + test::loopback_profile() +
                                       "\n  namespace: earmag"
                                       // Calibrations only from the fit host's offset_fit: the
                                       // other hosts must learn its tag from discovery in time.
                                       "\n  authority: { calibration: offset_fit }"
                                       "\nsite: { latitude_deg: 52.2, longitude_deg: 0.12 }\nplugins:\n" +
                                       plugins);
}

struct Outcome {
  std::set<std::pair<std::string, uint64_t>> accepted;  // (device, candidate)
  std::map<std::string, std::vector<Eigen::Vector3d>> committed;  // device -> offsets, in order
};

Outcome outcome_of(const std::string& path) {
  Outcome o;
  auto r = mcap::Reader::open(path);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  if (!r) return o;
  for (const auto& m : earmag::testing::recorded_messages_by_log_time(*r).views) {
    const std::string& topic = r->channels().at(m.channel_id).topic;
    if (topic == "calibration/reference") {
      msg::CalibrationReference ref;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, ref));
      if (ref.accepted()) o.accepted.insert({ref.device_id().to_string(), ref.candidate_id()});
    } else if (topic == "calibration") {
      msg::Calibration c;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, c));
      if (c.state() == msg::CALIBRATION_COMMITTED)
        o.committed[c.device_id().to_string()].emplace_back(c.offset_x_ut(), c.offset_y_ut(), c.offset_z_ut());
    }
  }
  return o;
}

size_t count_of(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

TEST(DistributedReplay, LockstepAndThreeHostsOverDdsAgree) {
  test::TempDir dir;
  // A recording whose times start now: the live hosts judge ages on the wall clock.
  const std::string input = dir.path() + "/in.mcap";
  {
    sim::SimOptions so;
    so.seed = 5;
    so.duration_s = kDurationS;
    so.start_time_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch()).count();
    const Status st = test::write_simulation(input, "large-angles", so);
    ASSERT_TRUE(st) << st.message();
  }

  const std::map<std::string, std::pair<std::string, size_t>> parts = {
      {"detect", {"  - plugin: unlock_events\n  - plugin: reference_checks\n", 2}},
      {"fit", {"  - plugin: offset_fit\n  - plugin: drift_monitor\n", 2}},
      {"head", {"  - plugin: heading\n  - plugin: lr_fusion\n", 2}}};

  // (a) Lockstep: the same plugins, in one process, in config order.
  const std::string all = host_config(dir, "all", parts.at("detect").first + parts.at("fit").first +
                                                      parts.at("head").first);
  auto cfg = config::load_host_config(all);
  ASSERT_TRUE(cfg) << cfg.error().message;
  replay::LockstepOptions lo;
  lo.input = input;
  lo.output = dir.path() + "/lockstep.mcap";
  auto lr = replay::run_lockstep(*cfg, lo, nullptr);
  ASSERT_TRUE(lr) << lr.error().message;

  // (b) Three hosts, a recorder, a timed replay at 4x.
  const std::string domain = std::to_string(test::kDomain);
  std::vector<Subprocess> hosts;
  std::map<std::string, std::string> logs;
  for (const auto& [name, p] : parts) {
    logs[name] = dir.path() + "/" + name + ".log";
    auto h = Subprocess::start({{test::earmag_binary(), "run", "--config", host_config(dir, name, p.first)}, "",
                                logs[name]});
    ASSERT_TRUE(h) << h.error().message;
    hosts.push_back(std::move(*h));
  }
  ASSERT_TRUE(test::wait_until(
      [&] {
        for (const auto& [name, p] : parts)
          if (count_of(test::read_file(logs[name]), "active: reads") < p.second) return false;
        return true;
      },
      30))
      << "the hosts did not come up";
  const std::string recorded = dir.path() + "/dds.mcap";
  auto rec = Subprocess::start({{test::earmag_binary(), "record", "--out", recorded, "-q", "--domain", domain},
                                "", dir.path() + "/record.log"});
  ASSERT_TRUE(rec) << rec.error().message;
  // Every participant discovers every other (1 s announcements on the loopback profile).
  std::this_thread::sleep_for(std::chrono::seconds(3));
  // Every host that reads a topic matched before the first sample: the raw
  // topics have three hosts and the recorder, the phone's one host and the
  // recorder (best effort: a late match loses the first samples, and the
  // heading filter that missed them would start from another state).
  auto play = test::run_cli({"replay", input, "--rate", "4", "--wait-for", "1", "--wait-for-topic", "raw/mag=4",
                             "--wait-for-topic", "raw/imu=4", "--wait-for-topic", "phone/state=2",
                             "--wait-for-topic", "phone/event=2", "-q", "--domain", domain},
                            120);
  ASSERT_EQ(play.exit_code, 0) << play.err;
  std::this_thread::sleep_for(std::chrono::seconds(2));  // the last outputs in flight
  rec->signal(SIGINT);
  ASSERT_EQ(rec->wait(30), 0) << test::read_file(dir.path() + "/record.log");
  for (auto& h : hosts) EXPECT_EQ(h.terminate(15), 0);

  const Outcome a = outcome_of(lo.output), b = outcome_of(recorded);
  std::printf("accepted references: lockstep %zu, dds %zu\n", a.accepted.size(), b.accepted.size());
  ASSERT_GE(a.accepted.size(), 4u);
  EXPECT_EQ(a.accepted, b.accepted);
  // host.authority refused nothing: offset_fit's tag reached the other hosts before its samples.
  for (const auto& [name, log] : logs)
    EXPECT_EQ(test::read_file(log).find("refused a sample on"), std::string::npos) << name << ":\n" << test::read_file(log);
  ASSERT_EQ(a.committed.size(), 2u);  // both buds
  for (const auto& [dev, offsets] : a.committed) {
    ASSERT_TRUE(b.committed.count(dev)) << dev;
    ASSERT_EQ(offsets.size(), b.committed.at(dev).size()) << dev;
    for (size_t i = 0; i < offsets.size(); ++i)
      EXPECT_LT((offsets[i] - b.committed.at(dev)[i]).cwiseAbs().maxCoeff(), 0.1) << dev << " commit " << i;
  }

  auto ma = eval::evaluate_file(lo.output, eval::EvalOptions{});
  auto mb = eval::evaluate_file(recorded, eval::EvalOptions{});
  ASSERT_TRUE(ma && mb);
  using Group = std::map<std::string, eval::EntityMetrics>;
  for (const auto& [ga, gb] : {std::pair<const Group*, const Group*>{&ma->devices, &mb->devices},
                               std::pair<const Group*, const Group*>{&ma->fused, &mb->fused}}) {
    for (const auto& [id, ea] : *ga) {
      ASSERT_TRUE(gb->count(id)) << id;
      const auto& eb = gb->at(id);
      ASSERT_TRUE(ea.errors.rmse_deg && eb.errors.rmse_deg) << id;
      std::printf("%-8s rmse lockstep %.3f dds %.3f, mean %.3f / %.3f, p95 %.3f / %.3f deg\n", id.c_str(),
                  *ea.errors.rmse_deg, *eb.errors.rmse_deg, *ea.errors.mean_abs_deg, *eb.errors.mean_abs_deg,
                  *ea.errors.p95_deg, *eb.errors.p95_deg);
      EXPECT_NEAR(*ea.errors.rmse_deg, *eb.errors.rmse_deg, 0.2) << id;
      EXPECT_NEAR(*ea.errors.mean_abs_deg, *eb.errors.mean_abs_deg, 0.2) << id;
      EXPECT_NEAR(*ea.errors.p95_deg, *eb.errors.p95_deg, 0.2) << id;
    }
  }
}

}  // namespace
}  // namespace earmag
