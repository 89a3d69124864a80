// Reader: reads and fully validates an MCAP recording, and salvages damaged ones.
//
// Why: recordings are replayed to reproduce or re-run a calibration, so earmag must
// know that what it reads is exactly what was recorded, and must say precisely where
// a file is broken. Recordings also get cut short (a killed recorder leaves a
// `.part` file, a copy runs out of space) or bit-rot, and the samples before the
// damage are still worth having. So the reader does two things:
//
// - Validation. One linear pass over the file checks the leading magic, that the
//   Header comes first, every record's length against the bytes actually left (in the
//   file and inside each chunk), every chunk's CRC and its time range, that every
//   MessageIndex points at real messages of the preceding chunk, that messages refer
//   to known channels and channels to known schemas, the DataEnd data_section_crc,
//   the summary (grouped by opcode; Schema/Channel copies identical to the data
//   section; Statistics and every ChunkIndex matching what the data section holds),
//   every SummaryOffset against the group it names, the Footer's summary_start,
//   summary_offset_start and summary_crc, and the closing magic. Unknown opcodes are
//   skipped, as the specification requires. Only uncompressed chunks are read.
// - Recovery. With ReadOptions::recovering(), the first problem found does not fail
//   the read: the Reader keeps, in file order, the messages of every complete chunk
//   before the problem whose CRC matched, and reports the problem through damage().
//   What is kept is always a prefix of what was written: a chunk only counts if the
//   parse reached it with every earlier record length confirmed by that record's
//   fields, since one corrupt length could otherwise send the parse into the middle
//   of a later chunk and pick up its inner records. Records whose length nothing can
//   confirm (unknown opcodes, records with trailing bytes, Message records outside
//   chunks) end that prefix unless the DataEnd CRC later vouches for them. Chunks
//   written without a CRC (uncompressed_crc 0) are kept on structure alone. Schemas
//   and channels read before the problem are kept with the messages. Without
//   recovering(), the first problem is returned as the Error.
//
// Every problem is one line naming the file and the byte offset, e.g.
//   "rec.mcap: truncated record at byte 12345 (opcode 0x06 Chunk, needs 4096 bytes,
//    100 left)"
// where "needs" counts the whole record (opcode and length prefix included) and
// "left" the bytes from the record's first byte to the end of the file (or chunk).
// Bytes that do not start with the MCAP magic are refused even when recovering, since
// that is the wrong file rather than a damaged one; an empty file or a prefix of the
// magic counts as a (completely) truncated recording.
//
// Usage:
//   Result<Reader> r = Reader::open("session.mcap");
//   if (!r) { report(r.error()); return; }
//   Status s = r->for_each(Reader::Order::kLogTime, [&](const MessageView& m) {
//     use(r->channels().at(m.channel_id), m);
//     return true;                       // false stops early
//   });
//   if (!s) report(s.error());           // e.g. the file was truncated meanwhile
//
//   Result<Recording> rec = read_all("session.mcap.part", ReadOptions::recovering());
//   if (rec && rec->damage) log(rec->damage->message);   // rec->messages still usable
//
// Memory: open() validates the file in one forward pass that holds one record (a
// chunk) at a time and keeps, besides schemas, channels and the summary, one small
// entry per chunk. for_each() reads the chunks again, one at a time in file order;
// in log-time order it holds the chunks whose time ranges overlap the current time
// (a k-way merge), which for a recording written in time order is one or two. So
// memory is bounded by the chunk size, not the file size (Message records outside
// chunks are held 4 MiB at a time). Known records larger than kMaxRecordBytes are
// refused rather than held; unknown ones are skipped unread, as the spec says. read_all() copies every message and
// is meant for tests and small files.
//
// Ownership: a Reader holds the open file (or, from from_memory, the image). The
// MessageView payload pointers for_each() hands out are valid only during that call
// of the visitor. Recording owns copies of everything. Times are uint64 ns as
// recorded. A Reader is immutable after construction and may be shared between
// threads: each for_each() reads into buffers of its own. What for_each() reads is
// checked against a CRC taken at open() (a chunk's own, or one the reader computed),
// so a file changed since open() is an Error, not different data.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "mcap/mcap_format.h"
#include "mcap/recording_bytes.h"
#include "util/result.h"

namespace earmag::mcap {

struct ReadOptions {
  // Keep everything before the first problem instead of failing (see above).
  bool recover = false;
  // How much of a file the validating pass reads at once, at least; a record
  // longer than this is read whole. Small values are for tests of the reader.
  std::uint64_t read_block_bytes = std::uint64_t{1} << 20;

  static ReadOptions strict() { return ReadOptions{}; }
  static ReadOptions recovering() {
    ReadOptions o;
    o.recover = true;
    return o;
  }
};

class Reader {
 public:
  // The largest record (a chunk, an attachment) read at once; 1 GiB.
  static constexpr std::uint64_t kMaxRecordBytes = std::uint64_t{1} << 30;

  // Opens the file at `path` and validates it (see Memory above).
  static Result<Reader> open(const std::string& path, ReadOptions options = {});
  // Validates an in-memory file image; `name` stands in for the path in messages.
  static Result<Reader> from_memory(std::vector<std::uint8_t> bytes, std::string name = "<memory>",
                                    ReadOptions options = {});

  Reader(Reader&&) noexcept = default;
  Reader& operator=(Reader&&) noexcept = default;
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const std::string& name() const { return name_; }
  const Header& header() const { return header_; }
  // Every schema/channel found in the data section or the (validated) summary.
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }

  enum class Order {
    kFile,     // as written
    kLogTime,  // stably by log_time: equal times keep file order
  };
  // Returns true to go on, false to stop.
  using Visitor = std::function<bool(const MessageView&)>;
  // Visits every message kept, in `order`. An Error when the file cannot be read
  // again as it validated (truncated or changed since open()).
  Status for_each(Order order, const Visitor& visit) const;

  struct TimeRange {
    std::uint64_t first = 0, last = 0;  // log_time, ns
  };
  // The log times of the messages kept; nullopt when there are none.
  std::optional<TimeRange> log_time_range() const;

  // Messages kept, in all and per channel id.
  std::uint64_t message_count() const { return message_count_; }
  const std::map<std::uint16_t, std::uint64_t>& message_counts() const { return message_counts_; }

  // Summary records; present only when the whole file validated, since a summary that
  // failed a check cannot be trusted.
  const std::optional<Statistics>& statistics() const { return statistics_; }
  const std::vector<ChunkIndex>& chunk_indexes() const { return chunk_indexes_; }
  const std::vector<SummaryOffset>& summary_offsets() const { return summary_offsets_; }
  const std::optional<Footer>& footer() const { return footer_; }

  // Complete, CRC-valid chunks read from the data section.
  std::uint32_t chunk_count() const { return chunk_count_; }
  // The first problem found (only ever set when reading with recover).
  const std::optional<Error>& damage() const { return damage_; }
  // True when the file validated end to end.
  bool complete() const { return !damage_.has_value(); }

 private:
  friend class Scanner;
  // A stretch of records that holds messages: one chunk's records, or a run of
  // Message records outside chunks. for_each() reads one at a time.
  struct Segment {
    std::uint64_t record_pos = 0;  // the Chunk (or first Message) record, for messages
    std::uint64_t pos = 0, size = 0;  // the records' bytes in the file
    std::uint64_t min_time = 0, max_time = 0;
    std::uint64_t messages = 0;
    std::uint32_t crc = 0;  // of the records' bytes (a chunk's uncompressed_crc when it has one)
  };
  struct LoadedSegment;

  Reader() = default;
  static Result<Reader> scan(Reader r, ReadOptions options);
  Status load(std::size_t index, bool by_log_time, std::vector<std::uint8_t>* buffer,
              std::vector<MessageView>* messages) const;
  Status for_each_in_file_order(const Visitor& visit) const;
  Status for_each_by_log_time(const Visitor& visit) const;

  std::string name_;
  RecordingBytes bytes_;
  Header header_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::vector<Segment> segments_;  // file order
  std::uint64_t message_count_ = 0;
  std::map<std::uint16_t, std::uint64_t> message_counts_;
  std::optional<Statistics> statistics_;
  std::vector<ChunkIndex> chunk_indexes_;
  std::vector<SummaryOffset> summary_offsets_;
  std::optional<Footer> footer_;
  std::uint32_t chunk_count_ = 0;
  std::optional<Error> damage_;
};

// Everything a Reader found, as owned copies: convenient for tests and small tools.
struct Recording {
  Header header;
  std::map<std::uint16_t, Schema> schemas;
  std::map<std::uint16_t, Channel> channels;
  std::vector<Message> messages;  // file order
  std::optional<Statistics> statistics;
  std::optional<Error> damage;  // set only when read with recover and the file is damaged

  // Stable sort by log_time.
  std::vector<Message> sorted_by_log_time() const;
  // An Error when the file cannot be read again as it validated.
  static Result<Recording> copy_of(const Reader& reader);
};

// Every message a Reader kept, copied into one buffer, with views into it: for
// tests and small tools that want a list rather than a visit. Holds the whole
// recording's payloads; a tool that may meet a large file uses for_each().
struct MessageCopies {
  std::vector<std::uint8_t> payloads;
  std::vector<MessageView> views;  // point into payloads

  MessageCopies() = default;
  MessageCopies(MessageCopies&&) noexcept = default;  // moving keeps the views valid
  MessageCopies& operator=(MessageCopies&&) noexcept = default;
  MessageCopies(const MessageCopies&) = delete;
  MessageCopies& operator=(const MessageCopies&) = delete;
};
Result<MessageCopies> copy_messages(const Reader& reader, Reader::Order order = Reader::Order::kFile);

Result<Recording> read_all(const std::string& path, ReadOptions options = {});
Result<Recording> read_all(std::vector<std::uint8_t> bytes, std::string name,
                           ReadOptions options = {});

}  // namespace earmag::mcap
