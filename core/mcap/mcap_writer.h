// Writer: records DDS samples into an indexed MCAP file.
//
// Why: calibration sessions are recorded so a fit can be reproduced, a bad fit can be
// diagnosed after the fact, and recordings open in standard MCAP tools. A recorder
// may run for hours and can be killed at any moment (battery, crash, Ctrl-C), so the
// writer is built to leave something useful behind in every case:
//
// - While recording, bytes go to `path + ".part"`, never to `path`. close() writes the
//   summary and footer, fsyncs, and renames `.part` to `path` atomically. So a file
//   under the final name is always complete; a `.part` file means "interrupted".
// - Messages are batched in uncompressed Chunk records of about `chunk_size` bytes.
//   Each finished chunk (with its MessageIndex records) is handed to the kernel at
//   once, so a crashed process loses at most the chunk being filled; flush_chunk()
//   also ends the current chunk early and fdatasyncs, so even a power loss keeps
//   everything written before the call. A `.part` file is a valid MCAP prefix (magic,
//   Header, Schema and Channel records, whole chunks) that mcap::Reader with
//   ReadOptions::recovering() reads back up to its last complete chunk.
// - open() refuses to start when `path + ".part"` already exists, because that is the
//   only copy of an earlier interrupted recording. An existing file at `path` is
//   replaced on close(), like any save.
//
// Usage:
//   Result<Writer> w = Writer::open("session.mcap");
//   if (!w) return fail(w.error());
//   Result<std::uint16_t> schema = w->add_schema("earmag::msg::MagSample", "omgidl", idl);
//   Result<std::uint16_t> ch = w->add_channel(*schema, "/mag/raw", "cdr", {});
//   Status s = w->write_message(*ch, seq, log_time_ns, publish_time_ns, bytes, size);
//   ...
//   Status done = w->close();   // must be checked: this is where the file becomes final
//
// Times are uint64 nanoseconds (earmag uses the Unix epoch). The writer copies every
// byte it is given; callers keep ownership of their buffers. Errors come back as
// Status/Result whose message names the file ("session.mcap.part: write failed: No
// space left on device"); after a write error the writer is closed, and the `.part`
// file keeps every chunk written before the failure.
//
// The writer is movable, not copyable, and not thread-safe: one thread at a time. If
// it is destroyed while open, the destructor finalises the file exactly as close()
// would, silently; call close() yourself to learn whether that worked.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "mcap/crc32.h"
#include "mcap/mcap_format.h"
#include "util/result.h"

namespace earmag::mcap {

struct WriterOptions {
  // Header.profile; "" says "no well-known profile" (earmag is neither ros1 nor ros2).
  std::string profile;
  // Header.library: identifies the writer when someone debugs a file.
  std::string library = "earmag-mcap";
  // A chunk is written out once its uncompressed records reach this many bytes. Larger
  // chunks index more cheaply; smaller ones lose less in a crash. A single message
  // larger than this gets a chunk of its own.
  std::uint64_t chunk_size = 1024 * 1024;
};

class Writer {
 public:
  // Creates `path + ".part"` exclusively and writes magic and Header to it.
  static Result<Writer> open(const std::string& path, WriterOptions options = {});

  Writer(Writer&& other) noexcept;
  Writer& operator=(Writer&& other) noexcept;
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  ~Writer();

  // Registers a schema and writes its Schema record. Returns its id (1, 2, ...).
  // earmag passes encoding "omgidl" with the IDL text as `data`.
  Result<std::uint16_t> add_schema(const std::string& name, const std::string& encoding,
                                   const std::string& data);
  Result<std::uint16_t> add_schema(const std::string& name, const std::string& encoding,
                                   const std::vector<std::uint8_t>& data);

  // Registers a channel and writes its Channel record. `schema_id` is 0 (no schema) or
  // an id from add_schema(). Returns the channel id (1, 2, ...).
  Result<std::uint16_t> add_channel(std::uint16_t schema_id, const std::string& topic,
                                    const std::string& message_encoding,
                                    const std::map<std::string, std::string>& metadata = {});

  // Appends one message to the current chunk. log_time and publish_time are ns; pass
  // log_time as publish_time when the publish time is unknown. Messages need not be in
  // log_time order (readers sort with Reader::messages_by_log_time()).
  Status write_message(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
                       std::uint64_t publish_time_ns, const void* data, std::size_t size);

  // Ends the current chunk now (if it holds any message), writes it with its
  // MessageIndex records and fdatasyncs, so a crash or power loss after this returns
  // loses nothing written before it.
  Status flush_chunk();

  // Writes the last chunk, DataEnd, the Summary section (Schemas, Channels,
  // Statistics, ChunkIndexes), SummaryOffsets, Footer and closing magic; fsyncs and
  // renames `.part` to the final path. Closing twice, or a moved-from writer, is an
  // error. After a failure here the writer is closed and the `.part` file remains.
  Status close();

  bool is_open() const { return fd_ >= 0; }
  const std::string& path() const { return path_; }          // final name
  std::string part_path() const { return path_ + ".part"; }  // name while recording
  // Bytes handed to the file so far (excluding the chunk being filled).
  std::uint64_t bytes_written() const { return offset_; }
  std::uint64_t message_count() const { return stats_.message_count; }

 private:
  Writer() = default;
  Status write_chunk(bool sync);
  Status write_bytes(const void* data, std::size_t size, bool in_data_section);
  Status fail(const std::string& what, int err);
  Status closed_error() const;
  void release() noexcept;

  std::string path_;
  WriterOptions options_;
  int fd_ = -1;
  std::uint64_t offset_ = 0;  // file offset of the next byte written
  Crc32 data_crc_;            // over every byte before DataEnd

  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::uint16_t next_schema_id_ = 1;
  std::uint16_t next_channel_id_ = 1;

  // The chunk being filled: its inner records, and per channel the index entries.
  std::vector<std::uint8_t> chunk_;
  std::map<std::uint16_t, std::vector<MessageIndexEntry>> chunk_index_entries_;
  std::uint64_t chunk_start_time_ = 0;
  std::uint64_t chunk_end_time_ = 0;

  std::vector<ChunkIndex> chunk_indexes_;
  Statistics stats_;
};

}  // namespace earmag::mcap
