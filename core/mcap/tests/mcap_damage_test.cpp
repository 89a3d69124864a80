// Damaged recordings: truncation at every byte offset, byte flips everywhere, absurd
// length fields and a recorder killed mid-recording. The reader must never crash or
// allocate wildly, must name the file and the byte offset of the problem, and in
// recovery mode must return exactly the messages of the complete, CRC-valid chunks
// before the damage: always a prefix of what was written.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "mcap/crc32.h"
#include "support/recorded_messages.h"
#include "mcap/mcap_format.h"
#include "mcap_test_support.h"
#include "mcap/mcap_reader.h"
#include "mcap/mcap_writer.h"

namespace earmag::mcap {
namespace {

using testing_support::ScratchDir;
using testing_support::slurp;


bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// A small recording with several chunks, and where each message's chunk ends.
struct Sample {
  std::vector<std::uint8_t> bytes;
  std::vector<Message> messages;         // file order
  std::vector<std::uint64_t> chunk_end;  // per message: end offset of its Chunk record
  std::vector<ChunkIndex> chunks;
};

Sample make_sample(const ScratchDir& dir, std::size_t count = 36, std::uint64_t chunk_size = 160) {
  const std::string path = dir.file("sample.mcap");
  WriterOptions o;
  o.chunk_size = chunk_size;
  {
    auto w = Writer::open(path, o);
    EXPECT_TRUE(w) << w.error().message;
    auto s =
        w->add_schema("earmag::msg::MagSample", "omgidl", std::string("struct M { double x; };"));
    auto c1 = w->add_channel(*s, "/mag", "cdr", {{"side", "left"}});
    auto c2 = w->add_channel(0, "/diag", "cdr");
    for (std::uint32_t i = 0; i < count; ++i) {
      std::vector<std::uint8_t> data(3 + i % 11);
      for (std::size_t j = 0; j < data.size(); ++j) data[j] = static_cast<std::uint8_t>(i * 31 + j);
      EXPECT_TRUE(w->write_message(i % 3 == 0 ? *c2 : *c1, i, 1000 + i, 1000 + i, data.data(),
                                   data.size()));
    }
    EXPECT_TRUE(w->close());
  }
  Sample s;
  s.bytes = slurp(path);
  auto r = Reader::from_memory(s.bytes, "sample.mcap");
  EXPECT_TRUE(r) << r.error().message;
  s.chunks = r->chunk_indexes();
  for (const MessageView& m : earmag::testing::recorded_messages(*r).views) s.messages.push_back(Message::copy_of(m));
  // Messages are laid out in file order, chunk after chunk, so each chunk's message
  // count (the entries of its MessageIndex records) says which messages it holds.
  std::size_t next = 0;
  for (const ChunkIndex& ci : s.chunks) {
    std::size_t in_chunk = 0;
    for (const auto& [channel, offset] : ci.message_index_offsets) {
      const std::uint32_t bytes = load_u32(s.bytes.data() + offset + kRecordPrefixSize + 2);
      in_chunk += bytes / 16;
    }
    for (std::size_t k = 0; k < in_chunk; ++k)
      s.chunk_end.push_back(ci.chunk_start_offset + ci.chunk_length);
    next += in_chunk;
  }
  EXPECT_EQ(next, s.messages.size());
  EXPECT_GE(s.chunks.size(), 4u);
  return s;
}

// Asserts `got` is the first got.size() messages of `want`.
void expect_prefix(const std::vector<MessageView>& got, const std::vector<Message>& want,
                   const std::string& context) {
  ASSERT_LE(got.size(), want.size()) << context;
  for (std::size_t i = 0; i < got.size(); ++i)
    ASSERT_EQ(Message::copy_of(got[i]), want[i]) << context << ", message " << i;
}

TEST(McapDamage, IntactSampleIsComplete) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  auto r = Reader::from_memory(s.bytes, "sample.mcap");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->complete());
  EXPECT_EQ(r->message_count(), 36u);
}

// Cut the file after every possible byte count: recovery keeps exactly the messages
// of the chunks that end within the cut; strict reading fails with an offset.
TEST(McapDamage, TruncationAtEveryOffsetRecoversEveryCompleteChunk) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  for (std::size_t cut = 0; cut < s.bytes.size(); ++cut) {
    const std::vector<std::uint8_t> prefix(s.bytes.begin(), s.bytes.begin() + cut);
    const std::string ctx = "cut at " + std::to_string(cut);

    auto strict = Reader::from_memory(prefix, "rec.mcap");
    ASSERT_FALSE(strict) << ctx;
    EXPECT_EQ(strict.error().message.rfind("rec.mcap: ", 0), 0u) << strict.error().message;
    EXPECT_TRUE(contains(strict.error().message, "at byte ")) << strict.error().message;

    auto r = Reader::from_memory(prefix, "rec.mcap", ReadOptions::recovering());
    ASSERT_TRUE(r) << ctx << ": " << r.error().message;
    ASSERT_TRUE(r->damage()) << ctx;
    EXPECT_EQ(r->damage()->message, strict.error().message) << ctx;
    std::size_t expected = 0;
    while (expected < s.messages.size() && s.chunk_end[expected] <= cut) ++expected;
    ASSERT_EQ(r->message_count(), expected) << ctx << ": " << r->damage()->message;
    expect_prefix(earmag::testing::recorded_messages(*r).views, s.messages, ctx);
    EXPECT_FALSE(r->statistics()) << ctx << ": an unvalidated summary is not exposed";
  }
}

TEST(McapDamage, TruncationMessagesNameTheRecordAndTheBytesLeft) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  const ChunkIndex& first = s.chunks.front();
  const std::size_t cut = first.chunk_start_offset + 100;
  auto r = Reader::from_memory({s.bytes.begin(), s.bytes.begin() + cut}, "recording.mcap");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "recording.mcap: truncated record at byte " +
                                   std::to_string(first.chunk_start_offset) +
                                   " (opcode 0x06 Chunk, needs " +
                                   std::to_string(first.chunk_length) + " bytes, 100 left)");

  auto bare = Reader::from_memory({s.bytes.begin(), s.bytes.begin() + 5}, "recording.mcap");
  ASSERT_FALSE(bare);
  EXPECT_EQ(bare.error().message,
            "recording.mcap: truncated in the leading magic at byte 5 (file is 5 bytes)");

  const std::size_t at_boundary =
      first.chunk_start_offset + first.chunk_length + first.message_index_length;
  auto clean_cut = Reader::from_memory({s.bytes.begin(), s.bytes.begin() + at_boundary},
                                       "recording.mcap", ReadOptions::recovering());
  ASSERT_TRUE(clean_cut);
  ASSERT_TRUE(clean_cut->damage());
  EXPECT_EQ(clean_cut->damage()->message,
            "recording.mcap: file ends at byte " + std::to_string(at_boundary) +
                " without DataEnd, summary and Footer (the recording was not closed)");
}

// Every single-byte change anywhere in the file is detected (the CRCs and structural
// checks together cover every byte), and recovery still yields a prefix.
TEST(McapDamage, EverySingleByteFlipIsDetectedAndRecoveryIsAPrefix) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  for (std::uint8_t mask : {0x01, 0x80, 0xFF, 0x5A}) {
    for (std::size_t pos = 0; pos < s.bytes.size(); ++pos) {
      std::vector<std::uint8_t> bad = s.bytes;
      bad[pos] ^= mask;
      const std::string ctx = "byte " + std::to_string(pos) + " ^ " + std::to_string(mask);
      auto strict = Reader::from_memory(bad, "flip.mcap");
      ASSERT_FALSE(strict) << ctx << " went unnoticed";
      EXPECT_TRUE(contains(strict.error().message, "at byte ")) << strict.error().message;

      auto r = Reader::from_memory(bad, "flip.mcap", ReadOptions::recovering());
      if (!r) {
        // Only bytes that are no MCAP file at all are refused outright.
        EXPECT_LT(pos, kMagicSize) << ctx << ": " << r.error().message;
        continue;
      }
      ASSERT_TRUE(r->damage()) << ctx;
      expect_prefix(earmag::testing::recorded_messages(*r).views, s.messages, ctx);
      // Damage after the last chunk loses nothing.
      const ChunkIndex& last = s.chunks.back();
      if (pos >= last.chunk_start_offset + last.chunk_length + last.message_index_length) {
        EXPECT_EQ(r->message_count(), s.messages.size()) << ctx;
      }
    }
  }
}

TEST(McapDamage, RandomMultiByteCorruptionNeverCrashesAndRecoversAPrefix) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir, 60, 200);
  std::mt19937 rng(20240611);
  std::uniform_int_distribution<std::size_t> where(0, s.bytes.size() - 1);
  std::uniform_int_distribution<int> value(0, 255), how_many(2, 8);
  for (int iteration = 0; iteration < 3000; ++iteration) {
    std::vector<std::uint8_t> bad = s.bytes;
    const int n = how_many(rng);
    for (int k = 0; k < n; ++k) bad[where(rng)] = static_cast<std::uint8_t>(value(rng));
    if (iteration % 3 == 0) bad.resize(where(rng));  // and sometimes cut as well
    const std::string ctx = "iteration " + std::to_string(iteration);
    auto r = Reader::from_memory(bad, "random.mcap", ReadOptions::recovering());
    if (!r) {
      EXPECT_TRUE(contains(r.error().message, "not an MCAP file")) << r.error().message;
      continue;
    }
    if (bad != s.bytes) {
      ASSERT_TRUE(r->damage()) << ctx;
      EXPECT_TRUE(contains(r->damage()->message, "at byte ")) << r->damage()->message;
    }
    expect_prefix(earmag::testing::recorded_messages(*r).views, s.messages, ctx);
  }
}

// Lengths near 2^64 or 2^32 must be refused by bounds checks before any allocation.
TEST(McapDamage, AbsurdLengthsAreRefusedWithoutAllocating) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  const std::uint64_t chunk = s.chunks.front().chunk_start_offset;
  {
    std::vector<std::uint8_t> bad = s.bytes;
    for (int i = 0; i < 8; ++i) bad[chunk + 1 + i] = 0xFF;  // record length
    auto r = Reader::from_memory(bad, "huge.mcap");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message,
              "huge.mcap: truncated record at byte " + std::to_string(chunk) +
                  " (opcode 0x06 Chunk, needs more than 18446744073709551615 bytes, " +
                  std::to_string(s.bytes.size() - chunk) + " left)");
  }
  {
    // The Chunk's own records length (after 8+8+8+4 and the 4+0 compression string).
    std::vector<std::uint8_t> bad = s.bytes;
    const std::uint64_t records_len = chunk + kRecordPrefixSize + 8 + 8 + 8 + 4 + 4;
    for (int i = 0; i < 8; ++i) bad[records_len + i] = 0xFF;
    auto r = Reader::from_memory(bad, "huge.mcap");
    ASSERT_FALSE(r);
    EXPECT_TRUE(contains(r.error().message, "bad Chunk record at byte " + std::to_string(chunk) +
                                                ": field 'records': needs 18446744073709551615"))
        << r.error().message;
  }
  {
    // A Channel topic claiming 4 GiB. The first Channel follows magic, Header, Schema.
    std::vector<std::uint8_t> bad = s.bytes;
    std::uint64_t p = kMagicSize;
    while (bad[p] != op(Opcode::kChannel)) p += kRecordPrefixSize + load_u64(bad.data() + p + 1);
    const std::uint64_t topic_len = p + kRecordPrefixSize + 2 + 2;
    for (int i = 0; i < 4; ++i) bad[topic_len + i] = 0xFF;
    auto r = Reader::from_memory(bad, "huge.mcap", ReadOptions::recovering());
    ASSERT_TRUE(r);
    ASSERT_TRUE(r->damage());
    EXPECT_TRUE(contains(r->damage()->message, "bad Channel record at byte " + std::to_string(p) +
                                                   ": field 'topic': needs 4294967295 bytes"))
        << r->damage()->message;
    EXPECT_TRUE((r->message_count() == 0));
  }
}

TEST(McapDamage, CrcFailuresAreReportedWithBothValues) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  const ChunkIndex& second = s.chunks[1];
  {
    std::vector<std::uint8_t> bad = s.bytes;
    bad[second.chunk_start_offset + second.chunk_length - 1] ^= 0x10;  // last payload byte
    auto r = Reader::from_memory(bad, "crc.mcap", ReadOptions::recovering());
    ASSERT_TRUE(r);
    ASSERT_TRUE(r->damage());
    EXPECT_TRUE(contains(r->damage()->message, "crc.mcap: Chunk at byte " +
                                                   std::to_string(second.chunk_start_offset) +
                                                   ": CRC mismatch (stored 0x"))
        << r->damage()->message;
    std::size_t in_first = 0;
    while (s.chunk_end[in_first] <= s.chunks[0].chunk_start_offset + s.chunks[0].chunk_length)
      ++in_first;
    EXPECT_EQ(r->message_count(), in_first) << "only the first chunk survives";
  }
  {
    // Schema name changed: no chunk CRC covers it, the data section CRC does.
    std::vector<std::uint8_t> bad = s.bytes;
    const std::size_t name = kMagicSize + kRecordPrefixSize +
                             load_u64(s.bytes.data() + kMagicSize + 1) + kRecordPrefixSize + 2 + 4;
    ASSERT_EQ(bad[name], 'e');
    bad[name] = 'E';
    auto r = Reader::from_memory(bad, "crc.mcap");
    ASSERT_FALSE(r);
    EXPECT_TRUE(contains(r.error().message, "crc.mcap: data section CRC mismatch at byte "))
        << r.error().message;
  }
  {
    std::vector<std::uint8_t> bad = s.bytes;
    // The Footer record is 9 + 20 bytes; the byte before it ends the last SummaryOffset.
    bad[bad.size() - kMagicSize - kRecordPrefixSize - kFooterContentSize - 1] ^= 0x01;
    auto r = Reader::from_memory(bad, "crc.mcap");
    ASSERT_FALSE(r);
    EXPECT_TRUE(contains(r.error().message, "crc.mcap: summary CRC mismatch at byte "))
        << r.error().message;
  }
}

// A recorder killed without closing (no destructor runs) leaves a .part holding every
// chunk it had written; the reader recovers them all.
TEST(McapDamage, KilledRecorderLeavesARecoverablePart) {
  ScratchDir dir("damage");
  const std::string path = dir.file("killed.mcap");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    WriterOptions o;
    o.chunk_size = 256;
    auto w = Writer::open(path, o);
    if (!w) ::_exit(2);
    auto ch = w->add_channel(0, "/mag", "cdr");
    for (std::uint32_t i = 0; i < 100; ++i) {
      const std::uint8_t data[4] = {static_cast<std::uint8_t>(i), 1, 2, 3};
      if (!w->write_message(*ch, i, i, i, data, sizeof data)) ::_exit(3);
      if (i == 79 && !w->flush_chunk()) ::_exit(4);
    }
    ::_exit(0);  // dies with 20 messages still in memory
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);

  ASSERT_FALSE(Reader::open(path));
  auto rec = read_all(path + ".part", ReadOptions::recovering());
  ASSERT_TRUE(rec) << rec.error().message;
  ASSERT_TRUE(rec->damage);
  EXPECT_TRUE(contains(rec->damage->message, "killed.mcap.part: ")) << rec->damage->message;
  EXPECT_TRUE(contains(rec->damage->message, "the recording was not closed"))
      << rec->damage->message;
  ASSERT_GE(rec->messages.size(), 80u);
  EXPECT_LT(rec->messages.size(), 100u);
  for (std::size_t i = 0; i < rec->messages.size(); ++i) EXPECT_EQ(rec->messages[i].sequence, i);
  EXPECT_EQ(rec->channels.at(1).topic, "/mag");

  auto again = Writer::open(path);
  ASSERT_FALSE(again) << "a new recording must not destroy the interrupted one";
}

TEST(McapDamage, StructuralProblemsAreNamed) {
  ScratchDir dir("damage");
  Sample s = make_sample(dir);
  {
    std::vector<std::uint8_t> bad = s.bytes;
    bad[kMagicSize] = op(Opcode::kSchema);  // Header opcode replaced
    auto r = Reader::from_memory(bad, "x.mcap");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message,
              "x.mcap: first record at byte 8 is opcode 0x03 Schema, expected 0x01 Header");
  }
  {
    std::vector<std::uint8_t> bad = s.bytes;
    bad.push_back(0);
    auto r = Reader::from_memory(bad, "x.mcap");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message, "x.mcap: 1 unexpected bytes after the closing magic at byte " +
                                     std::to_string(s.bytes.size()));
  }
  {
    std::vector<std::uint8_t> bad = s.bytes;
    bad[s.chunks[0].chunk_start_offset] = 0;
    auto r = Reader::from_memory(bad, "x.mcap");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message, "x.mcap: invalid opcode 0x00 at byte " +
                                     std::to_string(s.chunks[0].chunk_start_offset));
  }
  {
    auto r =
        Reader::from_memory(std::vector<std::uint8_t>(), "empty.mcap", ReadOptions::recovering());
    ASSERT_TRUE(r);
    EXPECT_TRUE((r->message_count() == 0));
    ASSERT_TRUE(r->damage());
    EXPECT_EQ(r->damage()->message,
              "empty.mcap: truncated in the leading magic at byte 0 (file is 0 bytes)");
  }
  {
    auto r = Reader::from_memory({'P', 'K', 3, 4, 0, 0, 0, 0, 0, 0}, "zip.mcap",
                                 ReadOptions::recovering());
    ASSERT_FALSE(r) << "recovery does not pretend a foreign file is a damaged recording";
    EXPECT_EQ(r.error().message, "zip.mcap: not an MCAP file (bad magic at byte 0)");
  }
}

// A recording is a regular file: a device or a FIFO is refused at once (one
// would never end, the other would block the open), and a file of any size
// that does not start like one is refused after its first bytes.
TEST(McapInput, DevicesAndFifosAreRefusedAtOnce) {
  auto z = Reader::open("/dev/zero");
  ASSERT_FALSE(z);
  EXPECT_EQ(z.error().message, "/dev/zero: not a regular file (a device): a recording is an MCAP file");
  ScratchDir dir("input");
  const std::string fifo = dir.file("in.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  auto f = Reader::open(fifo);  // no writer: a blocking open would wait forever
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().message, fifo + ": not a regular file (a FIFO): a recording is an MCAP file");
  auto d = Reader::open(dir.file(""));
  ASSERT_FALSE(d);
  EXPECT_TRUE(contains(d.error().message, "not a regular file (a directory)")) << d.error().message;
}

TEST(McapInput, JunkOfAnySizeIsRefusedAfterItsFirstBytes) {
  ScratchDir dir("input");
  const std::string junk = dir.file("junk.mcap");
  {
    std::ofstream out(junk, std::ios::binary);
    out << "not a recording";
  }
  // Sparse: 64 GiB of zeros behind the text, on disk as nothing. Read whole,
  // it would exhaust the memory; it is refused on its first bytes.
  ASSERT_EQ(::truncate(junk.c_str(), off_t{64} << 30), 0);
  auto r = Reader::open(junk);
  ASSERT_FALSE(r);
  EXPECT_TRUE(contains(r.error().message, "not an MCAP file (bad magic at byte 0)")) << r.error().message;
}

}  // namespace
}  // namespace earmag::mcap
