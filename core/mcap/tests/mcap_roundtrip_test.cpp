// Write/read round trips: what the writer puts in a file, the reader gives back
// exactly, in order, with a summary (Schemas, Channels, Statistics, ChunkIndexes,
// SummaryOffsets, Footer) that matches the data section byte for byte.
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <iterator>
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

using testing_support::copies;
using testing_support::ScratchDir;
using testing_support::slurp;

bool exists(const std::string& path) { return ::access(path.c_str(), F_OK) == 0; }


std::vector<std::uint8_t> payload(std::size_t i, std::size_t size) {
  std::vector<std::uint8_t> p(size);
  for (std::size_t j = 0; j < size; ++j)
    p[j] = static_cast<std::uint8_t>((i * 131u + j * 17u) ^ (j % 3 == 0 ? 0xFFu : 0x00u));
  return p;
}

struct Written {
  std::vector<Schema> schemas;
  std::vector<Channel> channels;
  std::vector<Message> messages;  // write order
};

// Two schemas, three channels (one without a schema), `count` messages round-robin
// over the channels, varied sizes (some empty), log times mostly increasing with ties
// and every 5th message earlier than its predecessor.
Written write_reference(Writer& w, std::size_t count) {
  Written out;
  const std::string idl_a = "module earmag { module msg { struct MagSample { double x; }; }; };";
  const std::string idl_b = "struct Fit { double bias[3]; };";
  auto a = w.add_schema("earmag::msg::MagSample", "omgidl", idl_a);
  auto b = w.add_schema("Fit", "omgidl", idl_b);
  EXPECT_TRUE(a && b);
  out.schemas.push_back({*a, "earmag::msg::MagSample", "omgidl", {idl_a.begin(), idl_a.end()}});
  out.schemas.push_back({*b, "Fit", "omgidl", {idl_b.begin(), idl_b.end()}});
  const std::map<std::string, std::string> md{{"device", "left"}, {"rate_hz", "100"}};
  auto c1 = w.add_channel(*a, "/earbud/left/mag", "cdr", md);
  auto c2 = w.add_channel(*b, "/earbud/left/fit", "cdr");
  auto c3 = w.add_channel(0, "/diagnostics", "cdr");
  EXPECT_TRUE(c1 && c2 && c3);
  out.channels.push_back({*c1, *a, "/earbud/left/mag", "cdr", md});
  out.channels.push_back({*c2, *b, "/earbud/left/fit", "cdr", {}});
  out.channels.push_back({*c3, 0, "/diagnostics", "cdr", {}});
  const std::uint16_t ids[3] = {*c1, *c2, *c3};
  for (std::size_t i = 0; i < count; ++i) {
    Message m;
    m.channel_id = ids[i % 3];
    m.sequence = static_cast<std::uint32_t>(i);
    m.log_time =
        1'700'000'000'000'000'000ull + (i / 2) * 1'000'000ull - (i % 5 == 4 ? 3'000'000ull : 0);
    m.publish_time = m.log_time - 250;
    m.data = payload(i, i % 7 == 0 ? 0 : 5 + (i * 13) % 40);
    EXPECT_TRUE(w.write_message(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data.data(),
                                m.data.size()));
    out.messages.push_back(std::move(m));
  }
  return out;
}

WriterOptions small_chunks(std::uint64_t size = 256) {
  WriterOptions o;
  o.chunk_size = size;
  return o;
}

TEST(Crc32, MatchesZlibCheckValue) {
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32(nullptr, 0), 0u);
  std::vector<std::uint8_t> bytes(1000);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::uint8_t>(i * 7);
  for (std::size_t split : {0, 1, 7, 8, 9, 500, 999, 1000}) {
    Crc32 c;
    c.update(bytes.data(), split);
    c.update(bytes.data() + split, bytes.size() - split);
    EXPECT_EQ(c.value(), crc32(bytes.data(), bytes.size())) << "split " << split;
  }
}

TEST(McapRoundtrip, MessagesSchemasChannelsComeBackExactly) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("session.mcap");
  Written written;
  {
    auto w = Writer::open(path, small_chunks());
    ASSERT_TRUE(w) << w.error().message;
    EXPECT_TRUE(exists(path + ".part"));
    EXPECT_FALSE(exists(path));
    written = write_reference(*w, 120);
    Status s = w->close();
    ASSERT_TRUE(s) << s.message();
  }
  EXPECT_TRUE(exists(path));
  EXPECT_FALSE(exists(path + ".part"));

  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->complete());
  EXPECT_EQ(r->header().library, "earmag-mcap");
  EXPECT_EQ(r->header().profile, "");

  ASSERT_EQ(r->schemas().size(), 2u);
  for (const Schema& s : written.schemas) EXPECT_EQ(r->schemas().at(s.id), s);
  ASSERT_EQ(r->channels().size(), 3u);
  for (const Channel& c : written.channels) EXPECT_EQ(r->channels().at(c.id), c);

  EXPECT_GT(r->chunk_count(), 5u) << "chunk_size 256 must split 120 messages";
  EXPECT_EQ(copies(earmag::testing::recorded_messages(*r).views), written.messages) << "file order is write order";

  std::vector<Message> by_time = written.messages;
  std::stable_sort(by_time.begin(), by_time.end(),
                   [](const Message& a, const Message& b) { return a.log_time < b.log_time; });
  EXPECT_EQ(copies(earmag::testing::recorded_messages_by_log_time(*r).views), by_time);
  ASSERT_NE(by_time, written.messages) << "the test data must actually be out of order";

  auto rec = read_all(path);
  ASSERT_TRUE(rec) << rec.error().message;
  EXPECT_EQ(rec->messages, written.messages);
  EXPECT_EQ(rec->sorted_by_log_time(), by_time);
  EXPECT_FALSE(rec->damage);
}

TEST(McapRoundtrip, StatisticsCountWhatWasWritten) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("stats.mcap");
  Written written;
  {
    auto w = Writer::open(path, small_chunks());
    ASSERT_TRUE(w);
    written = write_reference(*w, 100);
    ASSERT_TRUE(w->close());
  }
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->statistics());
  const Statistics& st = *r->statistics();
  EXPECT_EQ(st.message_count, 100u);
  EXPECT_EQ(st.schema_count, 2u);
  EXPECT_EQ(st.channel_count, 3u);
  EXPECT_EQ(st.chunk_count, r->chunk_count());
  EXPECT_EQ(st.attachment_count, 0u);
  EXPECT_EQ(st.metadata_count, 0u);
  std::uint64_t lo = UINT64_MAX, hi = 0;
  std::map<std::uint16_t, std::uint64_t> counts;
  for (const Message& m : written.messages) {
    lo = std::min(lo, m.log_time);
    hi = std::max(hi, m.log_time);
    ++counts[m.channel_id];
  }
  EXPECT_EQ(st.message_start_time, lo);
  EXPECT_EQ(st.message_end_time, hi);
  EXPECT_EQ(st.channel_message_counts, counts);
  EXPECT_EQ(r->message_counts(), counts);
}

// Walks the raw bytes: the layout must be exactly the documented one.
TEST(McapRoundtrip, FileLayoutAndSummaryMatchTheSpec) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("layout.mcap");
  {
    auto w = Writer::open(path, small_chunks(200));
    ASSERT_TRUE(w);
    write_reference(*w, 40);
    ASSERT_TRUE(w->close());
  }
  const std::vector<std::uint8_t> f = slurp(path);
  ASSERT_GT(f.size(), 2 * kMagicSize);
  ASSERT_EQ(0, std::memcmp(f.data(), kMagic, kMagicSize));
  ASSERT_EQ(0, std::memcmp(f.data() + f.size() - kMagicSize, kMagic, kMagicSize));

  struct Rec {
    std::uint8_t opcode;
    std::uint64_t pos, length;
  };
  std::vector<Rec> recs;
  for (std::uint64_t p = kMagicSize; p < f.size() - kMagicSize;) {
    ASSERT_LE(p + kRecordPrefixSize, f.size());
    const Rec rec{f[p], p, load_u64(f.data() + p + 1)};
    recs.push_back(rec);
    p += kRecordPrefixSize + rec.length;
  }
  // Magic, Header, 2 Schemas, 3 Channels, then Chunk + MessageIndex runs, DataEnd.
  std::string seq;
  for (const Rec& r : recs) seq += static_cast<char>('A' + r.opcode);
  const auto at = [&](Opcode o) { return static_cast<char>('A' + op(o)); };
  ASSERT_GE(seq.size(), 8u);
  const std::string prologue{at(Opcode::kHeader),  at(Opcode::kSchema),  at(Opcode::kSchema),
                             at(Opcode::kChannel), at(Opcode::kChannel), at(Opcode::kChannel)};
  EXPECT_EQ(seq.substr(0, 6), prologue);
  const std::size_t data_end = seq.find(at(Opcode::kDataEnd));
  ASSERT_NE(data_end, std::string::npos);
  for (std::size_t i = 6; i < data_end; ++i) {
    const char c = seq[i];
    ASSERT_TRUE(c == at(Opcode::kChunk) || c == at(Opcode::kMessageIndex)) << i;
    if (c == at(Opcode::kMessageIndex)) {
      EXPECT_TRUE(seq[i - 1] == at(Opcode::kChunk) || seq[i - 1] == at(Opcode::kMessageIndex));
    }
  }
  // Summary: Schemas, Channels, Statistics, ChunkIndexes, then SummaryOffsets, Footer.
  const std::size_t chunks =
      static_cast<std::size_t>(std::count(seq.begin(), seq.end(), at(Opcode::kChunk)));
  std::string summary = seq.substr(data_end + 1);
  std::string want = std::string(2, at(Opcode::kSchema)) + std::string(3, at(Opcode::kChannel)) +
                     at(Opcode::kStatistics) + std::string(chunks, at(Opcode::kChunkIndex)) +
                     std::string(4, at(Opcode::kSummaryOffset)) + at(Opcode::kFooter);
  EXPECT_EQ(summary, want);

  // Footer fields and CRCs, computed independently of the reader.
  const Rec& footer = recs.back();
  ASSERT_EQ(footer.length, kFooterContentSize);
  const Rec& de = recs[data_end];
  const std::uint64_t summary_start = load_u64(f.data() + footer.pos + 9);
  const std::uint64_t summary_offset_start = load_u64(f.data() + footer.pos + 17);
  EXPECT_EQ(summary_start, de.pos + kRecordPrefixSize + kDataEndContentSize);
  EXPECT_EQ(summary_offset_start, recs[recs.size() - 5].pos);
  EXPECT_EQ(load_u32(f.data() + footer.pos + 25),
            crc32(f.data() + summary_start, footer.pos + 25 - summary_start));
  EXPECT_EQ(load_u32(f.data() + de.pos + 9), crc32(f.data(), de.pos));

  // Every chunk's CRC, and the reader's view of the summary.
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->chunk_indexes().size(), chunks);
  std::size_t chunk_no = 0;
  for (const Rec& rec : recs) {
    if (rec.opcode != op(Opcode::kChunk)) continue;
    const ChunkIndex& ci = r->chunk_indexes()[chunk_no++];
    EXPECT_EQ(ci.chunk_start_offset, rec.pos);
    EXPECT_EQ(ci.chunk_length, kRecordPrefixSize + rec.length);
    EXPECT_EQ(ci.compression, "");
    EXPECT_EQ(ci.compressed_size, ci.uncompressed_size);
    auto chunk = decode_chunk(f.data() + rec.pos + 9, rec.length);
    ASSERT_TRUE(chunk);
    EXPECT_NE(chunk->uncompressed_crc, 0u);
    EXPECT_EQ(chunk->uncompressed_crc, crc32(chunk->records, chunk->records_size));
    EXPECT_FALSE(ci.message_index_offsets.empty());
    for (const auto& [channel, offset] : ci.message_index_offsets) {
      ASSERT_LT(offset, f.size());
      EXPECT_EQ(f[offset], op(Opcode::kMessageIndex));
      EXPECT_EQ(load_u16(f.data() + offset + 9), channel);
    }
  }
  ASSERT_EQ(r->summary_offsets().size(), 4u);
  const std::uint8_t groups[] = {op(Opcode::kSchema), op(Opcode::kChannel), op(Opcode::kStatistics),
                                 op(Opcode::kChunkIndex)};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r->summary_offsets()[i].group_opcode, groups[i]);
    EXPECT_EQ(f[r->summary_offsets()[i].group_start], groups[i]);
  }
  EXPECT_EQ(r->summary_offsets()[0].group_start, summary_start);
  ASSERT_TRUE(r->footer());
  EXPECT_EQ(r->footer()->summary_start, summary_start);
}

TEST(McapRoundtrip, DefaultChunkSizeKeepsSmallRecordingsInOneChunk) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("one_chunk.mcap");
  {
    auto w = Writer::open(path);
    ASSERT_TRUE(w);
    write_reference(*w, 1000);  // ~25 KB of records, far below 1 MiB
    ASSERT_TRUE(w->close());
  }
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->chunk_count(), 1u);
  EXPECT_EQ(r->message_count(), 1000u);
}

TEST(McapRoundtrip, MessageLargerThanChunkSizeIsWrittenWhole) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("big.mcap");
  const std::vector<std::uint8_t> big = payload(1, 5000);
  {
    auto w = Writer::open(path, small_chunks(1000));
    ASSERT_TRUE(w);
    auto ch = w->add_channel(0, "/big", "cdr");
    ASSERT_TRUE(ch);
    ASSERT_TRUE(w->write_message(*ch, 0, 10, 10, "ab", 2));
    ASSERT_TRUE(w->write_message(*ch, 1, 20, 20, big.data(), big.size()));
    ASSERT_TRUE(w->write_message(*ch, 2, 30, 30, "cd", 2));
    ASSERT_TRUE(w->close());
  }
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->message_count(), 3u);
  EXPECT_EQ(r->chunk_count(), 2u);  // [ab, big] reaches the target, then [cd]
  const MessageCopies copies = earmag::testing::recorded_messages(*r);
  const MessageView& m = copies.views[1];
  EXPECT_EQ(std::vector<std::uint8_t>(m.data, m.data + m.size), big);
}

TEST(McapRoundtrip, EmptyRecordingIsValid) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("empty.mcap");
  {
    auto w = Writer::open(path);
    ASSERT_TRUE(w);
    ASSERT_TRUE(w->close());
  }
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE((r->message_count() == 0));
  ASSERT_TRUE(r->statistics());
  EXPECT_EQ(r->statistics()->message_count, 0u);
  EXPECT_EQ(r->statistics()->message_start_time, 0u);
  EXPECT_EQ(r->chunk_count(), 0u);
}

TEST(McapRoundtrip, DestructorFinalisesAForgottenWriter) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("forgot.mcap");
  {
    auto w = Writer::open(path, small_chunks());
    ASSERT_TRUE(w);
    write_reference(*w, 30);
  }
  EXPECT_FALSE(exists(path + ".part"));
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->message_count(), 30u);
}

TEST(McapRoundtrip, MovedWriterKeepsRecordingAndMovedFromIsClosed) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("moved.mcap");
  const std::string other_path = dir.file("other.mcap");
  auto opened = Writer::open(path, small_chunks());
  ASSERT_TRUE(opened);
  Writer a = std::move(*opened);
  auto ch = a.add_channel(0, "/t", "cdr");
  ASSERT_TRUE(ch);
  ASSERT_TRUE(a.write_message(*ch, 0, 1, 1, "x", 1));
  Writer b(std::move(a));
  EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move): the point of the test
  EXPECT_FALSE(a.write_message(*ch, 1, 2, 2, "y", 1));
  EXPECT_FALSE(a.close());
  ASSERT_TRUE(b.write_message(*ch, 1, 2, 2, "y", 1));

  // Move-assigning over an open writer finalises the one overwritten.
  auto other = Writer::open(other_path);
  ASSERT_TRUE(other);
  b = std::move(*other);
  EXPECT_TRUE(exists(path));
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->message_count(), 2u);
  ASSERT_TRUE(b.close());
  EXPECT_TRUE(Reader::open(other_path));
}

TEST(McapRoundtrip, FlushChunkMakesTheRecordingRecoverableMidway) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("long.mcap");
  auto w = Writer::open(path);  // 1 MiB chunks: nothing is written without a flush
  ASSERT_TRUE(w);
  Written written = write_reference(*w, 50);
  ASSERT_TRUE(w->flush_chunk());
  ASSERT_TRUE(w->flush_chunk()) << "flushing an empty chunk is harmless";

  auto partial = read_all(w->part_path(), ReadOptions::recovering());
  ASSERT_TRUE(partial) << partial.error().message;
  EXPECT_EQ(partial->messages, written.messages);
  ASSERT_TRUE(partial->damage);
  EXPECT_NE(partial->damage->message.find("was not closed"), std::string::npos)
      << partial->damage->message;
  EXPECT_EQ(partial->channels.size(), 3u);
  EXPECT_FALSE(partial->statistics);
  EXPECT_FALSE(Reader::open(w->part_path())) << "strict reading rejects an unfinished file";

  ASSERT_TRUE(w->write_message(written.channels[0].id, 99, 5, 5, "z", 1));
  ASSERT_TRUE(w->close());
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->message_count(), 51u);
  EXPECT_EQ(r->chunk_count(), 2u);
}

TEST(McapRoundtrip, ReaderHintsAtAPartFileWhenTheFinalNameIsMissing) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("hint.mcap");
  auto w = Writer::open(path);
  ASSERT_TRUE(w);
  auto r = Reader::open(path);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("hint.mcap.part exists"), std::string::npos)
      << r.error().message;
  ASSERT_TRUE(w->close());
}

TEST(McapRoundtrip, RefusesToOverwriteAnInterruptedRecording) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("busy.mcap");
  auto first = Writer::open(path);
  ASSERT_TRUE(first);
  auto second = Writer::open(path);
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("busy.mcap.part: already exists"), std::string::npos)
      << second.error().message;
  ASSERT_TRUE(first->close());
  EXPECT_TRUE(Writer::open(path)) << "a finished file may be replaced";
}

TEST(McapRoundtrip, ApiMisuseIsReportedNotFatal) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("misuse.mcap");
  auto w = Writer::open(path);
  ASSERT_TRUE(w);
  auto bad_channel = w->add_channel(42, "/t", "cdr");
  ASSERT_FALSE(bad_channel);
  EXPECT_NE(bad_channel.error().message.find("unknown schema id 42"), std::string::npos);
  Status bad_message = w->write_message(7, 0, 0, 0, "x", 1);
  ASSERT_FALSE(bad_message);
  EXPECT_NE(bad_message.message().find("unknown channel id 7"), std::string::npos);
  ASSERT_TRUE(w->close());
  EXPECT_FALSE(w->close());
  EXPECT_FALSE(w->add_schema("s", "omgidl", std::string("x")));
  EXPECT_FALSE(Writer::open(dir.file("no/such/dir/x.mcap")));
  WriterOptions zero;
  zero.chunk_size = 0;
  EXPECT_FALSE(Writer::open(dir.file("zero.mcap"), zero));
}

// Write failures (here EFBIG from RLIMIT_FSIZE, which behaves like a full disk) come
// back as a Status naming the file, close the writer, and leave a .part that recovers
// to the last complete chunk.
TEST(McapRoundtrip, WriteFailureIsReportedWithThePathAndLeavesARecoverablePart) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("full.mcap");
  struct sigaction ignore {
  }, old{};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(0, ::sigaction(SIGXFSZ, &ignore, &old));
  rlimit saved{};
  ASSERT_EQ(0, ::getrlimit(RLIMIT_FSIZE, &saved));

  auto w = Writer::open(path, small_chunks(300));
  ASSERT_TRUE(w);
  auto ch = w->add_channel(0, "/t", "cdr");
  ASSERT_TRUE(ch);
  rlimit small = saved;
  small.rlim_cur = 4000;
  ASSERT_EQ(0, ::setrlimit(RLIMIT_FSIZE, &small));
  Status failure;
  std::size_t written = 0;
  const std::vector<std::uint8_t> data = payload(3, 50);
  for (std::uint32_t i = 0; i < 1000 && failure.ok(); ++i) {
    failure = w->write_message(*ch, i, i, i, data.data(), data.size());
    if (failure.ok()) ++written;
  }
  ASSERT_EQ(0, ::setrlimit(RLIMIT_FSIZE, &saved));
  ASSERT_EQ(0, ::sigaction(SIGXFSZ, &old, nullptr));

  ASSERT_FALSE(failure.ok()) << "the size limit must have been hit";
  EXPECT_NE(failure.message().find(path + ".part: write failed at byte"), std::string::npos)
      << failure.message();
  EXPECT_NE(failure.message().find("File too large"), std::string::npos) << failure.message();
  EXPECT_FALSE(w->is_open());
  EXPECT_FALSE(w->close());
  EXPECT_FALSE(exists(path));

  auto rec = read_all(path + ".part", ReadOptions::recovering());
  ASSERT_TRUE(rec) << rec.error().message;
  ASSERT_TRUE(rec->damage);
  EXPECT_GT(rec->messages.size(), 0u);
  EXPECT_LE(rec->messages.size(), written);
  for (std::size_t i = 0; i < rec->messages.size(); ++i) {
    EXPECT_EQ(rec->messages[i].sequence, i);
    EXPECT_EQ(rec->messages[i].data, data);
  }
}

TEST(McapRoundtrip, CloseFailureKeepsThePartAndTheFinalNameUntouched) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("late.mcap");
  struct sigaction ignore {
  }, old{};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(0, ::sigaction(SIGXFSZ, &ignore, &old));
  rlimit saved{};
  ASSERT_EQ(0, ::getrlimit(RLIMIT_FSIZE, &saved));

  auto w = Writer::open(path, small_chunks(200));
  ASSERT_TRUE(w);
  Written written = write_reference(*w, 60);
  ASSERT_TRUE(w->flush_chunk());
  rlimit small = saved;
  small.rlim_cur = w->bytes_written() + 20;  // room for DataEnd, not for the summary
  ASSERT_EQ(0, ::setrlimit(RLIMIT_FSIZE, &small));
  Status s = w->close();
  ASSERT_EQ(0, ::setrlimit(RLIMIT_FSIZE, &saved));
  ASSERT_EQ(0, ::sigaction(SIGXFSZ, &old, nullptr));

  ASSERT_FALSE(s);
  EXPECT_NE(s.message().find("late.mcap.part"), std::string::npos) << s.message();
  EXPECT_FALSE(exists(path));
  auto rec = read_all(path + ".part", ReadOptions::recovering());
  ASSERT_TRUE(rec) << rec.error().message;
  EXPECT_EQ(rec->messages, written.messages);
  ASSERT_TRUE(rec->damage);
}

TEST(McapRoundtrip, ReadsFromMemoryAndIdentifiesTheBufferByName) {
  ScratchDir dir("roundtrip");
  const std::string path = dir.file("mem.mcap");
  Written written;
  {
    auto w = Writer::open(path, small_chunks());
    ASSERT_TRUE(w);
    written = write_reference(*w, 20);
    ASSERT_TRUE(w->close());
  }
  auto rec = read_all(slurp(path), "buffer");
  ASSERT_TRUE(rec) << rec.error().message;
  EXPECT_EQ(rec->messages, written.messages);
  auto bad = Reader::from_memory({1, 2, 3}, "buffer");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "buffer: not an MCAP file (bad magic at byte 0)");
}

// Unknown opcodes are skipped wherever they appear, as the specification requires;
// records may also carry trailing fields from a later revision.
TEST(McapRoundtrip, UnknownRecordsAndExtraFieldsAreSkipped) {
  std::vector<std::uint8_t> f;
  encode_magic(f);
  encode_header({"", "hand-made"}, f);
  auto unknown = [](std::uint8_t opcode, std::vector<std::uint8_t>& out) {
    Encoder e(out);
    e.u8(opcode);
    e.u64(3);
    e.raw("abc", 3);
  };
  unknown(0x80, f);
  {
    // Channel with one extra trailing field.
    Encoder e(f);
    const std::size_t len = e.begin_record(Opcode::kChannel);
    e.u16(1);
    e.u16(0);
    e.string("/t");
    e.string("cdr");
    e.string_map({});
    e.u32(0xDEADBEEF);
    e.end_record(len);
  }
  std::vector<std::uint8_t> records;
  unknown(0x20, records);
  const std::uint8_t body[] = {9, 8, 7};
  encode_message(MessageView{1, 5, 100, 101, body, sizeof body}, records);
  Chunk c;
  c.message_start_time = c.message_end_time = 100;
  c.uncompressed_size = c.records_size = records.size();
  c.uncompressed_crc = crc32(records.data(), records.size());
  c.records = records.data();
  encode_chunk(c, f);
  unknown(0xFF, f);
  encode_data_end({crc32(f.data(), f.size())}, f);
  const std::uint64_t summary_start = f.size();
  unknown(0x7F, f);
  encode_footer({summary_start, 0, 0}, f);
  encode_magic(f);

  auto r = Reader::from_memory(f, "hand.mcap");
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->message_count(), 1u);
  const MessageCopies copies = earmag::testing::recorded_messages(*r);
  EXPECT_EQ(copies.views[0].sequence, 5u);
  EXPECT_EQ(std::vector<std::uint8_t>(copies.views[0].data, copies.views[0].data + 3),
            std::vector<std::uint8_t>(body, body + 3));
  EXPECT_EQ(r->channels().at(1).topic, "/t");
  EXPECT_FALSE(r->statistics());
}

}  // namespace
}  // namespace earmag::mcap
