// Interoperability with the reference MCAP implementation (@mcap/core from npm).
//
// earmag's MCAP code is written from the specification alone, so its own round-trip
// tests cannot catch a misreading of the spec shared by writer and reader. Here the
// reference TypeScript readers (indexed and streaming) open an earmag recording and
// must see exactly the schemas, channels and message bytes that were written; and in
// the other direction, earmag's strict reader must accept a file written by the
// reference McapWriter.
//
// Needs node and npm on PATH (the test is skipped otherwise, and only then). The
// package is installed once into <build dir>/npm-mcap; a failed install fails the test.
#include "support/shell_command.h"
#include "support/recorded_messages.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "mcap/mcap_reader.h"
#include "mcap_test_support.h"
#include "mcap/mcap_writer.h"

#ifndef EARMAG_SOURCE_DIR
#error "EARMAG_SOURCE_DIR must name the source tree (earmag_add_gtest defines it)"
#endif
#ifndef EARMAG_BINARY_DIR
#error "EARMAG_BINARY_DIR must name the build tree (earmag_add_gtest defines it)"
#endif

namespace earmag::mcap {
namespace {

using test::CommandResult;
using test::on_path;
using test::run_command;
using test::shell_quote;

using nlohmann::json;

using testing_support::ScratchDir;
using testing_support::slurp;

std::string hex(const std::uint8_t* p, std::size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    s += digits[p[i] >> 4];
    s += digits[p[i] & 15];
  }
  return s;
}

std::string hex(const std::vector<std::uint8_t>& v) { return hex(v.data(), v.size()); }

// Installs @mcap/core into <build>/npm-mcap once; returns that prefix.
std::string npm_prefix() {
  const std::string prefix = std::string(EARMAG_BINARY_DIR) + "/npm-mcap";
  if (::access((prefix + "/node_modules/@mcap/core/package.json").c_str(), F_OK) != 0) {
    const CommandResult install =
        run_command("npm install --no-audit --no-fund --prefix " + shell_quote(prefix) + " @mcap/core 2>&1");
    EXPECT_EQ(install.exit_code, 0) << "npm install @mcap/core failed:\n" << install.output;
  }
  return prefix;
}

struct Written {
  std::vector<Schema> schemas;
  std::vector<Channel> channels;
  std::vector<Message> messages;  // write order
};

// 2 schemas, 3 channels, arbitrary payloads (empty, every byte value, one larger than
// a chunk), unique log times written out of order, several chunks.
Written write_recording(const std::string& path) {
  Written out;
  WriterOptions options;
  options.chunk_size = 512;
  auto w = Writer::open(path, options);
  EXPECT_TRUE(w) << w.error().message;
  const std::string idl_a = "module earmag { struct MagSample { double x; double y; }; };";
  const std::string idl_b = "struct Fit { double bias[3]; };";
  auto a = w->add_schema("earmag::MagSample", "omgidl", idl_a);
  auto b = w->add_schema("Fit", "omgidl", idl_b);
  out.schemas = {{*a, "earmag::MagSample", "omgidl", {idl_a.begin(), idl_a.end()}},
                 {*b, "Fit", "omgidl", {idl_b.begin(), idl_b.end()}}};
  const std::map<std::string, std::string> md{{"device", "left"}, {"unit", "uT"}};
  auto c1 = w->add_channel(*a, "/earbud/left/mag", "cdr", md);
  auto c2 = w->add_channel(*b, "/earbud/left/fit", "cdr");
  auto c3 = w->add_channel(0, "/raw", "cdr");
  out.channels = {{*c1, *a, "/earbud/left/mag", "cdr", md},
                  {*c2, *b, "/earbud/left/fit", "cdr", {}},
                  {*c3, 0, "/raw", "cdr", {}}};
  const std::uint16_t ids[3] = {*c1, *c2, *c3};
  for (std::uint32_t i = 0; i < 90; ++i) {
    Message m;
    m.channel_id = ids[(i * 7) % 3];
    m.sequence = 1000 + i;
    m.log_time = 1'700'000'000'000'000'000ull + ((i * 37) % 90) * 10'000'000ull;  // permutation
    m.publish_time = m.log_time + i;
    std::size_t size = (i * 29) % 64;
    if (i == 10) size = 256;   // every byte value
    if (i == 50) size = 2000;  // larger than a chunk
    for (std::size_t j = 0; j < size; ++j)
      m.data.push_back(static_cast<std::uint8_t>(i == 10 ? j : (i * 131 + j * 7) & 0xFF));
    EXPECT_TRUE(w->write_message(m.channel_id, m.sequence, m.log_time, m.publish_time,
                                 m.data.data(), m.data.size()));
    out.messages.push_back(std::move(m));
  }
  EXPECT_TRUE(w->close());
  return out;
}

json message_json(const Message& m) {
  return {{"channel_id", m.channel_id},
          {"sequence", m.sequence},
          {"log_time", std::to_string(m.log_time)},
          {"publish_time", std::to_string(m.publish_time)},
          {"data_hex", hex(m.data)}};
}

void expect_view(const json& view, const Written& w, const std::vector<Message>& order,
                 const std::string& which) {
  ASSERT_TRUE(view.is_object()) << which;
  ASSERT_EQ(view.at("schemas").size(), w.schemas.size()) << which;
  for (std::size_t i = 0; i < w.schemas.size(); ++i) {
    const json& s = view.at("schemas")[i];
    EXPECT_EQ(s.at("id"), w.schemas[i].id) << which;
    EXPECT_EQ(s.at("name"), w.schemas[i].name) << which;
    EXPECT_EQ(s.at("encoding"), w.schemas[i].encoding) << which;
    EXPECT_EQ(s.at("data_hex"), hex(w.schemas[i].data)) << which;
  }
  ASSERT_EQ(view.at("channels").size(), w.channels.size()) << which;
  for (std::size_t i = 0; i < w.channels.size(); ++i) {
    const json& c = view.at("channels")[i];
    EXPECT_EQ(c.at("id"), w.channels[i].id) << which;
    EXPECT_EQ(c.at("schema_id"), w.channels[i].schema_id) << which;
    EXPECT_EQ(c.at("topic"), w.channels[i].topic) << which;
    EXPECT_EQ(c.at("message_encoding"), w.channels[i].message_encoding) << which;
    const auto metadata = c.at("metadata").get<std::map<std::string, std::string>>();
    EXPECT_EQ(metadata, w.channels[i].metadata) << which;
  }
  std::map<std::string, std::uint64_t> counts;
  for (const Message& m : w.messages) ++counts[std::to_string(m.channel_id)];
  const auto listed = view.at("message_counts").get<std::map<std::string, std::uint64_t>>();
  EXPECT_EQ(listed, counts) << which;
  const json& messages = view.at("messages");
  ASSERT_EQ(messages.size(), order.size()) << which;
  for (std::size_t i = 0; i < order.size(); ++i)
    ASSERT_EQ(messages[i], message_json(order[i])) << which << " message " << i;
}

TEST(McapNpmInterop, ReferenceReadersSeeExactlyWhatEarmagWrote) {
  if (!on_path("node") || !on_path("npm")) GTEST_SKIP() << "node and npm are not both on PATH";
  const std::string prefix = npm_prefix();
  ASSERT_FALSE(::testing::Test::HasFailure());

  ScratchDir dir("npm");
  const std::string path = dir.file("interop.mcap");
  const Written written = write_recording(path);
  auto ours = Reader::open(path);
  ASSERT_TRUE(ours) << ours.error().message;
  ASSERT_GE(ours->chunk_count(), 4u);

  const std::string script =
      std::string(EARMAG_SOURCE_DIR) + "/core/mcap/tests/check_mcap_summary.mjs";
  const CommandResult check =
      run_command("node " + shell_quote(script) + " " + shell_quote(path) + " --prefix " + shell_quote(prefix));
  ASSERT_EQ(check.exit_code, 0) << "check_mcap_summary.mjs failed (its stderr is above)";
  const json result = json::parse(check.output, nullptr, false);
  ASSERT_FALSE(result.is_discarded()) << "not JSON:\n" << check.output;

  // The stream reader yields file order; the indexed reader yields log_time order.
  std::vector<Message> by_time = written.messages;
  std::stable_sort(by_time.begin(), by_time.end(),
                   [](const Message& a, const Message& b) { return a.log_time < b.log_time; });
  expect_view(result.at("stream"), written, written.messages, "stream");
  expect_view(result.at("indexed"), written, by_time, "indexed");

  const json& st = result.at("indexed").at("statistics");
  ASSERT_TRUE(st.is_object());
  EXPECT_EQ(st.at("message_count"), std::to_string(written.messages.size()));
  EXPECT_EQ(st.at("schema_count"), 2);
  EXPECT_EQ(st.at("channel_count"), 3);
  EXPECT_EQ(st.at("chunk_count"), ours->chunk_count());
  EXPECT_EQ(st.at("message_start_time"), std::to_string(by_time.front().log_time));
  EXPECT_EQ(st.at("message_end_time"), std::to_string(by_time.back().log_time));
  EXPECT_EQ(result.at("indexed").at("chunk_count"), ours->chunk_count());
}

// A file from the reference McapWriter (chunked, with an attachment, a metadata record,
// channel id 0 and out-of-order times) must pass earmag's strict validation.
constexpr const char* kReferenceWriter = R"JS(
import { createRequire } from "node:module";
import { writeFileSync } from "node:fs";
import path from "node:path";
const [out, prefix] = process.argv.slice(2);
const mcap = createRequire(path.join(path.resolve(prefix), "package.json"))("@mcap/core");
const parts = [];
let position = 0n;
const writable = {
  position: () => position,
  write: async (bytes) => { parts.push(Buffer.from(bytes)); position += BigInt(bytes.byteLength); },
};
const writer = new mcap.McapWriter({ writable, chunkSize: 300 });
await writer.start({ profile: "", library: "reference" });
const schema = await writer.registerSchema({
  name: "S", encoding: "omgidl", data: new TextEncoder().encode("struct S { long a; };") });
const a = await writer.registerChannel({
  schemaId: schema, topic: "/a", messageEncoding: "cdr", metadata: new Map([["k", "v"]]) });
const b = await writer.registerChannel({
  schemaId: 0, topic: "/b", messageEncoding: "cdr", metadata: new Map() });
for (let i = 0; i < 50; i++) {
  await writer.addMessage({ channelId: i % 2 ? b : a, sequence: i, logTime: BigInt(1000 - 7 * i),
                            publishTime: BigInt(i), data: new Uint8Array([i, 255 - i, 0]) });
}
await writer.addAttachment({ name: "notes.txt", logTime: 5n, createTime: 1n,
                             mediaType: "text/plain", data: new TextEncoder().encode("hello") });
await writer.addMetadata({ name: "session", metadata: new Map([["operator", "test"]]) });
await writer.end();
writeFileSync(out, Buffer.concat(parts));
)JS";

TEST(McapNpmInterop, EarmagReaderAcceptsTheReferenceWriter) {
  if (!on_path("node") || !on_path("npm")) GTEST_SKIP() << "node and npm are not both on PATH";
  const std::string prefix = npm_prefix();
  ASSERT_FALSE(::testing::Test::HasFailure());

  ScratchDir dir("npm");
  const std::string script = dir.file("write_reference.mjs");
  std::ofstream(script) << kReferenceWriter;
  const std::string path = dir.file("reference.mcap");
  const CommandResult node =
      run_command("node " + shell_quote(script) + " " + shell_quote(path) + " " + shell_quote(prefix) + " 2>&1");
  ASSERT_EQ(node.exit_code, 0) << node.output;

  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->complete());
  EXPECT_EQ(r->header().library, "reference");
  ASSERT_EQ(r->message_count(), 50u);
  ASSERT_EQ(r->channels().size(), 2u);
  ASSERT_TRUE(r->statistics());
  EXPECT_EQ(r->statistics()->attachment_count, 1u);
  EXPECT_EQ(r->statistics()->metadata_count, 1u);
  EXPECT_GE(r->chunk_count(), 2u);
  const mcap::MessageCopies copies = earmag::testing::recorded_messages(*r);
  for (std::size_t i = 0; i < 50; ++i) {
    const MessageView& m = copies.views[i];
    EXPECT_EQ(m.sequence, i);
    EXPECT_EQ(m.log_time, 1000 - 7 * i);
    ASSERT_EQ(m.size, 3u);
    EXPECT_EQ(m.data[0], i);
    EXPECT_EQ(m.data[1], 255 - i);
  }
  const std::vector<MessageView> sorted = earmag::testing::recorded_messages_by_log_time(*r).views;
  EXPECT_EQ(sorted.front().sequence, 49u);
}

}  // namespace
}  // namespace earmag::mcap
