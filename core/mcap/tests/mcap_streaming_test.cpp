// Reading a recording in pieces (issue 15, item 7): a file read in blocks of any
// size gives exactly what the in-memory image gives, log-time order is the stable
// sort of every message however the chunks overlap, and a file that changes after
// it was opened, or holds a record too large to hold, is an Error, never a crash.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "mcap/mcap_format.h"
#include "mcap/mcap_reader.h"
#include "mcap/mcap_writer.h"
#include "mcap_test_support.h"
#include "support/recorded_messages.h"

namespace earmag::mcap {
namespace {

using testing_support::ScratchDir;
using testing_support::slurp;

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::vector<Message> owned(const MessageCopies& c) { return testing_support::copies(c.views); }

// Rewrites one byte of a file in place (as another process might, after open()).
void overwrite_byte(const std::string& path, std::uint64_t offset, std::uint8_t value) {
  const int fd = ::open(path.c_str(), O_WRONLY);
  ASSERT_GE(fd, 0) << path;
  ASSERT_EQ(::pwrite(fd, &value, 1, static_cast<off_t>(offset)), 1);
  ::close(fd);
}

// `count` messages on two channels in chunks of about `chunk_size` bytes, their
// log times drawn at random from [0, spread) so that chunks overlap and times tie.
std::vector<Message> write_shuffled(const std::string& path, std::size_t count, std::uint64_t spread,
                                    std::uint64_t chunk_size, unsigned seed) {
  WriterOptions o;
  o.chunk_size = chunk_size;
  auto w = Writer::open(path, o);
  EXPECT_TRUE(w) << w.error().message;
  auto a = w->add_channel(0, "/a", "cdr");
  auto b = w->add_channel(0, "/b", "cdr");
  std::mt19937 rng(seed);
  std::vector<Message> written;
  for (std::size_t i = 0; i < count; ++i) {
    std::vector<std::uint8_t> data(1 + rng() % 40);
    for (auto& byte : data) byte = static_cast<std::uint8_t>(rng());
    const std::uint64_t t = 1000 + rng() % spread;
    const std::uint16_t channel = i % 3 == 0 ? *b : *a;
    EXPECT_TRUE(w->write_message(channel, static_cast<std::uint32_t>(i), t, t, data.data(), data.size()));
    written.push_back(Message{channel, static_cast<std::uint32_t>(i), t, t, data});
  }
  EXPECT_TRUE(w->close());
  return written;
}

std::vector<Message> stable_by_time(std::vector<Message> m) {
  std::stable_sort(m.begin(), m.end(), [](const Message& x, const Message& y) { return x.log_time < y.log_time; });
  return m;
}

TEST(McapStreaming, AFileReadInBlocksOfAnySizeGivesWhatTheImageGives) {
  ScratchDir dir("stream");
  const std::string path = dir.file("blocks.mcap");
  const std::vector<Message> written = write_shuffled(path, 400, 5000, 300, 1);
  auto image = Reader::from_memory(slurp(path), "blocks.mcap");
  ASSERT_TRUE(image) << image.error().message;
  ASSERT_GT(image->chunk_count(), 20u);
  for (std::uint64_t block : {1u, 2u, 7u, 9u, 64u, 301u, 4096u, 1u << 20}) {
    ReadOptions o;
    o.read_block_bytes = block;
    auto r = Reader::open(path, o);
    ASSERT_TRUE(r) << "block " << block << ": " << r.error().message;
    EXPECT_TRUE(r->complete());
    EXPECT_EQ(r->chunk_count(), image->chunk_count());
    EXPECT_EQ(r->message_count(), written.size());
    EXPECT_EQ(r->message_counts(), image->message_counts());
    EXPECT_EQ(r->chunk_indexes().size(), image->chunk_indexes().size());
    EXPECT_EQ(owned(earmag::testing::recorded_messages(*r)), written) << "block " << block;
    EXPECT_EQ(owned(earmag::testing::recorded_messages_by_log_time(*r)), stable_by_time(written)) << "block " << block;
  }
}

TEST(McapStreaming, LogTimeOrderIsTheStableSortHoweverChunksOverlap) {
  ScratchDir dir("stream");
  // From every chunk overlapping every other (spread wide, small chunks) to
  // chunks in time order with ties (spread narrow).
  for (std::uint64_t spread : {3u, 50u, 100000u}) {
    for (unsigned seed : {2u, 3u, 4u}) {
      const std::string path = dir.file("overlap.mcap");
      const std::vector<Message> written = write_shuffled(path, 600, spread, 200, seed);
      auto r = Reader::open(path);
      ASSERT_TRUE(r) << r.error().message;
      EXPECT_EQ(owned(earmag::testing::recorded_messages_by_log_time(*r)), stable_by_time(written))
          << "spread " << spread << ", seed " << seed;
      const std::optional<Reader::TimeRange> span = r->log_time_range();
      ASSERT_TRUE(span);
      EXPECT_EQ(span->first, stable_by_time(written).front().log_time);
      EXPECT_EQ(span->last, stable_by_time(written).back().log_time);
    }
  }
}

TEST(McapStreaming, AVisitorThatReturnsFalseStopsTheRead) {
  ScratchDir dir("stream");
  const std::string path = dir.file("stop.mcap");
  write_shuffled(path, 200, 1000, 256, 5);
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  for (auto order : {Reader::Order::kFile, Reader::Order::kLogTime}) {
    int seen = 0;
    const Status s = r->for_each(order, [&](const MessageView&) { return ++seen < 17; });
    EXPECT_TRUE(s) << s.message();
    EXPECT_EQ(seen, 17);
  }
}

TEST(McapStreaming, AFileTruncatedAfterOpenIsAnErrorNamingTheOffset) {
  ScratchDir dir("stream");
  const std::string path = dir.file("cut.mcap");
  const std::vector<Message> written = write_shuffled(path, 300, 100000, 256, 6);
  const std::uint64_t size = slurp(path).size();
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(::truncate(path.c_str(), static_cast<off_t>(size / 2)), 0);
  for (auto order : {Reader::Order::kFile, Reader::Order::kLogTime}) {
    std::size_t seen = 0;
    const Status s = r->for_each(order, [&](const MessageView&) { return ++seen, true; });
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), path + ": the file ends at byte ")) << s.message();
    EXPECT_TRUE(contains(s.message(), "truncated while being read")) << s.message();
    EXPECT_LT(seen, written.size());
  }
  auto copied = read_all(path);  // reopened: the cut file is damaged, not changed
  ASSERT_FALSE(copied);
}

TEST(McapStreaming, AChunkChangedAfterOpenIsAnErrorNotOtherData) {
  ScratchDir dir("stream");
  const std::string path = dir.file("changed.mcap");
  write_shuffled(path, 100, 1000, 512, 7);
  auto r = Reader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_FALSE(r->chunk_indexes().empty());
  // A byte in the middle of the first chunk's records.
  const ChunkIndex& first = r->chunk_indexes().front();
  overwrite_byte(path, first.chunk_start_offset + first.chunk_length / 2, 0xA5);
  const Status s = r->for_each(Reader::Order::kFile, [](const MessageView&) { return true; });
  ASSERT_FALSE(s);
  EXPECT_TRUE(contains(s.message(), "changed while being read")) << s.message();
  EXPECT_TRUE(contains(s.message(), "at byte " + std::to_string(first.chunk_start_offset))) << s.message();
}

// A sparse file: a Header, then a record that claims 1.5 GiB, which the file has
// (as a hole). A known record that size is refused, not held; an unknown one is
// skipped unread, as the specification says (the parse then finds the file
// ends without a DataEnd, past the hole).
TEST(McapStreaming, AKnownRecordLargerThanTheReaderHoldsIsRefusedAnUnknownOneSkipped) {
  ScratchDir dir("stream");
  const std::uint64_t huge = (std::uint64_t{3} << 29);  // 1.5 GiB
  for (std::uint8_t opcode : {std::uint8_t{0x09}, std::uint8_t{0x80}}) {
    const std::string path = dir.file("huge.mcap");
    std::vector<std::uint8_t> f;
    encode_magic(f);
    encode_header(Header{"", "hand"}, f);
    const std::uint64_t at_byte = f.size();
    f.push_back(opcode);
    for (int i = 0; i < 8; ++i) f.push_back(static_cast<std::uint8_t>(huge >> (8 * i)));
    {
      std::ofstream out(path, std::ios::binary | std::ios::trunc);
      out.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
    }
    ASSERT_EQ(::truncate(path.c_str(), static_cast<off_t>(f.size() + huge)), 0);
    auto r = Reader::open(path);
    ASSERT_FALSE(r);
    if (opcode == 0x09) {
      EXPECT_EQ(r.error().message, path + ": record at byte " + std::to_string(at_byte) +
                                       " (opcode 0x09 Attachment) is " + std::to_string(huge + 9) +
                                       " bytes, more than the " + std::to_string(Reader::kMaxRecordBytes) +
                                       " this reader holds at once");
    } else {
      EXPECT_EQ(r.error().message, path + ": file ends at byte " + std::to_string(f.size() + huge) +
                                       " without DataEnd, summary and Footer (the recording was not closed)");
    }
  }
}

// An unchunked file: Message records outside chunks, which no CRC of the writer's
// covers. They are read back in pieces like chunks, and a payload rewritten after
// open() (the structure intact) is still an Error, not other data.
TEST(McapStreaming, MessagesOutsideChunksAreReadInPiecesAndCheckedAgain) {
  ScratchDir dir("stream");
  const std::string path = dir.file("loose.mcap");
  std::vector<std::uint8_t> f;
  encode_magic(f);
  encode_header(Header{"", "hand"}, f);
  encode_channel(Channel{1, 0, "/t", "cdr", {}}, f);
  std::vector<Message> written;
  std::uint64_t payload_at = 0;
  for (std::uint32_t i = 0; i < 9000; ++i) {
    std::vector<std::uint8_t> body(1 + i % 2000, static_cast<std::uint8_t>(i));
    const std::uint64_t t = 5000 - (i * 7919u) % 5000;  // out of order
    if (i == 2500) payload_at = f.size() + 9 + 2 + 4 + 8 + 8;  // opcode, length, then the fields before the data
    encode_message(MessageView{1, i, t, t, body.data(), body.size()}, f);
    written.push_back(Message{1, i, t, t, body});
  }
  encode_data_end({0}, f);
  encode_footer({0, 0, 0}, f);
  encode_magic(f);
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  }
  ASSERT_GT(f.size(), std::size_t{2} * 4 << 20) << "the run must span several 4 MiB pieces";
  ReadOptions o;
  o.read_block_bytes = 5;
  auto r = Reader::open(path, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->chunk_count(), 0u);
  EXPECT_EQ(owned(earmag::testing::recorded_messages(*r)), written);
  EXPECT_EQ(owned(earmag::testing::recorded_messages_by_log_time(*r)), stable_by_time(written));

  overwrite_byte(path, payload_at, 0x5A);
  const Status s = r->for_each(Reader::Order::kFile, [](const MessageView&) { return true; });
  ASSERT_FALSE(s);
  EXPECT_TRUE(contains(s.message(), "fail their CRC")) << s.message();
}

}  // namespace
}  // namespace earmag::mcap
