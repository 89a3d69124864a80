// `earmag sim` and `earmag record` as a user runs them: deterministic files,
// recordings every channel of which decodes, scenario errors with file:line,
// live publication recorded over DDS, and a recording stopped by SIGINT that
// is complete.
#include "mcap/mcap_reader.h"
#include "support/recorded_messages.h"
#include "msgs/message_catalog.h"
#include "support/cli_runner.h"
#include "support/test_env.h"

#include <gtest/gtest.h>

#include <csignal>
#include <map>

namespace earmag {
namespace {

using test::run_cli;

std::map<std::string, uint64_t> decode_all(const std::string& path) {
  auto r = mcap::Reader::open(path);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  std::map<std::string, uint64_t> per_topic;
  if (!r) return per_topic;
  for (const auto& m : earmag::testing::recorded_messages(*r).views) {
    const auto& ch = r->channels().at(m.channel_id);
    const auto& schema = r->schemas().at(ch.schema_id);
    EXPECT_EQ(schema.encoding, "omgidl");
    EXPECT_EQ(ch.message_encoding, "cdr");
    const msgs::MessageType* t = msgs::find_type(schema.name);
    EXPECT_NE(t, nullptr) << schema.name;
    if (t == nullptr) continue;
    auto j = t->to_json(m.data, m.size);
    EXPECT_TRUE(j) << ch.topic << ": " << (j ? "" : j.error().message);
    ++per_topic[ch.topic];
  }
  return per_topic;
}

TEST(Sim, SameSeedSameBytesAndEveryMessageDecodes) {
  test::TempDir dir;
  const std::string a = dir.path() + "/a.mcap", b = dir.path() + "/b.mcap", c = dir.path() + "/c.mcap";
  for (const auto& [file, seed] : {std::pair{a, "4"}, std::pair{b, "4"}, std::pair{c, "5"}}) {
    auto r = run_cli({"sim", "--scenario", "wild-outdoor", "--duration", "30", "--seed", seed, "--out", file, "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  EXPECT_EQ(test::read_file(a), test::read_file(b));
  EXPECT_NE(test::read_file(a), test::read_file(c));
  const auto topics = decode_all(a);
  for (const char* t : {"raw/mag", "raw/imu", "phone/state", "phone/event", "truth"})
    EXPECT_GT(topics.count(t) ? topics.at(t) : 0, 0u) << t;
  // 30 s, two buds, 20 packets/s each, a small loss rate in the wild presets.
  EXPECT_NEAR(static_cast<double>(topics.at("raw/mag")), 1200.0, 30.0);
}

TEST(Sim, ScenarioFileErrorsNameTheLine) {
  test::TempDir dir;
  const std::string f = dir.write("s.yaml", "base: small-angles\nhead:\n  max_yaw_deg: 12\nno_such_key: 1\n");
  auto r = run_cli({"sim", "--scenario", f, "--out", dir.path() + "/x.mcap"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(f + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no_such_key"), std::string::npos) << r.err;
  EXPECT_EQ(run_cli({"sim", "--scenario", "nosuch", "--out", dir.path() + "/y.mcap"}).exit_code, 2);
  EXPECT_EQ(run_cli({"sim", "--scenario", "static"}).exit_code, 2);  // no output asked for
}

TEST(Sim, PlotIsAnSvg) {
  test::TempDir dir;
  auto r = run_cli({"sim", "--scenario", "interference", "--duration", "60", "--plot", dir.path() + "/p.svg", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string svg = test::read_file(dir.path() + "/p.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("radio active"), std::string::npos);
}

TEST(Record, LiveSimulationIsRecordedUntilSigint) {
  test::TempDir dir;
  const std::string out = dir.path() + "/live.mcap";
  const std::string domain = std::to_string(test::kDomain);
  auto rec = Subprocess::start({{test::earmag_binary(), "record", "--out", out, "--domain", domain,
                                 "--topics", "raw/mag,phone/event", "-q"},
                                dir.path() + "/rec.out", dir.path() + "/rec.err"});
  ASSERT_TRUE(rec);
  auto sim = run_cli({"sim", "--scenario", "small-angles", "--duration", "40", "--live", "--rate", "20",
                      "--wait-for", "1", "--domain", domain, "-q"});
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  rec->signal(SIGINT);
  ASSERT_EQ(rec->wait(20), 0) << test::read_file(dir.path() + "/rec.err");
  // A clean stop leaves a complete, strictly valid file under the final name.
  EXPECT_FALSE(std::filesystem::exists(out + ".part"));
  const auto topics = decode_all(out);
  ASSERT_TRUE(topics.count("raw/mag"));
  // 40 s at 20x: 2 s of wall time, 1600 batches published best effort over loopback.
  EXPECT_GT(topics.at("raw/mag"), 1500u);
  EXPECT_LE(topics.at("raw/mag"), 1600u);
  EXPECT_EQ(topics.count("raw/imu"), 0u);  // not asked for
  EXPECT_NE(test::read_file(dir.path() + "/rec.out").find("messages"), std::string::npos);
}

TEST(Replay, ARecordingReplayedIsRecordedAgain) {
  test::TempDir dir;
  const std::string original = dir.path() + "/orig.mcap", copy = dir.path() + "/copy.mcap";
  const std::string domain = std::to_string(test::kDomain);
  ASSERT_EQ(run_cli({"sim", "--scenario", "static", "--duration", "20", "--out", original, "-q"}).exit_code, 0);
  auto rec = Subprocess::start({{test::earmag_binary(), "record", "--out", copy, "--domain", domain,
                                 "--namespace", "replayed", "--topics", "phone/event,calibration", "-q"},
                                dir.path() + "/rec.out", dir.path() + "/rec.err"});
  ASSERT_TRUE(rec);
  // Reliable phone events, remapped to another namespace, as fast as possible.
  auto r = run_cli({"replay", original, "--rate", "0", "--topics", "phone/event", "--wait-for", "1",
                    "--namespace", "replayed", "--domain", domain, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  rec->signal(SIGINT);
  ASSERT_EQ(rec->wait(20), 0);
  const auto before = decode_all(original);
  const auto after = decode_all(copy);
  ASSERT_TRUE(before.count("phone/event"));
  ASSERT_TRUE(after.count("phone/event"));
  EXPECT_EQ(after.at("phone/event"), before.at("phone/event"));
  EXPECT_EQ(run_cli({"replay", original, "--topics", "no/such", "--domain", domain}).exit_code, 2);
}

TEST(Record, UnknownTopicIsAUsageError) {
  test::TempDir dir;
  auto r = run_cli({"record", "--out", dir.path() + "/x.mcap", "--topics", "raw/magg", "--duration", "1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("'raw/magg' is not a standard topic"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace earmag
