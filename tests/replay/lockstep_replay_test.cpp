// Lockstep replay end to end: a simulated recording through the gateway's
// plugins (deploy/gateway.yaml) in process — byte-identical outputs on every
// run, every input kept, the calibration chain doing its work, recorded
// outputs not replayed twice, and clear errors for bad recordings and types.
#include "config/host_config.h"
#include "dds/user_shard.h"
#include "support/recorded_headings.h"
#include "support/recorded_messages.h"
#include "earmag/messages.hpp"
#include "mcap/mcap_reader.h"
#include "recording/recording_writer.h"
#include "replay/lockstep_replay.h"
#include "sim/simulator.h"
#include "support/sim_recording.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

namespace earmag {
namespace {

std::string simulate(const std::string& path, const std::string& scenario, double duration_s) {
  sim::SimOptions so;
  so.seed = 3;
  so.duration_s = duration_s;
  const Status st = test::write_simulation(path, scenario, so);
  EXPECT_TRUE(st) << st.message();
  return path;
}

config::HostConfig gateway() {
  auto cfg = config::load_host_config(test::source_dir() + "/deploy/gateway.yaml");
  EXPECT_TRUE(cfg) << (cfg ? "" : cfg.error().message);
  return *cfg;
}

std::map<std::string, uint64_t> per_topic(const std::string& path) {
  auto r = mcap::Reader::open(path);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  std::map<std::string, uint64_t> out;
  if (!r) return out;
  for (const auto& m : earmag::testing::recorded_messages(*r).views) ++out[r->channels().at(m.channel_id).topic];
  return out;
}

replay::LockstepOptions options(const std::string& in, const std::string& out) {
  replay::LockstepOptions o;
  o.input = in;
  o.output = out;
  return o;
}

class LockstepReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    input_ = simulate(dir_->path() + "/in.mcap", "large-angles", 150);
  }
  static void TearDownTestSuite() { delete dir_; }
  static test::TempDir* dir_;
  static std::string input_;
};
test::TempDir* LockstepReplay::dir_ = nullptr;
std::string LockstepReplay::input_;

TEST_F(LockstepReplay, TwoRunsGiveByteIdenticalOutputsWithEveryInputAndTheChainsOutputs) {
  const std::string a = dir_->path() + "/a.mcap", b = dir_->path() + "/b.mcap";
  auto ra = replay::run_lockstep(gateway(), options(input_, a), nullptr);
  ASSERT_TRUE(ra) << ra.error().message;
  auto rb = replay::run_lockstep(gateway(), options(input_, b), nullptr);
  ASSERT_TRUE(rb) << rb.error().message;
  const std::string bytes_a = test::read_file(a);
  ASSERT_GT(bytes_a.size(), 100000u);
  EXPECT_TRUE(bytes_a == test::read_file(b)) << "lockstep outputs differ between two runs";

  const auto in = per_topic(input_);
  const auto out = per_topic(a);
  for (const auto& [topic, n] : in) EXPECT_EQ(out.count(topic) ? out.at(topic) : 0, n) << topic;
  // One heading batch per magnetometer batch, with one heading per sample (4
  // per packet in the simulator); fused headings, both buds calibrated,
  // diagnostics every second of sample time.
  EXPECT_EQ(out.at("heading"), in.at("raw/mag"));
  {
    auto r = mcap::Reader::open(a);
    ASSERT_TRUE(r);
    uint64_t headings = 0, fused = 0;
    for (const auto& m : earmag::testing::recorded_messages(*r).views) {
      const std::string& topic = r->channels().at(m.channel_id).topic;
      if (topic == "heading") headings += earmag::testing::recorded_headings(m).size();
      if (topic == "heading/fused") fused += earmag::testing::recorded_fused(m).size();
    }
    EXPECT_EQ(headings, 4 * in.at("raw/mag"));
    EXPECT_GT(fused, in.at("raw/mag"));
  }
  // One fused batch per 50 ms per user (the first bud's heading batch gives
  // the period's fused headings), 80 fused headings a second per user.
  EXPECT_GT(out.at("heading/fused"), in.at("raw/mag") / 2 - 20);
  EXPECT_GE(out.at("calibration/reference"), 4u);
  EXPECT_GE(out.at("calibration"), 2u);
  // Seven plugins in deploy/gateway.yaml, one diagnostics message each per second.
  EXPECT_NEAR(static_cast<double>(out.at("diagnostics")), 7.0 * 151, 14.0);
  // One orientation per device per 0.1 s (the heading stage's orientation_period_s), IMU packets every 50 ms.
  EXPECT_NEAR(static_cast<double>(out.at("orientation")), in.at("raw/imu") / 2.0, 4.0);
  EXPECT_EQ(ra->outputs, ra->outputs_per_topic.at("heading") + ra->outputs_per_topic.at("heading/fused") +
                             ra->outputs_per_topic.at("orientation") +
                             ra->outputs_per_topic.at("calibration") +
                             ra->outputs_per_topic.at("calibration/reference") +
                             ra->outputs_per_topic.at("calibration/health") +
                             ra->outputs_per_topic.at("alignment/candidate") + ra->outputs_per_topic.at("diagnostics") +
                             (ra->outputs_per_topic.count("calibration/interference")
                                  ? ra->outputs_per_topic.at("calibration/interference")
                                  : 0));
  for (const auto& [name, snap] : ra->instances) {
    EXPECT_EQ(snap.errors, 0u) << name << ": " << snap.last_error;
    EXPECT_EQ(snap.dropped, 0u) << name;
  }

  // Both buds reach a committed calibration.
  auto r = mcap::Reader::open(a);
  ASSERT_TRUE(r);
  std::set<std::string> committed;
  for (const auto& m : earmag::testing::recorded_messages(*r).views) {
    if (r->channels().at(m.channel_id).topic != "calibration") continue;
    msg::Calibration c;
    ASSERT_TRUE(sdk::cdr_decode(m.data, m.size, c));
    if (c.state() == msg::CALIBRATION_COMMITTED) committed.insert(c.device_id().to_string());
  }
  EXPECT_EQ(committed, (std::set<std::string>{"u0/left", "u0/right"}));
}

TEST_F(LockstepReplay, OutputsOnlyLeavesTheInputsOutAndRecordedOutputsAreNotReplayedAgain) {
  const std::string full = dir_->path() + "/full.mcap", only = dir_->path() + "/only.mcap",
                    again = dir_->path() + "/again.mcap";
  ASSERT_TRUE(replay::run_lockstep(gateway(), options(input_, full), nullptr));
  auto o = options(input_, only);
  o.outputs_only = true;
  ASSERT_TRUE(replay::run_lockstep(gateway(), o, nullptr));
  const auto t_only = per_topic(only);
  EXPECT_EQ(t_only.count("raw/mag"), 0u);
  EXPECT_EQ(t_only.count("truth"), 0u);
  EXPECT_GT(t_only.at("heading"), 0u);

  // A recording that already holds outputs: they are skipped, made anew, and
  // come out the same as the first time.
  auto r = replay::run_lockstep(gateway(), options(full, again), nullptr);
  ASSERT_TRUE(r) << r.error().message;
  std::set<std::string> skipped(r->skipped_topics.begin(), r->skipped_topics.end());
  EXPECT_TRUE(skipped.count("heading (produced by the replayed plugins)")) << r->skipped_topics.size();
  EXPECT_TRUE(skipped.count("calibration (produced by the replayed plugins)"));
  EXPECT_EQ(per_topic(again), per_topic(full));
}

// A host that serves one shard (host.shard, docs/deployment.md) replays as it
// runs: its stages see only its shard's users, the others produce nothing.
TEST_F(LockstepReplay, AShardedHostReplaysOnlyItsShardsUsers) {
  sim::SimOptions so;
  so.seed = 5;
  so.duration_s = 40;
  so.users = 6;
  const std::string in = dir_->path() + "/six.mcap";
  ASSERT_TRUE(test::write_simulation(in, "large-angles", so));
  std::set<std::string> served[2];
  for (uint32_t index = 0; index < 2; ++index) {
    config::HostConfig cfg = gateway();
    cfg.shard = dds::Shard{index, 2};
    const std::string out = dir_->path() + "/shard" + std::to_string(index) + ".mcap";
    ASSERT_TRUE(replay::run_lockstep(cfg, options(in, out), nullptr));
    auto r = mcap::Reader::open(out);
    ASSERT_TRUE(r);
    for (const auto& m : earmag::testing::recorded_messages(*r).views) {
      if (r->channels().at(m.channel_id).topic != "heading") continue;
      for (const msg::Heading& h : earmag::testing::recorded_headings(m))
        served[index].insert(std::string(dds::user_of(h.device_id().to_string())));
    }
  }
  std::set<std::string> all;
  for (uint32_t index = 0; index < 2; ++index)
    for (const auto& user : served[index]) {
      EXPECT_EQ(dds::shard_of(user, 2), index) << user << " had headings from shard " << index;
      all.insert(user);
    }
  EXPECT_EQ(all.size(), 6u) << "every user is served by one shard or the other";
  EXPECT_FALSE(served[0].empty());
  EXPECT_FALSE(served[1].empty());
}

// Swapping a stage is a config change only: the same recording through
// deploy/variants/ configs that differ from deploy/gateway.yaml in one line.
struct SwapOutcome {
  std::set<std::string> fitters;      // Calibration.fitter of every calibration
  std::set<std::string> committed;    // devices with a COMMITTED calibration
  uint64_t candidates = 0, accepted = 0;
};
SwapOutcome swap_outcome(const std::string& path) {
  SwapOutcome s;
  auto r = mcap::Reader::open(path);
  EXPECT_TRUE(r);
  if (!r) return s;
  for (const auto& m : earmag::testing::recorded_messages(*r).views) {
    const std::string& topic = r->channels().at(m.channel_id).topic;
    if (topic == "calibration") {
      msg::Calibration c;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, c));
      s.fitters.insert(c.fitter().to_string());
      if (c.state() == msg::CALIBRATION_COMMITTED) s.committed.insert(c.device_id().to_string());
    } else if (topic == "alignment/candidate") {
      ++s.candidates;
    } else if (topic == "calibration/reference") {
      msg::CalibrationReference ref;
      EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, ref));
      s.accepted += ref.accepted() ? 1 : 0;
    }
  }
  return s;
}

config::HostConfig variant(const std::string& name) {
  auto cfg = config::load_host_config(test::source_dir() + "/deploy/variants/" + name + ".yaml");
  EXPECT_TRUE(cfg) << (cfg ? "" : cfg.error().message);
  return *cfg;
}

TEST_F(LockstepReplay, PaperFitReplacesOffsetFitByConfigAlone) {
  const std::string out = dir_->path() + "/paper.mcap";
  auto r = replay::run_lockstep(variant("gateway-paper_fit"), options(input_, out), nullptr);
  ASSERT_TRUE(r) << r.error().message;
  const SwapOutcome s = swap_outcome(out);
  EXPECT_EQ(s.fitters, (std::set<std::string>{"paper_fit"}));
  EXPECT_EQ(s.committed, (std::set<std::string>{"u0/left", "u0/right"}));
  EXPECT_GT(r->outputs_per_topic.at("heading/fused"), 0u);
}

TEST_F(LockstepReplay, GlanceEventsReplacesUnlockEventsByConfigAlone) {
  const std::string out = dir_->path() + "/glance.mcap";
  auto r = replay::run_lockstep(variant("gateway-glance_events"), options(input_, out), nullptr);
  ASSERT_TRUE(r) << r.error().message;
  const SwapOutcome s = swap_outcome(out);
  // The glances are found from the phone's motion and screen alone, and the
  // rest of the chain calibrates from them as it does from unlocks.
  EXPECT_GE(s.candidates, 3u);
  EXPECT_GE(s.accepted, 4u);
  EXPECT_EQ(s.fitters, (std::set<std::string>{"offset_fit"}));
  EXPECT_EQ(s.committed, (std::set<std::string>{"u0/left", "u0/right"}));
  for (const auto& [name, snap] : r->instances) EXPECT_NE(name, "unlock_events");
}

TEST_F(LockstepReplay, ADamagedRecordingIsAnErrorWithItsOffsetOrItsPrefixWithRecover) {
  const std::string bytes = test::read_file(input_);
  const std::string cut = dir_->path() + "/cut.mcap";
  std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 2 / 3));
  auto r = replay::run_lockstep(gateway(), options(cut, dir_->path() + "/cut-out.mcap"), nullptr);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("cut.mcap"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("byte"), std::string::npos) << r.error().message;
  auto o = options(cut, dir_->path() + "/cut-out.mcap");
  o.recover = true;
  auto rec = replay::run_lockstep(gateway(), o, nullptr);
  ASSERT_TRUE(rec) << rec.error().message;
  EXPECT_FALSE(rec->damage.empty());
  EXPECT_GT(rec->input_messages, 1000u);
  EXPECT_LT(rec->recording_span_s, 0.78 * 150);
}

TEST(LockstepReplayErrors, ATopicWhoseTypeDiffersFromThePluginsIsRefused) {
  test::TempDir dir;
  const std::string in = dir.path() + "/wrong.mcap";
  {
    auto w = recording::RecordingWriter::open(in, "lockstep test");
    ASSERT_TRUE(w);
    msg::Heading h;
    h.device_id("u0/left");
    ASSERT_TRUE(w->write("raw/mag", "earmag::msg::Heading", 1'767'225'600'000'000'000ULL,
                         1'767'225'600'000'000'000ULL, sdk::cdr_encode(h)));
    ASSERT_TRUE(w->close());
  }
  host::StartFailure failure = host::StartFailure::kNone;
  auto r = replay::run_lockstep(gateway(), options(in, dir.path() + "/out.mcap"), nullptr, &failure);
  ASSERT_FALSE(r);
  EXPECT_EQ(failure, host::StartFailure::kConfig);
  EXPECT_NE(r.error().message.find("topic 'raw/mag' carries earmag::msg::Heading, but a plugin reads it as "
                                   "earmag::msg::MagBatch"),
            std::string::npos)
      << r.error().message;
}

TEST(LockstepReplayErrors, AnEmptyRecordingAndAMissingFileAreErrors) {
  test::TempDir dir;
  const std::string empty = dir.path() + "/empty.mcap";
  {
    auto w = recording::RecordingWriter::open(empty, "lockstep test");
    ASSERT_TRUE(w);
    ASSERT_TRUE(w->close());
  }
  auto r = replay::run_lockstep(gateway(), options(empty, dir.path() + "/o.mcap"), nullptr);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("holds no messages"), std::string::npos) << r.error().message;
  auto m = replay::run_lockstep(gateway(), options(dir.path() + "/none.mcap", dir.path() + "/o.mcap"), nullptr);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("none.mcap"), std::string::npos) << m.error().message;
}

}  // namespace
}  // namespace earmag
