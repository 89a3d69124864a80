// Proof that Foxglove can open an earmag recording and decode every message in it.
//
// Why: a recording is only useful outside earmag if its omgidl schemas (the IDL text
// stored in each Schema record) and its CDR payloads mean the same thing to a reader
// that is not Fast DDS. earmag's other recording tests decode with Fast CDR and the
// classes fastddsgen generated from the same IDL, so a schema text that only fastddsgen
// accepts, or a layout (alignment, enum width, string terminator, sequence length) that
// only Fast CDR reads back, would pass them all. Here the packages Foxglove itself uses
// (@mcap/core, @foxglove/omgidl-parser, @foxglove/omgidl-serialization) open the file,
// through tests/interop/decode_recording.mjs, and every decoded field must equal what
// was written, as earmag's own JSON view (msgs::to_json) prints it.
//
//   - EveryTypeDecodesFieldForField: one recording with every earmag type, values chosen
//     to expose mistakes (64-bit values no double can hold, negative and extreme
//     integers, the last member of each enum, non-ASCII and full-bound strings, empty
//     and full sequences, booleans both ways).
//   - SimulatorRecordingDecodes: a real `earmag sim` run (the sim library, written
//     through RecordingWriter as cmd_sim does): every message decodes and matches.
//
// Needs node and npm on PATH (skipped otherwise, and only then). The pinned packages
// (listed by `decode_recording.mjs --pins`) are installed once into
// <build dir>/npm-omgidl; a failed install fails the test. The files of each run stay in
// <build dir>/recording_npm_interop/ so a failure can be re-run by hand.
#include "support/shell_command.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "earmag/messages.hpp"
#include "msgs/message_catalog.h"
#include "msgs/message_json.h"
#include "recording/recording_writer.h"
#include "sim/scenario.h"
#include "sim/simulator.h"

#ifndef EARMAG_SOURCE_DIR
#error "EARMAG_SOURCE_DIR must name the source tree (earmag_add_gtest defines it)"
#endif
#ifndef EARMAG_BINARY_DIR
#error "EARMAG_BINARY_DIR must name the build tree (earmag_add_gtest defines it)"
#endif

namespace earmag {
namespace {

using test::CommandResult;
using test::on_path;
using test::run_command;
using test::shell_quote;

using nlohmann::json;

const std::string kScript = std::string(EARMAG_SOURCE_DIR) + "/tests/interop/decode_recording.mjs";

// ---------------------------------------------------------------------------------------
// Running node and npm.

// The version of an installed package, or "" when it is not there.
std::string installed_version(const std::string& prefix, const std::string& package) {
  std::ifstream in(prefix + "/node_modules/" + package + "/package.json");
  if (!in) return "";
  const json j = json::parse(in, nullptr, false);
  return j.is_object() && j.contains("version") && j["version"].is_string() ? j["version"].get<std::string>()
                                                                            : "";
}

// Installs the script's pinned packages into <build>/npm-omgidl unless they are all there
// at those versions already; returns the prefix. The script is the one list of pins, so
// its header comment, its own version check and this install cannot drift apart.
std::string npm_prefix() {
  const std::string prefix = std::string(EARMAG_BINARY_DIR) + "/npm-omgidl";
  const CommandResult pins = run_command("node " + shell_quote(kScript) + " --pins");
  EXPECT_EQ(pins.exit_code, 0) << "decode_recording.mjs --pins failed";
  std::vector<std::string> specs;
  bool all_installed = true;
  std::istringstream lines(pins.output);
  for (std::string spec; std::getline(lines, spec);) {
    const std::size_t at = spec.rfind('@');
    if (spec.empty() || at == 0 || at == std::string::npos) continue;
    specs.push_back(spec);
    if (installed_version(prefix, spec.substr(0, at)) != spec.substr(at + 1)) all_installed = false;
  }
  EXPECT_FALSE(specs.empty()) << "no pins from decode_recording.mjs:\n" << pins.output;
  if (!all_installed) {
    std::string command = "npm install --no-audit --no-fund --save-exact --prefix " + shell_quote(prefix);
    for (const std::string& s : specs) command += " " + shell_quote(s);
    const CommandResult install = run_command(command + " 2>&1");
    EXPECT_EQ(install.exit_code, 0) << command << " failed:\n" << install.output;
  }
  return prefix;
}

// A fresh directory for one test's files, kept afterwards for inspection.
std::string work_dir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::path(EARMAG_BINARY_DIR) / "recording_npm_interop" / name;
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir, ec);
  EXPECT_FALSE(ec) << "cannot create " << dir << ": " << ec.message();
  return dir.string();
}

// ---------------------------------------------------------------------------------------
// Writing a recording and what is expected of it.

// One message as written, and its fields as msgs::to_json prints them.
struct Expected {
  std::string topic;
  std::string type_name;
  std::uint32_t sequence = 0;  // RecordingWriter numbers each channel's messages from 0
  std::uint64_t log_time = 0;
  std::uint64_t publish_time = 0;
  json value;
};

class RecordingUnderTest {
 public:
  explicit RecordingUnderTest(const std::string& path) : path_(path) {
    auto w = recording::RecordingWriter::open(path, "recording_npm_interop_test");
    EXPECT_TRUE(w) << w.error().message;
    if (w) writer_.emplace(std::move(*w));
  }

  // A message object: encoded with the SDK's cdr_encode, as plugins publish it.
  template <typename T>
  void add(const std::string& topic, const T& msg) {
    add_encoded(topic, sdk::MsgTraits<T>::type_name, sdk::cdr_encode(msg), msgs::to_json(msg));
  }

  // CDR from elsewhere (the simulator): the expected fields come from decoding it with
  // Fast CDR, i.e. from what earmag itself reads back.
  void add_cdr(const std::string& topic, const std::string& type_name, std::uint64_t log_time,
               const std::vector<std::uint8_t>& cdr) {
    const msgs::MessageType* t = msgs::find_type(type_name);
    ASSERT_NE(t, nullptr) << type_name;
    auto j = t->to_json(cdr.data(), cdr.size());
    ASSERT_TRUE(j) << topic << ": " << j.error().message;
    write(topic, type_name, log_time, log_time, cdr, std::move(*j));
  }

  const recording::RecordingWriter& writer() const { return *writer_; }
  const std::vector<Expected>& expected() const { return expected_; }

  // Closes the file and writes the expected values next to it (PATH.expected.json).
  void close() {
    ASSERT_TRUE(writer_.has_value());
    const Status s = writer_->close();
    ASSERT_TRUE(s) << s.message();
    json all = json::array();
    for (const Expected& e : expected_)
      all.push_back({{"topic", e.topic}, {"type", e.type_name}, {"sequence", e.sequence},
                     {"log_time", std::to_string(e.log_time)},
                     {"publish_time", std::to_string(e.publish_time)}, {"value", e.value}});
    std::ofstream(path_ + ".expected.json") << all.dump(1) << "\n";
  }

 private:
  void add_encoded(const std::string& topic, const std::string& type_name,
                   const std::vector<std::uint8_t>& cdr, json value) {
    // Distinct log times in write order; publish time apart from it to tell them apart.
    const std::uint64_t log_time = 1'767'225'600'000'000'000ull + expected_.size() * 1'000'003ull;
    write(topic, type_name, log_time, log_time + 17, cdr, std::move(value));
  }

  void write(const std::string& topic, const std::string& type_name, std::uint64_t log_time,
             std::uint64_t publish_time, const std::vector<std::uint8_t>& cdr, json value) {
    ASSERT_TRUE(writer_.has_value());
    const Status s = writer_->write(topic, type_name, log_time, publish_time, cdr);
    ASSERT_TRUE(s) << topic << ": " << s.message();
    expected_.push_back({topic, type_name, next_sequence_[topic]++, log_time, publish_time,
                         std::move(value)});
  }

  std::string path_;
  std::optional<recording::RecordingWriter> writer_;
  std::vector<Expected> expected_;
  std::map<std::string, std::uint32_t> next_sequence_;
};

// ---------------------------------------------------------------------------------------
// Comparing decoded values with expected ones.

// Rewrites a decoded message into msgs::to_json's shape where that shape is not the
// IDL's: Diagnostics.rejected is a sequence<ReasonCount> in the IDL but an object
// {reason: count} in to_json. Each reason must occur once for the fold to lose nothing.
json as_message_json(const std::string& type_name, json decoded, std::vector<std::string>* diffs) {
  if (type_name == "earmag::msg::Diagnostics" && decoded.is_object() &&
      decoded.contains("rejected") && decoded["rejected"].is_array()) {
    json folded = json::object();
    for (const json& r : decoded["rejected"]) {
      if (!r.is_object() || !r.contains("reason") || !r["reason"].is_string() || !r.contains("count")) {
        diffs->push_back(".rejected: entry is not {reason, count}: " + r.dump());
        continue;
      }
      const std::string reason = r["reason"].get<std::string>();
      if (folded.contains(reason)) diffs->push_back(".rejected: reason '" + reason + "' twice");
      folded[reason] = r["count"];
    }
    decoded["rejected"] = folded;
  }
  return decoded;
}

// Every field of `want` (msgs::to_json) must be in `got` (decode_recording.mjs) with the
// same value, and `got` must have no field `want` lacks:
//  - integers exactly: compared as decimal text, since the script prints 64-bit values as
//    strings (from BigInt) and 32-bit ones as numbers;
//  - floats (all earmag floats are IDL float) at float precision, i.e. equal as float;
//  - enums by name (to_json and the script both print the member's name);
//  - strings byte for byte, booleans as booleans.
void compare(const json& want, const json& got, const std::string& where, std::vector<std::string>* diffs) {
  auto differ = [&](const std::string& why) {
    diffs->push_back(where + ": " + why + " (expected " + want.dump() + ", decoded " + got.dump() + ")");
  };
  if (want.is_object()) {
    if (!got.is_object()) return differ("not an object");
    for (const auto& [key, value] : want.items()) {
      if (!got.contains(key)) {
        diffs->push_back(where + "." + key + ": not decoded");
        continue;
      }
      compare(value, got.at(key), where + "." + key, diffs);
    }
    for (const auto& [key, value] : got.items())
      if (!want.contains(key)) diffs->push_back(where + "." + key + ": decoded but not expected");
  } else if (want.is_array()) {
    if (!got.is_array()) return differ("not an array");
    if (got.size() != want.size())
      return diffs->push_back(where + ": " + std::to_string(got.size()) + " elements decoded, " +
                              std::to_string(want.size()) + " written");
    for (std::size_t i = 0; i < want.size(); ++i)
      compare(want[i], got[i], where + "[" + std::to_string(i) + "]", diffs);
  } else if (want.is_number_integer()) {
    if (got.is_string()) {
      if (got.get<std::string>() != want.dump()) differ("integer differs");
    } else if (!got.is_number_integer() || got.dump() != want.dump()) {
      differ("integer differs");
    }
  } else if (want.is_number_float()) {
    if (!got.is_number()) return differ("not a number");
    if (static_cast<float>(got.get<double>()) != static_cast<float>(want.get<double>()))
      differ("float differs");
  } else if (want.is_string() || want.is_boolean()) {
    if (got != want) differ("differs");
  } else {
    differ("unexpected JSON type in the expected value");
  }
}

// Runs the script on the recording and checks everything it reports against what was
// written: the summary, the channels and schemas, and every message field for field.
void expect_foxglove_decodes(const RecordingUnderTest& rec, const std::string& path,
                             const std::string& prefix) {
  const std::string command = "node " + shell_quote(kScript) + " " + shell_quote(path) + " --prefix " + shell_quote(prefix);
  const CommandResult r = run_command(command);
  ASSERT_EQ(r.exit_code, 0) << command << "\nfailed (its stderr is above)";
  {
    std::ofstream(path + ".decoded.json") << r.output;
  }
  const json out = json::parse(r.output, nullptr, false);
  ASSERT_TRUE(out.is_object()) << "not JSON: " << command;

  // What was written. The expected file is read back so that what is compared is what a
  // person inspecting the run sees.
  std::ifstream expected_file(path + ".expected.json");
  const json expected = json::parse(expected_file, nullptr, false);
  ASSERT_TRUE(expected.is_array()) << path << ".expected.json";
  ASSERT_EQ(expected.size(), rec.expected().size());
  std::map<std::string, std::string> type_of_topic;
  std::set<std::string> types;
  for (const Expected& e : rec.expected()) {
    type_of_topic[e.topic] = e.type_name;
    types.insert(e.type_name);
  }

  // Summary: the Statistics record as @mcap/core reads it.
  const json& st = out.at("statistics");
  ASSERT_TRUE(st.is_object()) << "no Statistics record";
  EXPECT_EQ(st.at("message_count"), std::to_string(rec.writer().message_count()));
  EXPECT_EQ(st.at("message_count"), std::to_string(expected.size()));
  EXPECT_EQ(st.at("channel_count"), type_of_topic.size());
  EXPECT_EQ(st.at("schema_count"), types.size());

  // Channels and schemas: one channel per topic, cdr over an omgidl schema named after
  // the type; every schema parses.
  std::map<std::string, std::string> topic_of_channel;
  ASSERT_EQ(out.at("channels").size(), type_of_topic.size());
  for (const json& c : out.at("channels")) {
    const std::string topic = c.at("topic");
    ASSERT_TRUE(type_of_topic.count(topic)) << "unexpected channel " << topic;
    topic_of_channel[std::to_string(c.at("id").get<int>())] = topic;
    EXPECT_EQ(c.at("message_encoding"), "cdr") << topic;
    EXPECT_EQ(c.at("schema_encoding"), "omgidl") << topic;
    EXPECT_EQ(c.at("schema_name"), type_of_topic.at(topic)) << topic;
    EXPECT_EQ(c.at("metadata").at("earmag.type"), type_of_topic.at(topic)) << topic;
    const auto counts = st.at("channel_message_counts");
    const std::string id = std::to_string(c.at("id").get<int>());
    ASSERT_TRUE(counts.contains(id)) << "no message count for " << topic;
    EXPECT_EQ(counts.at(id), std::to_string(rec.writer().per_topic().at(topic))) << topic;
  }
  ASSERT_EQ(out.at("schemas").size(), types.size());
  for (const json& s : out.at("schemas")) {
    EXPECT_TRUE(types.count(s.at("name").get<std::string>())) << s.dump();
    EXPECT_EQ(s.at("encoding"), "omgidl") << s.dump();
    EXPECT_FALSE(s.contains("error")) << s.dump();
  }

  // Messages, matched by (topic, sequence): log_time order may break ties differently.
  std::map<std::pair<std::string, std::uint32_t>, const json*> want_by_key;
  for (const json& e : expected) want_by_key[{e.at("topic"), e.at("sequence").get<std::uint32_t>()}] = &e;
  ASSERT_EQ(out.at("messages").size(), expected.size());
  std::size_t failed = 0;
  std::set<std::pair<std::string, std::uint32_t>> seen;
  for (const json& m : out.at("messages")) {
    const std::string topic = topic_of_channel[std::to_string(m.at("channel_id").get<int>())];
    const std::pair<std::string, std::uint32_t> key{topic, m.at("sequence").get<std::uint32_t>()};
    const std::string name = topic + " #" + std::to_string(key.second);
    auto it = want_by_key.find(key);
    ASSERT_NE(it, want_by_key.end()) << "decoded a message never written: " << name;
    ASSERT_TRUE(seen.insert(key).second) << "decoded twice: " << name;
    const json& want = *it->second;

    std::vector<std::string> diffs;
    if (m.contains("error")) diffs.push_back("does not decode: " + m.at("error").get<std::string>());
    if (m.at("log_time") != want.at("log_time")) diffs.push_back("log_time " + m.at("log_time").dump());
    if (m.at("publish_time") != want.at("publish_time"))
      diffs.push_back("publish_time " + m.at("publish_time").dump());
    // Plain CDR, little endian, options 0 (XCDR1 as Fast DDS writes it); the options'
    // low two bits would announce final padding, so with 0 every byte must be read.
    if (m.at("header_hex") != "00010000") diffs.push_back("encapsulation " + m.at("header_hex").dump());
    if (m.contains("consumed") && m.at("consumed") != m.at("size"))
      diffs.push_back("decoder read " + m.at("consumed").dump() + " of " + m.at("size").dump() + " bytes");
    if (m.contains("value")) {
      const json got = as_message_json(want.at("type"), m.at("value"), &diffs);
      compare(want.at("value"), got, "", &diffs);
    }
    if (!diffs.empty() && ++failed <= 20) {
      std::string all;
      for (std::size_t i = 0; i < diffs.size() && i < 12; ++i) all += "\n  " + diffs[i];
      ADD_FAILURE() << name << " (" << want.at("type").get<std::string>() << "):" << all;
    }
  }
  EXPECT_EQ(failed, 0u) << "messages that do not match; re-run: " << command;
}

// ---------------------------------------------------------------------------------------
// Messages with values chosen to expose decoding mistakes.

constexpr std::int64_t kI64Min = std::numeric_limits<std::int64_t>::min();
constexpr std::int64_t kI64Max = std::numeric_limits<std::int64_t>::max();
constexpr std::uint64_t kU64Max = std::numeric_limits<std::uint64_t>::max();
constexpr std::uint32_t kU32Max = std::numeric_limits<std::uint32_t>::max();
constexpr std::uint64_t kTwo53Plus1 = 9'007'199'254'740'993ull;  // the first integer a double cannot hold
constexpr float kDenormal = 1e-40f;

// UTF-8 in ids: a reader that measures strings in UTF-16 units, or drops the high bit,
// gets these wrong.
const std::string kUser = "Zoë-ß-北";
const std::string kLeft = kUser + "/left";
const std::string kRight = kUser + "/right";

// An ASCII string of exactly n bytes, different for each tag: at the IDL bound, nothing
// may be lost.
std::string full(std::size_t n, char tag) {
  static const std::string chars = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += chars[(static_cast<std::size_t>(tag) + i) % chars.size()];
  return s;
}

msg::MagBatch full_mag_batch() {
  msg::MagBatch m;
  m.device_id(kLeft);
  m.user_id(kUser);
  m.receive_time_ns(kI64Min);
  m.packet_sequence(kU32Max);
  m.radio_active(true);
  m.audio_active(false);
  m.audio_volume(0.75f);
  std::vector<msg::MagSample> samples;
  for (int i = 0; i < 32; ++i) {  // the bound
    msg::MagSample s;
    s.sample_time_ns(-1'234'567'890'123'456'789LL + i * 12'500'001LL);
    s.x_ut(-12.5f - 0.1f * static_cast<float>(i));
    s.y_ut(i == 7 ? kDenormal : 35.1f + static_cast<float>(i));
    s.z_ut(static_cast<float>(i) * -3.25e5f);
    samples.push_back(s);
  }
  m.samples(samples);
  return m;
}

msg::MagBatch empty_mag_batch() {
  msg::MagBatch m;
  m.device_id(full(64, 'a'));  // Id = string<64>
  m.user_id("");
  m.receive_time_ns(kI64Max);
  m.packet_sequence(0);
  m.radio_active(false);
  m.audio_active(true);
  m.audio_volume(1.0f);
  return m;
}

msg::MagBatch right_mag_batch() {
  msg::MagBatch m;
  m.device_id(kRight);
  m.user_id(kUser);
  m.receive_time_ns(1'767'225'600'123'456'789LL);
  m.packet_sequence(65'537);
  m.radio_active(true);
  m.audio_active(true);
  m.audio_volume(-0.5f);
  msg::MagSample s;
  s.sample_time_ns(kI64Max);
  s.x_ut(std::numeric_limits<float>::max());
  s.y_ut(-std::numeric_limits<float>::max());
  s.z_ut(std::numeric_limits<float>::min());
  m.samples({s});
  return m;
}

msg::ImuBatch imu_batch() {
  msg::ImuBatch m;
  m.device_id(kLeft);
  m.user_id(kUser);
  m.receive_time_ns(-1);
  m.packet_sequence(0x8000'0001u);  // above INT32_MAX: read as unsigned
  std::vector<msg::ImuSample> samples;
  for (int i = 0; i < 3; ++i) {
    msg::ImuSample s;
    s.sample_time_ns(1'767'225'600'000'000'001LL + i);
    s.accel_x_mps2(-0.213f * static_cast<float>(i + 1));
    s.accel_y_mps2(1.597f);
    s.accel_z_mps2(-9.81f);
    s.gyro_x_radps(-0.026f);
    s.gyro_y_radps(3.14159265f * static_cast<float>(i));
    s.gyro_z_radps(-1e-7f);
    samples.push_back(s);
  }
  m.samples(samples);
  return m;
}

msg::PhoneState phone_state() {
  msg::PhoneState m;
  m.user_id(kUser);
  m.sample_time_ns(-42);
  m.receive_time_ns(kTwo53Plus1);
  m.heading_deg(359.99f);
  m.heading_accuracy_deg(-1.0f);
  m.field_x_ut(19.33f);
  m.field_y_ut(-45.46f);
  m.field_z_ut(-1.28f);
  m.gravity_x_mps2(-0.02f);
  m.gravity_y_mps2(9.73f);
  m.gravity_z_mps2(0.045f);
  m.screen_on(true);
  m.locked(false);
  return m;
}

msg::PhoneEvent phone_event() {
  msg::PhoneEvent m;
  m.user_id(kUser);
  m.sample_time_ns(1'767'225'604'600'000'000LL);
  m.receive_time_ns(1'767'225'604'634'953'901LL);
  m.kind(msg::PHONE_SCREEN_OFF);  // the last member
  m.event_id(4'000'000'000u);
  return m;
}

msg::AlignmentCandidate alignment_candidate() {
  msg::AlignmentCandidate m;
  m.user_id(kUser);
  m.candidate_id(kU64Max);
  m.sample_time_ns(kI64Min + 1);
  m.window_start_ns(-9'000'000'000'000'000'001LL);
  m.window_end_ns(9'000'000'000'000'000'001LL);
  m.receive_time_ns(0);
  m.source(msg::CANDIDATE_GLANCE);
  m.phone_heading_deg(123.456f);
  m.phone_heading_spread_deg(0.001f);
  m.phone_heading_accuracy_deg(-1.0f);
  m.phone_field_magnitude_ut(49.9f);
  m.phone_gravity_x_mps2(-0.5f);
  m.phone_gravity_y_mps2(9.7f);
  m.phone_gravity_z_mps2(-0.25f);
  m.phone_sample_count(123'456u);
  return m;
}

msg::CalibrationReference accepted_reference() {
  msg::CalibrationReference m;
  m.device_id(kLeft);
  m.user_id(kUser);
  m.candidate_id(kTwo53Plus1);
  m.sample_time_ns(1'767'225'604'600'000'000LL);
  m.receive_time_ns(1'767'225'604'700'000'123LL);
  m.accepted(true);
  m.reason(msg::REJECT_NONE);
  m.detail("");
  m.radio_active(true);
  m.phone_heading_deg(277.07f);
  m.mean_field_x_ut(14.3f);
  m.mean_field_y_ut(-35.1f);
  m.mean_field_z_ut(-85.5f);
  m.mean_gravity_x_mps2(-0.2f);
  m.mean_gravity_y_mps2(1.6f);
  m.mean_gravity_z_mps2(9.66f);
  m.sample_count(7);
  m.field_spread_ut(0.25f);
  m.max_gyro_radps(0.03f);
  return m;
}

msg::CalibrationReference rejected_reference() {
  msg::CalibrationReference m = accepted_reference();
  m.device_id(kRight);
  m.candidate_id(kU64Max - 1);
  m.accepted(false);
  m.reason(msg::REJECT_OTHER);  // the last member
  m.detail(full(128, 'A'));     // string<128>
  m.radio_active(false);
  m.sample_count(0);
  m.max_gyro_radps(-0.0001f);
  return m;
}

msg::Calibration calibration() {
  msg::Calibration m;
  m.device_id(kLeft);
  m.sample_time_ns(-1'767'225'600'000'000'000LL);
  m.receive_time_ns(kI64Max - 1);
  m.version(kU32Max);
  m.state(msg::CALIBRATION_DROPPED);  // the last member
  m.offset_x_ut(-120.75f);
  m.offset_y_ut(33.5f);
  m.offset_z_ut(-0.125f);
  m.scale_ratio(1.0625f);
  m.scale_ratio_estimated(true);
  m.residual_deg(2.5f);
  m.reference_count(12);
  m.heading_spread_deg(181.0f);
  m.facing_offset_deg(-7.5f);
  m.fitter(full(32, 'a'));                      // string<32>
  m.reason("sanity check failed: 14.2 °, ±3");  // non-ASCII in a bounded string
  return m;
}

msg::CalibrationHealth calibration_health() {
  msg::CalibrationHealth m;
  m.device_id(kRight);
  m.sample_time_ns(1);
  m.receive_time_ns(-1);
  m.state(msg::HEALTH_INVALID);  // the last member
  m.calibration_version(17);
  m.discrepancy_deg(-3.5f);
  m.reason("");
  return m;
}

msg::InterferenceModel interference_model() {
  msg::InterferenceModel m;
  m.device_id(kLeft);
  m.sample_time_ns(1'767'225'620'000'000'000LL);
  m.receive_time_ns(-2);
  m.version(4'000'000'000u);  // above INT32_MAX
  m.state(msg::INTERFERENCE_IDENTIFIED);  // the last member
  m.radio_offset_x_ut(-6.62f);
  m.radio_offset_y_ut(6.29f);
  m.radio_offset_z_ut(3.78f);
  m.audio_offset_x_ut(0.0f);
  m.audio_offset_y_ut(-1.5f);
  m.audio_offset_z_ut(1e-8f);
  m.build_tau_s(1.47f);
  m.recover_tau_s(1.96f);
  m.residual_ut(0.61f);
  m.edge_count(8);
  m.fitter(full(32, 'i'));  // string<32>
  m.reason("identified from 8 edges: |offset| 10.1 µT");
  return m;
}

msg::Heading valid_heading() {
  msg::Heading m;
  m.device_id(kLeft);
  m.user_id(kUser);
  m.sample_time_ns(1'767'225'610'000'000'000LL);
  m.receive_time_ns(1'767'225'610'000'250'000LL);
  m.heading_deg(0.5f);
  m.facing_heading_deg(353.0f);
  m.uncertainty_deg(1.25f);
  m.valid(true);
  m.invalid_reason(msg::HEADING_OK);
  m.calibration_version(3);
  m.pitch_deg(-12.0f);
  m.roll_deg(4.75f);
  m.mag_heading_deg(359.5f);
  return m;
}

msg::Heading invalid_heading() {
  msg::Heading m = valid_heading();
  m.device_id(kRight);
  m.valid(false);
  m.invalid_reason(msg::HEADING_CONVERGING);  // the last member
  m.calibration_version(0);
  m.pitch_deg(89.9f);
  m.roll_deg(-179.5f);
  return m;
}

// What topic heading carries: the headings of one magnetometer batch.
msg::HeadingBatch heading_batch() {
  msg::HeadingBatch m;
  m.device_id(valid_heading().device_id());
  m.user_id(valid_heading().user_id());
  m.receive_time_ns(valid_heading().receive_time_ns());
  m.headings({valid_heading(), invalid_heading()});
  return m;
}

msg::FusedHeadingBatch fused_heading_batch();

msg::FusedHeading fused_heading() {
  msg::FusedHeading m;
  m.user_id(kUser);
  m.sample_time_ns(kI64Min);
  m.receive_time_ns(kI64Max);
  m.heading_deg(271.5f);
  m.uncertainty_deg(2.0f);
  m.valid(true);
  m.left_used(true);
  m.right_used(false);
  m.disagreement_deg(-1.0f);
  m.flagged_device(kRight);
  return m;
}

// What topic heading/fused carries: the fused headings of one heading batch.
msg::FusedHeadingBatch fused_heading_batch() {
  msg::FusedHeading second = fused_heading();
  second.sample_time_ns(second.sample_time_ns() + 12'500'000);
  second.valid(false);
  msg::FusedHeadingBatch m;
  m.user_id(fused_heading().user_id());
  m.receive_time_ns(fused_heading().receive_time_ns());
  m.headings({fused_heading(), second});
  return m;
}

msg::Orientation orientation() {
  msg::Orientation m;
  m.device_id(kRight);
  m.user_id(kUser);
  m.sample_time_ns(kI64Min);
  m.receive_time_ns(kI64Max);
  m.qw(0.918f);
  m.qx(0.0061f);
  m.qy(-0.0047f);
  m.qz(-0.396f);
  m.heading_deg(359.75f);
  m.pitch_deg(-12.0f);
  m.roll_deg(kDenormal);
  m.tilt_sigma_deg(0.8f);
  m.heading_sigma_deg(180.0f);
  m.tilt_valid(true);
  m.heading_valid(false);
  m.invalid_reason(msg::HEADING_CONVERGING);
  m.calibration_version(4294967295u);
  m.mag_state(msg::MAG_FIELD_NOT_ESTIMATED);  // the last member
  m.mag_latency_ms(-12.5f);
  m.gyro_bias_x_radps(1e-3f);
  m.gyro_bias_y_radps(-2e-3f);
  m.gyro_bias_z_radps(0.0f);
  m.at_rest(true);
  return m;
}

msg::GroundTruth ground_truth() {
  msg::GroundTruth m;
  m.entity_id(kUser + "/head");
  m.sample_time_ns(-5);
  m.heading_deg(46.64f);
  m.qw(0.918f);
  m.qx(0.0061f);
  m.qy(-0.0047f);
  m.qz(-0.396f);
  m.has_calibration(true);
  m.offset_x_ut(-30.0f);
  m.offset_y_ut(12.5f);
  m.offset_z_ut(kDenormal);
  m.scale_x(0.95f);
  m.scale_y(1.05f);
  m.scale_z(1.0f);
  m.unscored(true);
  return m;
}

msg::Diagnostics full_diagnostics() {
  msg::Diagnostics m;
  m.host_id("hôte-1");
  m.plugin("reference_checks");
  m.sample_time_ns(1'767'225'620'000'000'000LL);
  m.receive_time_ns(-1'767'225'620'000'000'000LL);
  m.library(full(48, 'a'));  // string<48>
  m.library_version("2.9.1-β");
  m.state(msg::PLUGIN_ERROR);
  m.received(kU64Max);
  m.published(kTwo53Plus1);
  m.suppressed(0);
  m.dropped(1ull << 63);
  m.errors(3);
  std::vector<msg::ReasonCount> rejected;
  for (int i = 0; i < 32; ++i) {  // the bound, every RejectReason name among them
    msg::ReasonCount r;
    r.reason(i < 10 ? std::string(msgs::name_of(static_cast<msg::RejectReason>(i)))
                    : "custom reason " + std::to_string(i) + " ✗");
    r.count(static_cast<std::uint64_t>(i) * 1'000'000'000'000'007ull + 1);
    rejected.push_back(r);
  }
  m.rejected(rejected);
  m.last_error("callback threw: \"bad\" \\ value\n\tat line 3");
  m.uptime_ms(kU64Max - 12345);
  return m;
}

msg::Diagnostics empty_diagnostics() {
  msg::Diagnostics m;
  m.host_id(full(64, 'h'));
  m.plugin(full(64, 'p'));
  m.sample_time_ns(0);
  m.receive_time_ns(0);
  m.library("");
  m.library_version("");
  m.state(msg::PLUGIN_FINALIZED);  // the last member
  m.last_error("");
  m.uptime_ms(0);
  return m;
}

msg::IngressDiagnostics full_ingress() {
  msg::IngressDiagnostics m;
  m.host_id("gateway-ü");
  m.topic(full(128, 't'));  // string<128>
  m.sample_time_ns(1'767'225'620'000'000'000LL);
  m.receive_time_ns(-5);
  m.type_name("earmag::msg::MagBatch");
  m.readers(3);
  m.received(kU64Max);
  m.delivered(kTwo53Plus1);
  m.dds_lost(1);
  m.dds_rejected_instances(2);
  m.dds_rejected_samples(3);
  m.dds_rejected_per_instance(1ull << 63);
  m.over_capacity(5);
  m.missing_packets(6);
  m.reordered_packets(7);
  m.sequence_resets(8);
  m.capacity(0xffffffffu);
  m.admitted(1024);
  for (int i = 0; i < 16; ++i) {  // both bounds
    m.refused().push_back(msg::Id("u" + std::to_string(i) + "/left"));
    msg::IdLoss l;
    l.id(i == 0 ? full(64, 'd') : "u" + std::to_string(i) + "/right");
    l.missing_packets(static_cast<std::uint64_t>(i) * 1'000'000'000'000'007ull);
    l.reordered_packets(static_cast<std::uint64_t>(i));
    m.worst().push_back(l);
  }
  return m;
}

msg::IngressDiagnostics empty_ingress() {
  msg::IngressDiagnostics m;
  m.host_id(full(64, 'h'));
  m.topic("");
  return m;
}

TEST(RecordingNpmInterop, EveryTypeDecodesFieldForField) {
  if (!on_path("node") || !on_path("npm")) GTEST_SKIP() << "node and npm are not both on PATH";
  const std::string prefix = npm_prefix();
  ASSERT_FALSE(::testing::Test::HasFailure());

  // The full-bound strings must really be full: a silent truncation by fixed_string
  // would make the comparison below compare the truncated text with itself.
  ASSERT_EQ(empty_mag_batch().device_id().size(), 64u);
  ASSERT_EQ(rejected_reference().detail().size(), 128u);
  ASSERT_EQ(calibration().fitter().size(), 32u);
  ASSERT_EQ(full_diagnostics().library().size(), 48u);
  ASSERT_EQ(full_diagnostics().rejected().size(), 32u);
  ASSERT_EQ(full_mag_batch().samples().size(), 32u);

  const std::string path = work_dir("every_type") + "/every_type.mcap";
  RecordingUnderTest rec(path);
  rec.add("raw/mag", full_mag_batch());
  rec.add("raw/mag", empty_mag_batch());
  rec.add("right/raw/mag", right_mag_batch());  // a second channel on the same schema
  rec.add("raw/imu", imu_batch());
  rec.add("phone/state", phone_state());
  rec.add("phone/event", phone_event());
  rec.add("alignment/candidate", alignment_candidate());
  rec.add("calibration/reference", accepted_reference());
  rec.add("calibration/reference", rejected_reference());
  rec.add("calibration", calibration());
  rec.add("calibration/health", calibration_health());
  rec.add("calibration/interference", interference_model());
  rec.add("heading", heading_batch());
  rec.add("heading", msg::HeadingBatch());             // an empty sequence of structs
  rec.add("legacy/heading", valid_heading());          // a single Heading, as before IDL 4
  rec.add("legacy/heading", invalid_heading());
  rec.add("heading/fused", fused_heading_batch());
  rec.add("legacy/heading/fused", fused_heading());  // a single FusedHeading, as before IDL 4
  rec.add("orientation", orientation());
  rec.add("truth", ground_truth());
  rec.add("diagnostics", full_diagnostics());
  rec.add("diagnostics", empty_diagnostics());
  rec.add("diagnostics/ingress", full_ingress());
  rec.add("diagnostics/ingress", empty_ingress());
  rec.close();
  ASSERT_FALSE(::testing::Test::HasFailure());

  // Every type of the catalogue is in the file: a new type must be added here.
  std::set<std::string> written;
  for (const Expected& e : rec.expected()) written.insert(e.type_name);
  for (const msgs::MessageType& t : msgs::all_types())
    EXPECT_TRUE(written.count(t.type_name)) << t.type_name << " is not covered by this test";

  expect_foxglove_decodes(rec, path, prefix);
}

TEST(RecordingNpmInterop, SimulatorRecordingDecodes) {
  if (!on_path("node") || !on_path("npm")) GTEST_SKIP() << "node and npm are not both on PATH";
  const std::string prefix = npm_prefix();
  ASSERT_FALSE(::testing::Test::HasFailure());

  // What `earmag sim --scenario adversarial --duration 20 --out x.mcap` writes: the
  // preset with packet loss, radio/audio, bad unlocks and drift, written message by
  // message through RecordingWriter with log time = publish time, as cmd_sim does.
  auto scenario = sim::preset("adversarial");
  ASSERT_TRUE(scenario) << scenario.error().message;
  sim::SimOptions options;
  options.duration_s = 20;
  auto simulator = sim::Simulator::create(*scenario, options);
  ASSERT_TRUE(simulator) << simulator.error().message;

  const std::string path = work_dir("simulator") + "/adversarial.mcap";
  RecordingUnderTest rec(path);
  sim::OutMessage m;
  while (simulator->next(&m)) {
    rec.add_cdr(m.topic, m.type_name, static_cast<std::uint64_t>(m.log_time_ns), m.cdr);
    ASSERT_FALSE(::testing::Test::HasFatalFailure());
  }
  rec.close();
  ASSERT_FALSE(::testing::Test::HasFailure());
  ASSERT_GT(rec.expected().size(), 1000u);
  for (const char* topic : {"raw/mag", "raw/imu", "phone/state", "phone/event", "truth"})
    EXPECT_TRUE(rec.writer().per_topic().count(topic)) << "the simulator wrote no " << topic;

  expect_foxglove_decodes(rec, path, prefix);
}

}  // namespace
}  // namespace earmag
