// MCAP wire format: opcodes, record structs and bounded little-endian coding.
//
// earmag records calibration sessions (raw magnetometer samples, fitted parameters,
// diagnostics) as MCAP files so they open in standard tools (Foxglove, the mcap CLI,
// @mcap/core). This header is the single place that knows the byte layout of the
// records earmag writes and reads, as given by the MCAP specification (major version
// 0, https://mcap.dev/spec); mcap_writer.h and mcap_reader.h are the interfaces most
// code wants, and this one is for them and for tests that craft files byte by byte.
//
// Usage:
//   std::vector<std::uint8_t> out;
//   encode_channel(Channel{1, 1, "/mag/raw", "cdr", {}}, out);   // appends one record
//   Decoder d(content, content_size);                            // bounded reading
//   Result<Channel> c = decode_channel(content, content_size);   // record *content*
//
// Conventions:
// - Timestamps are uint64 nanoseconds since an epoch the recorder chooses (earmag uses
//   the Unix epoch); they are never converted here.
// - encode_*() append a whole record (opcode, uint64 content length, content) to `out`.
// - decode_*() take a record's *content* (the bytes after the 9-byte prefix) and never
//   read outside [content, content + size): every length field is checked against the
//   bytes that are actually there before anything is allocated or copied, so a
//   corrupt length costs an Error, not a crash or a huge allocation. Fields added to a
//   record by a later spec revision follow the known ones and are ignored, as the
//   specification requires; `used`, when given, receives how many content bytes the
//   known fields took, so a caller can tell an exactly sized record from one whose
//   length also covers bytes it does not understand (newer fields, or a corrupt
//   length).
// - Structs with `const std::uint8_t*` members (MessageView, Chunk) do not own those
//   bytes; they point into a buffer the caller keeps alive. All other structs own
//   their data.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "util/result.h"

namespace earmag::mcap {

// "\x89MCAP0\r\n": starts and ends every file. '0' is the major format version.
inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::size_t kMagicSize = sizeof(kMagic);
// Every record starts with a 1-byte opcode and a uint64 content length.
inline constexpr std::size_t kRecordPrefixSize = 1 + 8;
// Fixed content sizes of records whose layout the specification freezes or that
// earmag needs to locate without parsing.
inline constexpr std::uint64_t kFooterContentSize = 8 + 8 + 4;
inline constexpr std::uint64_t kDataEndContentSize = 4;
inline constexpr std::uint64_t kMessageHeaderSize = 2 + 4 + 8 + 8;

enum class Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

inline constexpr std::uint8_t op(Opcode o) { return static_cast<std::uint8_t>(o); }

// Human-readable record name for error messages ("Chunk"). Opcodes this version of
// the specification does not define are "unknown" (0x10-0x7F are reserved for later
// revisions, 0x80-0xFF for applications; readers skip both) and 0x00 is "invalid".
inline const char* opcode_name(std::uint8_t opcode) {
  static constexpr const char* kNames[] = {
      "invalid",  "Header",        "Footer",        "Schema",     "Channel",         "Message",
      "Chunk",    "MessageIndex",  "ChunkIndex",    "Attachment", "AttachmentIndex", "Statistics",
      "Metadata", "MetadataIndex", "SummaryOffset", "DataEnd"};
  return opcode < sizeof(kNames) / sizeof(kNames[0]) ? kNames[opcode] : "unknown";
}

// ---------------------------------------------------------------------------------
// Records. Field names and order follow the specification.

struct Header {
  std::string profile;  // "" or a well-known profile; earmag writes ""
  std::string library;  // free-form writer identification, for debugging
};

struct Schema {
  std::uint16_t id = 0;            // never 0: 0 means "no schema" in Channel.schema_id
  std::string name;                // e.g. "earmag::msg::MagSample"
  std::string encoding;            // e.g. "omgidl"; "" means no schema data
  std::vector<std::uint8_t> data;  // e.g. the IDL text
  bool operator==(const Schema& o) const {
    return id == o.id && name == o.name && encoding == o.encoding && data == o.data;
  }
  bool operator!=(const Schema& o) const { return !(*this == o); }
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;  // 0: messages on this channel have no schema
  std::string topic;
  std::string message_encoding;                 // e.g. "cdr"
  std::map<std::string, std::string> metadata;  // sorted, so encoding is deterministic
  bool operator==(const Channel& o) const {
    return id == o.id && schema_id == o.schema_id && topic == o.topic &&
           message_encoding == o.message_encoding && metadata == o.metadata;
  }
  bool operator!=(const Channel& o) const { return !(*this == o); }
};

// A message whose payload lives in someone else's buffer (a chunk being built, or a
// file image held by a Reader).
struct MessageView {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0;      // ns
  std::uint64_t publish_time = 0;  // ns; equal to log_time when unknown
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

// A message that owns its payload.
struct Message {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0;      // ns
  std::uint64_t publish_time = 0;  // ns
  std::vector<std::uint8_t> data;

  static Message copy_of(const MessageView& v) {
    return Message{v.channel_id, v.sequence, v.log_time, v.publish_time,
                   std::vector<std::uint8_t>(v.data, v.data + v.size)};
  }
  bool operator==(const Message& o) const {
    return channel_id == o.channel_id && sequence == o.sequence && log_time == o.log_time &&
           publish_time == o.publish_time && data == o.data;
  }
  bool operator!=(const Message& o) const { return !(*this == o); }
};

// Chunk record. `records` is not owned: it points at the concatenated inner records.
struct Chunk {
  std::uint64_t message_start_time = 0;  // ns, earliest log_time inside; 0 if none
  std::uint64_t message_end_time = 0;    // ns, latest log_time inside; 0 if none
  std::uint64_t uncompressed_size = 0;
  std::uint32_t uncompressed_crc = 0;  // 0: not computed, readers skip the check
  std::string compression;             // "" (earmag never compresses)
  const std::uint8_t* records = nullptr;
  std::uint64_t records_size = 0;
};

struct MessageIndexEntry {
  std::uint64_t log_time = 0;  // ns
  std::uint64_t offset = 0;    // from the start of the chunk's uncompressed records
  bool operator==(const MessageIndexEntry& o) const {
    return log_time == o.log_time && offset == o.offset;
  }
};

struct MessageIndex {
  std::uint16_t channel_id = 0;
  std::vector<MessageIndexEntry> records;
};

struct ChunkIndex {
  std::uint64_t message_start_time = 0;  // ns
  std::uint64_t message_end_time = 0;    // ns
  std::uint64_t chunk_start_offset = 0;  // file offset of the Chunk record's opcode
  std::uint64_t chunk_length = 0;        // whole record, prefix included
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;  // channel -> file offset
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0;
  std::uint64_t uncompressed_size = 0;
  bool operator==(const ChunkIndex& o) const {
    return message_start_time == o.message_start_time && message_end_time == o.message_end_time &&
           chunk_start_offset == o.chunk_start_offset && chunk_length == o.chunk_length &&
           message_index_offsets == o.message_index_offsets &&
           message_index_length == o.message_index_length && compression == o.compression &&
           compressed_size == o.compressed_size && uncompressed_size == o.uncompressed_size;
  }
};

struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time = 0;  // ns; 0 if there are no messages
  std::uint64_t message_end_time = 0;    // ns; 0 if there are no messages
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

struct SummaryOffset {
  std::uint8_t group_opcode = 0;
  std::uint64_t group_start = 0;   // file offset of the group's first record
  std::uint64_t group_length = 0;  // bytes of all records in the group
};

struct DataEnd {
  std::uint32_t data_section_crc = 0;  // CRC of every byte before this record; 0: none
};

// Attachment and Metadata records are not written by earmag; the reader decodes them
// only to check their structure (and the attachment's CRC) when other writers' files
// contain them. `data` is not owned.
struct Attachment {
  std::uint64_t log_time = 0;     // ns
  std::uint64_t create_time = 0;  // ns
  std::string name;
  std::string media_type;
  const std::uint8_t* data = nullptr;
  std::uint64_t data_size = 0;
  std::uint32_t crc = 0;  // over all preceding content bytes; 0: not computed
};

struct Metadata {
  std::string name;
  std::map<std::string, std::string> metadata;
};

struct Footer {
  std::uint64_t summary_start = 0;         // 0: no summary section
  std::uint64_t summary_offset_start = 0;  // 0: no summary offset section
  std::uint32_t summary_crc = 0;           // 0: not computed
};

// ---------------------------------------------------------------------------------
// Little-endian encoding into a growing buffer.

class Encoder {
 public:
  explicit Encoder(std::vector<std::uint8_t>& out) : out_(out) {}

  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void raw(const void* data, std::size_t size) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    if (size > 0) out_.insert(out_.end(), p, p + size);
  }
  // String and uint32-length-prefixed bytes share one layout.
  void string(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void string_map(const std::map<std::string, std::string>& m) {
    const std::size_t length_pos = out_.size();
    u32(0);
    for (const auto& [k, v] : m) {
      string(k);
      string(v);
    }
    patch_u32(length_pos, static_cast<std::uint32_t>(out_.size() - length_pos - 4));
  }
  void u16_u64_map(const std::map<std::uint16_t, std::uint64_t>& m) {
    u32(static_cast<std::uint32_t>(m.size() * 10));
    for (const auto& [k, v] : m) {
      u16(k);
      u64(v);
    }
  }

  // begin_record() writes the opcode and a placeholder length; end_record() fills the
  // length in once the content is known, so content encoders need not pre-compute it.
  std::size_t begin_record(Opcode o) {
    u8(op(o));
    const std::size_t length_pos = out_.size();
    u64(0);
    return length_pos;
  }
  void end_record(std::size_t length_pos) {
    patch_u64(length_pos, static_cast<std::uint64_t>(out_.size() - length_pos - 8));
  }

  void patch_u32(std::size_t pos, std::uint32_t v) { patch(pos, v, 4); }
  void patch_u64(std::size_t pos, std::uint64_t v) { patch(pos, v, 8); }
  std::size_t size() const { return out_.size(); }

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void patch(std::size_t pos, std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
      out_[pos + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
  }
  std::vector<std::uint8_t>& out_;
};

inline std::uint16_t load_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t load_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline std::uint64_t load_u64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(load_u32(p)) |
         (static_cast<std::uint64_t>(load_u32(p + 4)) << 32);
}

// ---------------------------------------------------------------------------------
// Bounded little-endian decoding. Every read names the field it is for, so the first
// failure leaves a message such as "field 'topic' needs 4000 bytes, 12 left".

class Decoder {
 public:
  Decoder(const std::uint8_t* data, std::size_t size) : p_(data), size_(size) {}

  bool u8(std::uint8_t& v, const char* field) {
    if (!need(1, field)) return false;
    v = p_[pos_++];
    return true;
  }
  bool u16(std::uint16_t& v, const char* field) {
    if (!need(2, field)) return false;
    v = load_u16(p_ + pos_);
    pos_ += 2;
    return true;
  }
  bool u32(std::uint32_t& v, const char* field) {
    if (!need(4, field)) return false;
    v = load_u32(p_ + pos_);
    pos_ += 4;
    return true;
  }
  bool u64(std::uint64_t& v, const char* field) {
    if (!need(8, field)) return false;
    v = load_u64(p_ + pos_);
    pos_ += 8;
    return true;
  }
  // A view of the next `n` bytes; nothing is copied.
  bool view(std::uint64_t n, const std::uint8_t*& out, const char* field) {
    if (!need(n, field)) return false;
    out = p_ + pos_;
    pos_ += static_cast<std::size_t>(n);
    return true;
  }
  bool string(std::string& s, const char* field) {
    std::uint32_t n = 0;
    const std::uint8_t* b = nullptr;
    if (!u32(n, field) || !view(n, b, field)) return false;
    s.assign(reinterpret_cast<const char*>(b), n);
    return true;
  }
  bool u32_bytes(std::vector<std::uint8_t>& out, const char* field) {
    std::uint32_t n = 0;
    const std::uint8_t* b = nullptr;
    if (!u32(n, field) || !view(n, b, field)) return false;
    out.assign(b, b + n);
    return true;
  }
  bool string_map(std::map<std::string, std::string>& m, const char* field) {
    std::uint32_t n = 0;
    const std::uint8_t* b = nullptr;
    if (!u32(n, field) || !view(n, b, field)) return false;
    Decoder inner(b, n);
    while (inner.remaining() > 0) {
      std::string k, v;
      if (!inner.string(k, field) || !inner.string(v, field)) {
        error_ = "map " + inner.error_;
        return false;
      }
      m[std::move(k)] = std::move(v);
    }
    return true;
  }
  bool u16_u64_map(std::map<std::uint16_t, std::uint64_t>& m, const char* field) {
    std::uint32_t n = 0;
    const std::uint8_t* b = nullptr;
    if (!u32(n, field) || !view(n, b, field)) return false;
    if (n % 10 != 0)
      return fail(field, "map length " + std::to_string(n) +
                             " is not a multiple of 10 (uint16, uint64) entries");
    for (std::uint32_t i = 0; i < n; i += 10) m[load_u16(b + i)] = load_u64(b + i + 2);
    return true;
  }

  std::size_t position() const { return pos_; }
  std::size_t remaining() const { return size_ - pos_; }
  const std::string& error() const { return error_; }
  Error error_value() const { return make_error(error_); }

  bool fail(const char* field, const std::string& why) {
    error_ = std::string("field '") + field + "': " + why;
    return false;
  }

 private:
  bool need(std::uint64_t n, const char* field) {
    if (n <= remaining()) return true;
    return fail(field,
                "needs " + std::to_string(n) + " bytes, " + std::to_string(remaining()) + " left");
  }
  const std::uint8_t* p_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::string error_;
};

// ---------------------------------------------------------------------------------
// Record encoders: each appends one complete record to `out`.

inline void encode_magic(std::vector<std::uint8_t>& out) {
  out.insert(out.end(), kMagic, kMagic + kMagicSize);
}

inline void encode_header(const Header& h, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kHeader);
  e.string(h.profile);
  e.string(h.library);
  e.end_record(len);
}

inline void encode_schema(const Schema& s, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kSchema);
  e.u16(s.id);
  e.string(s.name);
  e.string(s.encoding);
  e.u32(static_cast<std::uint32_t>(s.data.size()));
  e.raw(s.data.data(), s.data.size());
  e.end_record(len);
}

inline void encode_channel(const Channel& c, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kChannel);
  e.u16(c.id);
  e.u16(c.schema_id);
  e.string(c.topic);
  e.string(c.message_encoding);
  e.string_map(c.metadata);
  e.end_record(len);
}

inline void encode_message(const MessageView& m, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  e.u8(op(Opcode::kMessage));
  e.u64(kMessageHeaderSize + m.size);
  e.u16(m.channel_id);
  e.u32(m.sequence);
  e.u64(m.log_time);
  e.u64(m.publish_time);
  e.raw(m.data, m.size);
}

// Everything of a Chunk record except the records bytes themselves, so a writer can
// send a large chunk buffer to disk without copying it behind a prefix.
inline void encode_chunk_prefix(const Chunk& c, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  e.u8(op(Opcode::kChunk));
  e.u64(8 + 8 + 8 + 4 + 4 + c.compression.size() + 8 + c.records_size);
  e.u64(c.message_start_time);
  e.u64(c.message_end_time);
  e.u64(c.uncompressed_size);
  e.u32(c.uncompressed_crc);
  e.string(c.compression);
  e.u64(c.records_size);
}

inline void encode_chunk(const Chunk& c, std::vector<std::uint8_t>& out) {
  encode_chunk_prefix(c, out);
  Encoder(out).raw(c.records, static_cast<std::size_t>(c.records_size));
}

inline void encode_message_index(const MessageIndex& mi, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kMessageIndex);
  e.u16(mi.channel_id);
  e.u32(static_cast<std::uint32_t>(mi.records.size() * 16));
  for (const auto& r : mi.records) {
    e.u64(r.log_time);
    e.u64(r.offset);
  }
  e.end_record(len);
}

inline void encode_chunk_index(const ChunkIndex& ci, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kChunkIndex);
  e.u64(ci.message_start_time);
  e.u64(ci.message_end_time);
  e.u64(ci.chunk_start_offset);
  e.u64(ci.chunk_length);
  e.u16_u64_map(ci.message_index_offsets);
  e.u64(ci.message_index_length);
  e.string(ci.compression);
  e.u64(ci.compressed_size);
  e.u64(ci.uncompressed_size);
  e.end_record(len);
}

inline void encode_statistics(const Statistics& s, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kStatistics);
  e.u64(s.message_count);
  e.u16(s.schema_count);
  e.u32(s.channel_count);
  e.u32(s.attachment_count);
  e.u32(s.metadata_count);
  e.u32(s.chunk_count);
  e.u64(s.message_start_time);
  e.u64(s.message_end_time);
  e.u16_u64_map(s.channel_message_counts);
  e.end_record(len);
}

inline void encode_summary_offset(const SummaryOffset& so, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kSummaryOffset);
  e.u8(so.group_opcode);
  e.u64(so.group_start);
  e.u64(so.group_length);
  e.end_record(len);
}

inline void encode_data_end(const DataEnd& d, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kDataEnd);
  e.u32(d.data_section_crc);
  e.end_record(len);
}

inline void encode_footer(const Footer& f, std::vector<std::uint8_t>& out) {
  Encoder e(out);
  const std::size_t len = e.begin_record(Opcode::kFooter);
  e.u64(f.summary_start);
  e.u64(f.summary_offset_start);
  e.u32(f.summary_crc);
  e.end_record(len);
}

// ---------------------------------------------------------------------------------
// Record decoders: each takes a record's content bytes.

inline Result<Header> decode_header(const std::uint8_t* p, std::size_t n,
                                    std::size_t* used = nullptr) {
  Decoder d(p, n);
  Header h;
  if (!d.string(h.profile, "profile") || !d.string(h.library, "library")) return d.error_value();
  if (used != nullptr) *used = d.position();
  return h;
}

inline Result<Schema> decode_schema(const std::uint8_t* p, std::size_t n,
                                    std::size_t* used = nullptr) {
  Decoder d(p, n);
  Schema s;
  if (!d.u16(s.id, "id") || !d.string(s.name, "name") || !d.string(s.encoding, "encoding") ||
      !d.u32_bytes(s.data, "data"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return s;
}

inline Result<Channel> decode_channel(const std::uint8_t* p, std::size_t n,
                                      std::size_t* used = nullptr) {
  Decoder d(p, n);
  Channel c;
  if (!d.u16(c.id, "id") || !d.u16(c.schema_id, "schema_id") || !d.string(c.topic, "topic") ||
      !d.string(c.message_encoding, "message_encoding") || !d.string_map(c.metadata, "metadata"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return c;
}

// The payload is everything after the fixed fields (Message records cannot be
// extended), so the view's data points into `p`.
inline Result<MessageView> decode_message(const std::uint8_t* p, std::size_t n) {
  Decoder d(p, n);
  MessageView m;
  if (!d.u16(m.channel_id, "channel_id") || !d.u32(m.sequence, "sequence") ||
      !d.u64(m.log_time, "log_time") || !d.u64(m.publish_time, "publish_time"))
    return d.error_value();
  m.size = d.remaining();
  m.data = p + d.position();
  return m;
}

// records points into `p`.
inline Result<Chunk> decode_chunk(const std::uint8_t* p, std::size_t n,
                                  std::size_t* used = nullptr) {
  Decoder d(p, n);
  Chunk c;
  if (!d.u64(c.message_start_time, "message_start_time") ||
      !d.u64(c.message_end_time, "message_end_time") ||
      !d.u64(c.uncompressed_size, "uncompressed_size") ||
      !d.u32(c.uncompressed_crc, "uncompressed_crc") || !d.string(c.compression, "compression") ||
      !d.u64(c.records_size, "records") || !d.view(c.records_size, c.records, "records"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return c;
}

inline Result<MessageIndex> decode_message_index(const std::uint8_t* p, std::size_t n,
                                                 std::size_t* used = nullptr) {
  Decoder d(p, n);
  MessageIndex mi;
  std::uint32_t bytes = 0;
  const std::uint8_t* b = nullptr;
  if (!d.u16(mi.channel_id, "channel_id") || !d.u32(bytes, "records") ||
      !d.view(bytes, b, "records"))
    return d.error_value();
  if (bytes % 16 != 0) {
    d.fail("records", "array length " + std::to_string(bytes) +
                          " is not a multiple of 16 (timestamp, offset) entries");
    return d.error_value();
  }
  mi.records.reserve(bytes / 16);  // bounded: the bytes are present
  for (std::uint32_t i = 0; i < bytes; i += 16)
    mi.records.push_back({load_u64(b + i), load_u64(b + i + 8)});
  if (used != nullptr) *used = d.position();
  return mi;
}

inline Result<ChunkIndex> decode_chunk_index(const std::uint8_t* p, std::size_t n,
                                             std::size_t* used = nullptr) {
  Decoder d(p, n);
  ChunkIndex ci;
  if (!d.u64(ci.message_start_time, "message_start_time") ||
      !d.u64(ci.message_end_time, "message_end_time") ||
      !d.u64(ci.chunk_start_offset, "chunk_start_offset") ||
      !d.u64(ci.chunk_length, "chunk_length") ||
      !d.u16_u64_map(ci.message_index_offsets, "message_index_offsets") ||
      !d.u64(ci.message_index_length, "message_index_length") ||
      !d.string(ci.compression, "compression") || !d.u64(ci.compressed_size, "compressed_size") ||
      !d.u64(ci.uncompressed_size, "uncompressed_size"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return ci;
}

inline Result<Statistics> decode_statistics(const std::uint8_t* p, std::size_t n,
                                            std::size_t* used = nullptr) {
  Decoder d(p, n);
  Statistics s;
  if (!d.u64(s.message_count, "message_count") || !d.u16(s.schema_count, "schema_count") ||
      !d.u32(s.channel_count, "channel_count") || !d.u32(s.attachment_count, "attachment_count") ||
      !d.u32(s.metadata_count, "metadata_count") || !d.u32(s.chunk_count, "chunk_count") ||
      !d.u64(s.message_start_time, "message_start_time") ||
      !d.u64(s.message_end_time, "message_end_time") ||
      !d.u16_u64_map(s.channel_message_counts, "channel_message_counts"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return s;
}

inline Result<SummaryOffset> decode_summary_offset(const std::uint8_t* p, std::size_t n,
                                                   std::size_t* used = nullptr) {
  Decoder d(p, n);
  SummaryOffset so;
  if (!d.u8(so.group_opcode, "group_opcode") || !d.u64(so.group_start, "group_start") ||
      !d.u64(so.group_length, "group_length"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return so;
}

inline Result<DataEnd> decode_data_end(const std::uint8_t* p, std::size_t n,
                                       std::size_t* used = nullptr) {
  Decoder d(p, n);
  DataEnd de;
  if (!d.u32(de.data_section_crc, "data_section_crc")) return d.error_value();
  if (used != nullptr) *used = d.position();
  return de;
}

inline Result<Footer> decode_footer(const std::uint8_t* p, std::size_t n,
                                    std::size_t* used = nullptr) {
  Decoder d(p, n);
  Footer f;
  if (!d.u64(f.summary_start, "summary_start") ||
      !d.u64(f.summary_offset_start, "summary_offset_start") ||
      !d.u32(f.summary_crc, "summary_crc"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return f;
}

inline Result<Attachment> decode_attachment(const std::uint8_t* p, std::size_t n,
                                            std::size_t* used = nullptr) {
  Decoder d(p, n);
  Attachment a;
  if (!d.u64(a.log_time, "log_time") || !d.u64(a.create_time, "create_time") ||
      !d.string(a.name, "name") || !d.string(a.media_type, "media_type") ||
      !d.u64(a.data_size, "data") || !d.view(a.data_size, a.data, "data") || !d.u32(a.crc, "crc"))
    return d.error_value();
  if (used != nullptr) *used = d.position();
  return a;
}

inline Result<Metadata> decode_metadata(const std::uint8_t* p, std::size_t n,
                                        std::size_t* used = nullptr) {
  Decoder d(p, n);
  Metadata m;
  if (!d.string(m.name, "name") || !d.string_map(m.metadata, "metadata")) return d.error_value();
  if (used != nullptr) *used = d.position();
  return m;
}

}  // namespace earmag::mcap
