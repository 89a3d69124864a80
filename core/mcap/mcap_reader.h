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
//   for (const MessageView& m : r->messages()) use(r->channels().at(m.channel_id), m);
//
//   Result<Recording> rec = read_all("session.mcap.part", ReadOptions::recovering());
//   if (rec && rec->damage) log(rec->damage->message);   // rec->messages still usable
//
// Ownership: a Reader owns an in-memory image of the whole file; the MessageView
// payload pointers it hands out point into that image and stay valid as long as the
// Reader (moving a Reader keeps them valid; it cannot be copied). Recording owns
// copies of everything. Times are uint64 ns as recorded. A Reader is immutable after
// construction and may be shared between threads for reading.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "mcap/mcap_format.h"
#include "util/result.h"

namespace earmag::mcap {

struct ReadOptions {
  // Keep everything before the first problem instead of failing (see above).
  bool recover = false;

  static ReadOptions strict() { return ReadOptions{}; }
  static ReadOptions recovering() {
    ReadOptions o;
    o.recover = true;
    return o;
  }
};

class Reader {
 public:
  // Reads the whole file at `path` into memory and validates it.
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

  // Every message kept, in file order. Payloads point into this Reader.
  const std::vector<MessageView>& messages() const { return messages_; }
  // The same messages stably sorted by log_time (equal times keep file order).
  std::vector<MessageView> messages_by_log_time() const;
  // Messages kept per channel id.
  std::map<std::uint16_t, std::uint64_t> message_counts() const;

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
  Reader() = default;
  static Result<Reader> scan(Reader r, ReadOptions options);

  std::string name_;
  std::vector<std::uint8_t> bytes_;
  Header header_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::vector<MessageView> messages_;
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
  static Recording copy_of(const Reader& reader);
};

Result<Recording> read_all(const std::string& path, ReadOptions options = {});
Result<Recording> read_all(std::vector<std::uint8_t> bytes, std::string name,
                           ReadOptions options = {});

}  // namespace earmag::mcap
