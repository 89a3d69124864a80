#include "mcap/mcap_reader.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <queue>
#include <set>
#include <unordered_map>
#include <utility>

#include "mcap/crc32.h"

namespace earmag::mcap {
namespace {

std::string hex8(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::string opcode_text(std::uint8_t opcode) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02x", opcode);
  return std::string(buf) + " " + opcode_name(opcode);
}

std::string at(std::uint64_t offset) { return "at byte " + std::to_string(offset); }

// Whole-record size for messages; a corrupt length may be near 2^64.
std::string record_size_text(std::uint64_t content_length) {
  if (content_length > std::numeric_limits<std::uint64_t>::max() - kRecordPrefixSize)
    return "more than " + std::to_string(std::numeric_limits<std::uint64_t>::max());
  return std::to_string(content_length + kRecordPrefixSize);
}

bool is_unknown_opcode(std::uint8_t opcode) { return opcode > op(Opcode::kDataEnd); }

}  // namespace

// One validating pass over a file image. Each check that fails produces the Error
// that becomes either the read's result or the Reader's damage().
//
// Recovery rests on knowing which messages can be trusted when a later check fails.
// A chunk's messages are trusted when its CRC matched (or its writer computed none)
// *and* the parse reached it aligned, i.e. every record length before it was
// confirmed: a known record's length must equal what its fields occupy, because a
// corrupt length that points past the real end would otherwise send the parse into
// the middle of the next chunk, where inner Message records look like top-level ones.
// Unknown records, records with trailing bytes, and Message records outside chunks
// (their length is the payload size, so nothing can confirm it) end the aligned
// stretch; what follows them is kept only if the file validates to the end or the
// DataEnd CRC vouches for it. On damage, segments_ is cut back to the trusted prefix.
class Scanner {
 public:
  Scanner(Reader& r, const ReadOptions& options)
      : r_(r), w_(r.bytes_, std::max<std::uint64_t>(options.read_block_bytes, 1)), n_(r.bytes_.size()) {}

  // True when the bytes are not an MCAP file at all (no recovery makes sense).
  bool not_mcap() const { return not_mcap_; }

  Status run() {
    Status s = magic_and_header();
    if (s) s = data_section();
    if (s) s = summary_and_footer();
    if (!s) {
      r_.segments_.resize(trusted_);
      all_ = trusted_counts_;
      for (std::uint16_t id : untrusted_schemas_) r_.schemas_.erase(id);
      for (std::uint16_t id : untrusted_channels_) r_.channels_.erase(id);
    }
    r_.message_count_ = all_.messages;
    r_.message_counts_ = std::move(all_.per_channel);
    return s;
  }

 private:
  struct Record {
    std::uint8_t opcode = 0;
    std::uint64_t pos = 0;  // file offset of the opcode byte
    const std::uint8_t* content = nullptr;
    std::uint64_t length = 0;  // content length
    std::uint64_t end() const { return pos + kRecordPrefixSize + length; }
    std::uint64_t total() const { return kRecordPrefixSize + length; }
  };

  // What the data section said about one chunk, to check the summary against.
  struct ChunkInfo {
    std::uint64_t start_time = 0, end_time = 0, length = 0, records_size = 0, uncompressed_size = 0;
    std::string compression;
    std::map<std::uint16_t, std::uint64_t> index_offsets;
    std::uint64_t index_length = 0;
  };

  // The chunk the following MessageIndex records describe.
  struct LastChunk {
    std::uint64_t pos = 0;
    // offset in records -> (channel, log_time)
    std::unordered_map<std::uint64_t, std::pair<std::uint16_t, std::uint64_t>> by_offset;
    std::map<std::uint16_t, std::uint64_t> per_channel;  // message counts
    std::set<std::uint16_t> indexed;                     // channels with a MessageIndex
  };

  Error problem(const std::string& what) const { return make_error(r_.name_ + ": " + what); }

  // Reads the record prefix at `pos`, checking that the content fits before `limit`.
  // `where` is appended to messages for records inside a chunk.
  Status record_at(std::uint64_t pos, std::uint64_t limit, const std::string& where,
                   Record& rec) const {
    const std::uint64_t left = limit - pos;
    rec.pos = pos;
    Result<const std::uint8_t*> prefix = w_.view(pos, std::min<std::uint64_t>(left, kRecordPrefixSize));
    if (!prefix) return prefix.error();
    rec.opcode = (*prefix)[0];
    if (left < kRecordPrefixSize)
      return problem("truncated record " + at(pos) + where + " (opcode " + opcode_text(rec.opcode) +
                     ", needs at least " + std::to_string(kRecordPrefixSize) + " bytes, " +
                     std::to_string(left) + " left)");
    rec.length = load_u64(*prefix + 1);
    if (rec.length > left - kRecordPrefixSize)
      return problem("truncated record " + at(pos) + where + " (opcode " + opcode_text(rec.opcode) +
                     ", needs " + record_size_text(rec.length) + " bytes, " + std::to_string(left) +
                     " left)");
    if (rec.opcode == 0) return problem("invalid opcode 0x00 " + at(pos) + where);
    if (rec.total() > Reader::kMaxRecordBytes) {
      // An unknown record is skipped unread, whatever its size; a known one is read whole.
      if (is_unknown_opcode(rec.opcode)) return Status::Ok();
      return problem("record " + at(pos) + where + " (opcode " + opcode_text(rec.opcode) + ") is " +
                     std::to_string(rec.total()) + " bytes, more than the " +
                     std::to_string(Reader::kMaxRecordBytes) + " this reader holds at once");
    }
    // Inside a chunk this is within the chunk's bytes, which stay where they are.
    Result<const std::uint8_t*> all = w_.view(pos, rec.total());
    if (!all) return all.error();
    rec.content = *all + kRecordPrefixSize;
    return Status::Ok();
  }

  Error bad_record(const Record& rec, const Error& why, const std::string& where = "") const {
    return problem("bad " + std::string(opcode_name(rec.opcode)) + " record " + at(rec.pos) +
                   where + ": " + why.message);
  }

  Error not_allowed(const Record& rec, const char* section) const {
    return problem(std::string(opcode_name(rec.opcode)) + " record " + at(rec.pos) +
                   " is not allowed in " + section);
  }

  Status magic_and_header() {
    const std::size_t m = static_cast<std::size_t>(std::min<std::uint64_t>(n_, kMagicSize));
    Result<const std::uint8_t*> lead = w_.view(0, m);
    if (!lead) return lead.error();
    if (m > 0 && std::memcmp(*lead, kMagic, m) != 0) {
      not_mcap_ = true;
      return problem("not an MCAP file (bad magic at byte 0)");
    }
    if (n_ < kMagicSize)
      return problem("truncated in the leading magic " + at(n_) + " (file is " +
                     std::to_string(n_) + " bytes)");
    if (n_ == kMagicSize) return problem("file ends " + at(n_) + ", before the Header record");
    data_crc_.update(kMagic, kMagicSize);
    Record rec;
    Status s = record_at(kMagicSize, n_, "", rec);
    if (s) s = fold_into_data_crc(rec);
    if (!s) return s;
    if (rec.opcode != op(Opcode::kHeader))
      return problem("first record " + at(rec.pos) + " is opcode " + opcode_text(rec.opcode) +
                     ", expected 0x01 Header");
    std::size_t used = 0;
    Result<Header> h = decode_header(rec.content, rec.length, &used);
    if (!h) return bad_record(rec, h.error());
    if (used != rec.length) aligned_ = false;
    r_.header_ = std::move(*h);
    pos_ = rec.end();
    return Status::Ok();
  }

  // A second record with an id already seen must be identical (spec: "Any two schema
  // records sharing a common ID must be identical"); summary copies are staged apart
  // until the summary validated.
  Status add_schema(const Record& rec, const std::string& where, bool in_summary,
                    std::size_t* used = nullptr) {
    Result<Schema> s = decode_schema(rec.content, rec.length, used);
    if (!s) return bad_record(rec, s.error(), where);
    if (s->id == 0) return Status::Ok();  // invalid id: ignored, as the spec says
    const Schema* known = find(r_.schemas_, s->id);
    if (known == nullptr) known = find(summary_schemas_, s->id);
    if (known != nullptr) {
      if (*known != *s)
        return problem("Schema " + std::to_string(s->id) + " " + at(rec.pos) + where +
                       " differs from an earlier Schema record with the same id");
      return Status::Ok();
    }
    if (!in_summary && !aligned_) untrusted_schemas_.push_back(s->id);
    auto& into = in_summary ? summary_schemas_ : r_.schemas_;
    into.emplace(s->id, std::move(*s));
    return Status::Ok();
  }

  template <typename Map>
  static const typename Map::mapped_type* find(const Map& m, std::uint16_t id) {
    auto it = m.find(id);
    return it == m.end() ? nullptr : &it->second;
  }

  bool schema_known(std::uint16_t id) const {
    return id == 0 || r_.schemas_.count(id) != 0 || summary_schemas_.count(id) != 0;
  }

  Status add_channel(const Record& rec, const std::string& where, bool in_summary,
                     std::size_t* used = nullptr) {
    Result<Channel> c = decode_channel(rec.content, rec.length, used);
    if (!c) return bad_record(rec, c.error(), where);
    if (!schema_known(c->schema_id))
      return problem("Channel " + std::to_string(c->id) + " " + at(rec.pos) + where +
                     " refers to unknown schema " + std::to_string(c->schema_id));
    const Channel* known = find(r_.channels_, c->id);
    if (known == nullptr) known = find(summary_channels_, c->id);
    if (known != nullptr) {
      if (*known != *c)
        return problem("Channel " + std::to_string(c->id) + " " + at(rec.pos) + where +
                       " differs from an earlier Channel record with the same id");
      return Status::Ok();
    }
    if (!in_summary && !aligned_) untrusted_channels_.push_back(c->id);
    auto& into = in_summary ? summary_channels_ : r_.channels_;
    into.emplace(c->id, std::move(*c));
    return Status::Ok();
  }

  Status decode_message_record(const Record& rec, const std::string& where, MessageView& out) {
    Result<MessageView> m = decode_message(rec.content, rec.length);
    if (!m) return bad_record(rec, m.error(), where);
    if (r_.channels_.count(m->channel_id) == 0)
      return problem("Message " + at(rec.pos) + where + " is on unknown channel " +
                     std::to_string(m->channel_id));
    out = *m;
    return Status::Ok();
  }

  // What a chunk's records hold, staged until the whole chunk checked out.
  struct ChunkContents {
    LastChunk info;
    std::uint64_t messages = 0;
    std::uint64_t min_time = 0, max_time = 0;
  };

  Status chunk(const Record& rec, std::size_t* used) {
    Result<Chunk> c = decode_chunk(rec.content, rec.length, used);
    if (!c) return bad_record(rec, c.error());
    const std::string name = "Chunk " + at(rec.pos);
    Status s = check_chunk_records_intact(*c, name);
    if (!s) return s;
    ChunkContents contents;
    contents.info.pos = rec.pos;
    // c->records points into the record's bytes, which begin kRecordPrefixSize before content.
    const std::uint64_t records_pos =
        rec.pos + kRecordPrefixSize + static_cast<std::uint64_t>(c->records - rec.content);
    s = read_chunk_records(records_pos, c->records_size, name, contents);
    if (!s) return s;
    if (c->message_start_time != contents.min_time || c->message_end_time != contents.max_time)
      return problem(name + ": message time range [" + std::to_string(c->message_start_time) +
                     ", " + std::to_string(c->message_end_time) +
                     "] does not match its messages [" + std::to_string(contents.min_time) + ", " +
                     std::to_string(contents.max_time) + "]");
    adopt_chunk(rec, *c, records_pos, std::move(contents));
    return Status::Ok();
  }

  // Uncompressed, its sizes agreeing, and its CRC (when written) matching.
  Status check_chunk_records_intact(const Chunk& c, const std::string& name) const {
    if (!c.compression.empty())
      return problem(name + " is compressed with '" + c.compression +
                     "'; only uncompressed chunks can be read");
    if (c.uncompressed_size != c.records_size)
      return problem(name + ": uncompressed_size " + std::to_string(c.uncompressed_size) +
                     " differs from its " + std::to_string(c.records_size) + " bytes of records");
    if (c.uncompressed_crc != 0) {
      const std::uint32_t actual = crc32(c.records, static_cast<std::size_t>(c.records_size));
      if (actual != c.uncompressed_crc)
        return problem(name + ": CRC mismatch (stored " + hex8(c.uncompressed_crc) +
                       ", computed " + hex8(actual) + ")");
    }
    return Status::Ok();
  }

  // The records of a chunk, at file offsets [base, base + size).
  Status read_chunk_records(std::uint64_t base, std::uint64_t size, const std::string& name,
                            ChunkContents& contents) {
    const std::uint64_t limit = base + size;
    const std::string where = " inside the " + name;
    for (std::uint64_t p = base; p < limit;) {
      Record inner;
      Status s = record_at(p, limit, where, inner);
      if (s) s = chunk_record(inner, p - base, where, contents);
      if (!s) return s;
      p = inner.end();
    }
    return Status::Ok();
  }

  // One record inside a chunk, at `offset` in its records.
  Status chunk_record(const Record& inner, std::uint64_t offset, const std::string& where,
                      ChunkContents& contents) {
    switch (inner.opcode) {
      case op(Opcode::kSchema):
        return add_schema(inner, where, false);
      case op(Opcode::kChannel):
        return add_channel(inner, where, false);
      case op(Opcode::kMessage): {
        MessageView m;
        Status s = decode_message_record(inner, where, m);
        if (s) stage_chunk_message(m, offset, contents);
        return s;
      }
      default:
        if (!is_unknown_opcode(inner.opcode))
          return problem(std::string(opcode_name(inner.opcode)) + " record " + at(inner.pos) +
                         where + " is not allowed inside a chunk");
        return Status::Ok();  // unknown record: skipped
    }
  }

  static void stage_chunk_message(const MessageView& m, std::uint64_t offset,
                                  ChunkContents& contents) {
    if (contents.messages == 0) contents.min_time = contents.max_time = m.log_time;
    contents.min_time = std::min(contents.min_time, m.log_time);
    contents.max_time = std::max(contents.max_time, m.log_time);
    contents.info.by_offset[offset] = {m.channel_id, m.log_time};
    ++contents.info.per_channel[m.channel_id];
    ++contents.messages;
  }

  // The chunk's messages join the reader's (as a segment to read again); its facts
  // are kept to check the MessageIndex records after it and the summary's
  // ChunkIndex against.
  void adopt_chunk(const Record& rec, const Chunk& c, std::uint64_t records_pos, ChunkContents contents) {
    const bool trusted = aligned_ && trusted_ == r_.segments_.size();
    open_run_ = false;
    if (contents.messages > 0) {
      // A chunk written without a CRC gets one here, so that reading it again can tell a change.
      const std::uint32_t crc = c.uncompressed_crc != 0 ? c.uncompressed_crc
                                                        : crc32(c.records, static_cast<std::size_t>(c.records_size));
      r_.segments_.push_back(Reader::Segment{rec.pos, records_pos, c.records_size, contents.min_time,
                                             contents.max_time, contents.messages, crc});
      for (const auto& [channel, n] : contents.info.per_channel) all_.add(channel, n, contents.min_time, contents.max_time);
    }
    if (trusted) trust_all();
    ++r_.chunk_count_;
    ChunkInfo ci;
    ci.start_time = c.message_start_time;
    ci.end_time = c.message_end_time;
    ci.length = rec.total();
    ci.records_size = c.records_size;
    ci.uncompressed_size = c.uncompressed_size;
    ci.compression = c.compression;
    chunks_[rec.pos] = std::move(ci);
    last_chunk_ = std::move(contents.info);
  }

  Status message_index(const Record& rec, std::size_t* used) {
    if (!last_chunk_ || !index_run_open_)
      return problem("MessageIndex record " + at(rec.pos) +
                     " does not follow a Chunk and its MessageIndex records");
    Result<MessageIndex> mi = decode_message_index(rec.content, rec.length, used);
    if (!mi) return bad_record(rec, mi.error());
    LastChunk& lc = *last_chunk_;
    const std::string name =
        "MessageIndex " + at(rec.pos) + " (channel " + std::to_string(mi->channel_id) + ")";
    if (!lc.indexed.insert(mi->channel_id).second)
      return problem(name + " repeats the channel for the Chunk " + at(lc.pos));
    std::set<std::uint64_t> offsets;
    for (const MessageIndexEntry& e : mi->records) {
      auto it = lc.by_offset.find(e.offset);
      if (it == lc.by_offset.end() || it->second.first != mi->channel_id ||
          it->second.second != e.log_time || !offsets.insert(e.offset).second)
        return problem(name + ": entry (log_time " + std::to_string(e.log_time) + ", offset " +
                       std::to_string(e.offset) +
                       ") does not point at a distinct Message on that channel in the Chunk " +
                       at(lc.pos));
    }
    auto expected = lc.per_channel.find(mi->channel_id);
    const std::uint64_t want = expected == lc.per_channel.end() ? 0 : expected->second;
    if (offsets.size() != want)
      return problem(name + " lists " + std::to_string(offsets.size()) + " of the " +
                     std::to_string(want) + " messages on that channel in the Chunk " + at(lc.pos));
    ChunkInfo& ci = chunks_[lc.pos];
    ci.index_offsets[mi->channel_id] = rec.pos;
    ci.index_length += rec.total();
    return Status::Ok();
  }

  // Called at the first record after a chunk's MessageIndex run: a chunk is either
  // not indexed at all, or indexed for every channel it holds.
  Status end_index_run() {
    if (!index_run_open_) return Status::Ok();
    index_run_open_ = false;
    const LastChunk& lc = *last_chunk_;
    if (lc.indexed.empty()) return Status::Ok();
    for (const auto& [channel, count] : lc.per_channel) {
      if (lc.indexed.count(channel) == 0)
        return problem("Chunk " + at(lc.pos) + " has MessageIndex records but none for channel " +
                       std::to_string(channel));
    }
    return Status::Ok();
  }

  Status data_section() {
    for (;;) {
      if (pos_ == n_)
        return problem("file ends " + at(pos_) +
                       " without DataEnd, summary and Footer (the recording was not closed)");
      Record rec;
      Status s = record_at(pos_, n_, "", rec);
      if (s && rec.opcode != op(Opcode::kDataEnd)) s = fold_into_data_crc(rec);
      if (!s) return s;
      if (rec.opcode != op(Opcode::kMessageIndex)) {
        s = end_index_run();
        if (!s) return s;
      }
      std::size_t used = 0;   // content bytes the known fields took
      bool confirmed = true;  // whether rec's length is confirmed by its fields
      switch (rec.opcode) {
        case op(Opcode::kSchema):
          s = add_schema(rec, "", false, &used);
          break;
        case op(Opcode::kChannel):
          s = add_channel(rec, "", false, &used);
          break;
        case op(Opcode::kMessage): {
          MessageView m;
          s = decode_message_record(rec, "", m);
          if (s) add_loose_message(rec, m);
          confirmed = false;
          break;
        }
        case op(Opcode::kChunk):
          s = chunk(rec, &used);
          index_run_open_ = s.ok();
          break;
        case op(Opcode::kMessageIndex):
          s = message_index(rec, &used);
          break;
        case op(Opcode::kAttachment):
          s = attachment(rec, &used);
          break;
        case op(Opcode::kMetadata):
          s = metadata(rec, &used);
          break;
        case op(Opcode::kDataEnd):
          return data_end(rec);
        case op(Opcode::kHeader):
          return problem("second Header record " + at(rec.pos));
        case op(Opcode::kFooter):
          return problem("Footer record " + at(rec.pos) + " before the DataEnd record");
        default:
          if (!is_unknown_opcode(rec.opcode)) return not_allowed(rec, "the data section");
          confirmed = false;  // unknown record: skipped, its length taken on trust
          break;
      }
      if (!s) return s;
      if (rec.opcode != op(Opcode::kMessage)) open_run_ = false;
      if (!confirmed || used != rec.length) aligned_ = false;
      pos_ = rec.end();
    }
  }

  // The data section's CRC grows record by record as the pass reads them, so the
  // file is not read a second time for it. A record skipped unread (an unknown
  // one over kMaxRecordBytes) is read for it in blocks.
  Status fold_into_data_crc(const Record& rec) {
    if (rec.content == nullptr) return r_.bytes_.update_crc(&data_crc_, rec.pos, rec.end());
    data_crc_.update(rec.content - kRecordPrefixSize, static_cast<std::size_t>(rec.total()));
    return Status::Ok();
  }

  // A Message record outside any chunk extends the run of them it follows, up to
  // kMaxLooseRunBytes a segment (an unchunked file is held a piece at a time).
  void add_loose_message(const Record& rec, const MessageView& m) {
    if (open_run_ && rec.end() - r_.segments_.back().pos > kMaxLooseRunBytes) open_run_ = false;
    if (!open_run_) {
      Reader::Segment seg;
      seg.record_pos = seg.pos = rec.pos;
      seg.min_time = seg.max_time = m.log_time;
      r_.segments_.push_back(seg);
      run_crc_ = Crc32();
      open_run_ = true;
    }
    Reader::Segment& seg = r_.segments_.back();
    run_crc_.update(rec.content - kRecordPrefixSize, static_cast<std::size_t>(rec.total()));
    seg.crc = run_crc_.value();
    seg.size = rec.end() - seg.pos;
    seg.min_time = std::min(seg.min_time, m.log_time);
    seg.max_time = std::max(seg.max_time, m.log_time);
    ++seg.messages;
    all_.add(m.channel_id, 1, m.log_time, m.log_time);
  }

  // Every message so far survives damage found later.
  void trust_all() {
    trusted_ = r_.segments_.size();
    trusted_counts_ = all_;
  }

  Status attachment(const Record& rec, std::size_t* used) {
    Result<Attachment> a = decode_attachment(rec.content, rec.length, used);
    if (!a) return bad_record(rec, a.error());
    if (a->crc != 0) {
      const std::uint32_t actual = crc32(rec.content, *used - 4);
      if (actual != a->crc)
        return problem("Attachment '" + a->name + "' " + at(rec.pos) + ": CRC mismatch (stored " +
                       hex8(a->crc) + ", computed " + hex8(actual) + ")");
    }
    ++attachments_;
    return Status::Ok();
  }

  Status metadata(const Record& rec, std::size_t* used) {
    Result<Metadata> m = decode_metadata(rec.content, rec.length, used);
    if (!m) return bad_record(rec, m.error());
    ++metadata_;
    return Status::Ok();
  }

  Status data_end(const Record& rec) {
    Result<DataEnd> de = decode_data_end(rec.content, rec.length);
    if (!de) return bad_record(rec, de.error());
    if (de->data_section_crc != 0) {
      const std::uint32_t actual = data_crc_.value();
      if (actual != de->data_section_crc)
        return problem("data section CRC mismatch " + at(rec.pos) + " (DataEnd stores " +
                       hex8(de->data_section_crc) + ", computed " + hex8(actual) + ")");
      // Every byte before DataEnd is now vouched for, whatever the parse went through.
      trust_all();
      untrusted_schemas_.clear();
      untrusted_channels_.clear();
    }
    pos_ = rec.end();
    return Status::Ok();
  }

  struct Group {
    std::uint8_t opcode;
    std::uint64_t start, length;
  };

  // What the summary section holds, staged until it validated.
  struct Summary {
    std::uint64_t begin = 0;
    std::uint64_t offsets_begin = 0;  // 0: no Summary Offset section
    std::vector<Group> groups;
    std::vector<std::pair<std::uint64_t, ChunkIndex>> chunk_indexes;
    std::vector<std::pair<std::uint64_t, SummaryOffset>> summary_offsets;
    std::optional<Statistics> statistics;
    std::uint64_t statistics_pos = 0;
  };

  Status summary_and_footer() {
    Summary sum;
    sum.begin = pos_;
    Record footer_rec;
    Status s = summary_section(sum, footer_rec);
    if (!s) return s;
    Result<Footer> footer = footer_and_magic(footer_rec);
    if (!footer) return footer.error();
    s = check_footer(*footer, footer_rec.pos, sum);
    if (s) s = check_summary_offsets(sum.summary_offsets, sum.groups);
    if (s) s = check_chunk_indexes(sum.chunk_indexes);
    if (s && sum.statistics) s = check_statistics(*sum.statistics, sum.statistics_pos);
    if (!s) return s;
    adopt_summary(std::move(sum), *footer);
    return Status::Ok();
  }

  // The summary's records up to the Footer, whose record is left in `rec`.
  Status summary_section(Summary& sum, Record& rec) {
    for (;;) {
      if (pos_ == n_)
        return problem("file ends " + at(pos_) + " inside the summary, before the Footer");
      Status s = record_at(pos_, n_, "", rec);
      if (!s) return s;
      if (rec.opcode == op(Opcode::kFooter)) return Status::Ok();
      s = group_summary_record(rec, sum);
      if (s) s = summary_record(rec, sum);
      if (!s) return s;
      pos_ = rec.end();
    }
  }

  // The summary comes grouped by opcode with the Summary Offset section last;
  // the groups are what the SummaryOffset records describe.
  Status group_summary_record(const Record& rec, Summary& sum) const {
    const bool is_offset = rec.opcode == op(Opcode::kSummaryOffset);
    if (sum.offsets_begin != 0 && !is_offset)
      return problem(std::string(opcode_name(rec.opcode)) + " record " + at(rec.pos) +
                     " follows the Summary Offset section");
    if (is_offset) return Status::Ok();
    std::vector<Group>& groups = sum.groups;
    if (!groups.empty() && groups.back().opcode == rec.opcode) {
      groups.back().length += rec.total();
      return Status::Ok();
    }
    for (const Group& g : groups)
      if (g.opcode == rec.opcode)
        return problem("summary is not grouped by opcode: a second run of " +
                       std::string(opcode_name(rec.opcode)) + " records starts " + at(rec.pos));
    groups.push_back({rec.opcode, rec.pos, rec.total()});
    return Status::Ok();
  }

  Status summary_record(const Record& rec, Summary& sum) {
    switch (rec.opcode) {
      case op(Opcode::kSchema):
        return add_schema(rec, " in the summary", true);
      case op(Opcode::kChannel):
        return add_channel(rec, " in the summary", true);
      case op(Opcode::kChunkIndex): {
        Result<ChunkIndex> ci = decode_chunk_index(rec.content, rec.length);
        if (!ci) return bad_record(rec, ci.error());
        sum.chunk_indexes.emplace_back(rec.pos, std::move(*ci));
        return Status::Ok();
      }
      case op(Opcode::kStatistics): {
        if (sum.statistics) return problem("second Statistics record " + at(rec.pos));
        Result<Statistics> st = decode_statistics(rec.content, rec.length);
        if (!st) return bad_record(rec, st.error());
        sum.statistics = std::move(*st);
        sum.statistics_pos = rec.pos;
        return Status::Ok();
      }
      case op(Opcode::kSummaryOffset): {
        if (sum.offsets_begin == 0) sum.offsets_begin = rec.pos;
        Result<SummaryOffset> so = decode_summary_offset(rec.content, rec.length);
        if (!so) return bad_record(rec, so.error());
        sum.summary_offsets.emplace_back(rec.pos, *so);
        return Status::Ok();
      }
      case op(Opcode::kAttachmentIndex):
      case op(Opcode::kMetadataIndex):
        return Status::Ok();  // not used by earmag; their records were bounds-checked above
      default:
        if (!is_unknown_opcode(rec.opcode)) return not_allowed(rec, "the summary section");
        return Status::Ok();
    }
  }

  // The Footer record and the closing magic, which must end the file.
  Result<Footer> footer_and_magic(const Record& rec) const {
    if (rec.length != kFooterContentSize)
      return problem("Footer " + at(rec.pos) + " has length " + std::to_string(rec.length) +
                     ", expected " + std::to_string(kFooterContentSize));
    Result<Footer> footer = decode_footer(rec.content, rec.length);
    if (!footer) return bad_record(rec, footer.error());
    const std::uint64_t magic_pos = rec.end();
    const std::uint64_t tail = n_ - magic_pos;
    Result<const std::uint8_t*> magic = w_.view(magic_pos, std::min<std::uint64_t>(tail, kMagicSize));
    if (!magic) return magic.error();
    if (tail < kMagicSize || std::memcmp(*magic, kMagic, kMagicSize) != 0)
      return problem(tail < kMagicSize ? "truncated in the closing magic " + at(magic_pos)
                                       : "bad closing magic " + at(magic_pos));
    if (tail > kMagicSize)
      return problem(std::to_string(tail - kMagicSize) +
                     " unexpected bytes after the closing magic " + at(magic_pos + kMagicSize));
    return footer;
  }

  // The Footer's pointers at the summary and its CRC over it.
  Status check_footer(const Footer& footer, std::uint64_t footer_pos, const Summary& sum) const {
    const std::uint64_t summary_end = sum.offsets_begin != 0 ? sum.offsets_begin : footer_pos;
    const std::uint64_t want_start = summary_end > sum.begin ? sum.begin : 0;
    if (footer.summary_start != want_start)
      return problem("Footer " + at(footer_pos) + ": summary_start is " +
                     std::to_string(footer.summary_start) + ", but " +
                     (want_start != 0 ? "the summary starts " + at(want_start)
                                      : std::string("there is no summary section")));
    if (footer.summary_offset_start != sum.offsets_begin)
      return problem("Footer " + at(footer_pos) + ": summary_offset_start is " +
                     std::to_string(footer.summary_offset_start) + ", but " +
                     (sum.offsets_begin != 0
                          ? "the Summary Offset section starts " + at(sum.offsets_begin)
                          : std::string("there is no Summary Offset section")));
    if (footer.summary_crc != 0) {
      const std::uint64_t crc_end = footer_pos + kRecordPrefixSize + 8 + 8;
      Result<std::uint32_t> actual = r_.bytes_.crc(sum.begin, crc_end);
      if (!actual) return actual.error();
      if (*actual != footer.summary_crc)
        return problem("summary CRC mismatch " + at(footer_pos) + " (Footer stores " +
                       hex8(footer.summary_crc) + ", computed " + hex8(*actual) + ")");
    }
    return Status::Ok();
  }

  // Everything validated: the summary may now be trusted and exposed.
  void adopt_summary(Summary sum, const Footer& footer) {
    r_.schemas_.merge(summary_schemas_);
    r_.channels_.merge(summary_channels_);
    r_.statistics_ = std::move(sum.statistics);
    for (auto& [p, ci] : sum.chunk_indexes) r_.chunk_indexes_.push_back(std::move(ci));
    for (auto& [p, so] : sum.summary_offsets) r_.summary_offsets_.push_back(so);
    r_.footer_ = footer;
  }

  Status check_summary_offsets(const std::vector<std::pair<std::uint64_t, SummaryOffset>>& offsets,
                               const std::vector<Group>& groups) const {
    std::set<std::uint8_t> seen;
    for (const auto& entry : offsets) {
      // Named, not a structured binding: lambdas capture bindings only from C++20 (clang refuses).
      const std::uint64_t p = entry.first;
      const SummaryOffset& so = entry.second;
      const std::string name = "SummaryOffset " + at(p) + " for " + opcode_text(so.group_opcode);
      if (!seen.insert(so.group_opcode).second) return problem(name + " repeats that opcode");
      auto g = std::find_if(groups.begin(), groups.end(),
                            [&](const Group& x) { return x.opcode == so.group_opcode; });
      if (g == groups.end()) return problem(name + ": the summary has no records with that opcode");
      if (g->start != so.group_start || g->length != so.group_length)
        return problem(name + " says the group is " + std::to_string(so.group_length) + " bytes " +
                       at(so.group_start) + ", but it is " + std::to_string(g->length) + " bytes " +
                       at(g->start));
    }
    return Status::Ok();
  }

  Status check_chunk_indexes(
      const std::vector<std::pair<std::uint64_t, ChunkIndex>>& indexes) const {
    if (indexes.empty()) return Status::Ok();
    std::set<std::uint64_t> seen;
    for (const auto& entry : indexes) {
      const std::uint64_t p = entry.first;  // not a binding: captured below (C++17)
      const ChunkIndex& ci = entry.second;
      const std::string name = "ChunkIndex " + at(p);
      auto it = chunks_.find(ci.chunk_start_offset);
      if (it == chunks_.end())
        return problem(name + " points " + at(ci.chunk_start_offset) + ", where no Chunk starts");
      if (!seen.insert(ci.chunk_start_offset).second)
        return problem(name + " indexes the Chunk " + at(ci.chunk_start_offset) + " a second time");
      const ChunkInfo& c = it->second;
      auto field = [&](const char* what, std::uint64_t index_value, std::uint64_t actual) {
        return problem(name + ": " + what + " is " + std::to_string(index_value) +
                       ", but the Chunk " + at(ci.chunk_start_offset) + " has " +
                       std::to_string(actual));
      };
      if (ci.chunk_length != c.length) return field("chunk_length", ci.chunk_length, c.length);
      if (ci.message_start_time != c.start_time)
        return field("message_start_time", ci.message_start_time, c.start_time);
      if (ci.message_end_time != c.end_time)
        return field("message_end_time", ci.message_end_time, c.end_time);
      if (ci.compressed_size != c.records_size)
        return field("compressed_size", ci.compressed_size, c.records_size);
      if (ci.uncompressed_size != c.uncompressed_size)
        return field("uncompressed_size", ci.uncompressed_size, c.uncompressed_size);
      if (ci.compression != c.compression)
        return problem(name + ": compression '" + ci.compression + "' differs from the Chunk's");
      if (ci.message_index_length != c.index_length)
        return field("message_index_length", ci.message_index_length, c.index_length);
      if (ci.message_index_offsets != c.index_offsets)
        return problem(name +
                       ": message_index_offsets do not match the MessageIndex records "
                       "after the Chunk " +
                       at(ci.chunk_start_offset));
      for (const auto& [channel, offset] : ci.message_index_offsets)
        if (summary_channels_.count(channel) == 0 && r_.channels_.count(channel) == 0)
          return problem(name + " refers to channel " + std::to_string(channel) +
                         ", which has no Channel record");
    }
    if (seen.size() != chunks_.size())
      return problem("summary has ChunkIndex records for " + std::to_string(seen.size()) +
                     " of the " + std::to_string(chunks_.size()) + " chunks");
    return Status::Ok();
  }

  Status check_statistics(const Statistics& st, std::uint64_t p) const {
    const std::map<std::uint16_t, std::uint64_t>& counts = all_.per_channel;
    const std::uint64_t first = all_.first_time, last = all_.last_time;
    std::set<std::uint16_t> schema_ids, channel_ids;
    for (const auto& [id, s] : r_.schemas_) schema_ids.insert(id);
    for (const auto& [id, s] : summary_schemas_) schema_ids.insert(id);
    for (const auto& [id, c] : r_.channels_) channel_ids.insert(id);
    for (const auto& [id, c] : summary_channels_) channel_ids.insert(id);
    const std::string name = "Statistics " + at(p);
    auto field = [&](const char* what, std::uint64_t stated, std::uint64_t actual) {
      return problem(name + ": " + what + " is " + std::to_string(stated) + ", but the file has " +
                     std::to_string(actual));
    };
    if (st.message_count != all_.messages) return field("message_count", st.message_count, all_.messages);
    if (st.schema_count != schema_ids.size())
      return field("schema_count", st.schema_count, schema_ids.size());
    if (st.channel_count != channel_ids.size())
      return field("channel_count", st.channel_count, channel_ids.size());
    if (st.chunk_count != chunks_.size())
      return field("chunk_count", st.chunk_count, chunks_.size());
    if (st.attachment_count != attachments_)
      return field("attachment_count", st.attachment_count, attachments_);
    if (st.metadata_count != metadata_)
      return field("metadata_count", st.metadata_count, metadata_);
    if (st.message_start_time != first)
      return field("message_start_time", st.message_start_time, first);
    if (st.message_end_time != last) return field("message_end_time", st.message_end_time, last);
    if (!st.channel_message_counts.empty()) {
      // Channels without messages may be listed with 0 or left out.
      for (const auto& [channel, count] : st.channel_message_counts) {
        auto it = counts.find(channel);
        const std::uint64_t actual = it == counts.end() ? 0 : it->second;
        if (count != actual)
          return problem(name + ": channel " + std::to_string(channel) + " has " +
                         std::to_string(count) + " messages listed, but " + std::to_string(actual) +
                         " in the file");
      }
      for (const auto& [channel, count] : counts)
        if (st.channel_message_counts.count(channel) == 0)
          return problem(name + ": channel " + std::to_string(channel) + " with " +
                         std::to_string(count) +
                         " messages is missing from channel_message_counts");
    }
    return Status::Ok();
  }

  // Messages found so far: counts per channel and the log time range.
  struct Tally {
    std::uint64_t messages = 0;
    std::map<std::uint16_t, std::uint64_t> per_channel;
    std::uint64_t first_time = 0, last_time = 0;
    void add(std::uint16_t channel, std::uint64_t n, std::uint64_t min_time, std::uint64_t max_time) {
      if (messages == 0) first_time = last_time = min_time;
      first_time = std::min(first_time, min_time);
      last_time = std::max(last_time, max_time);
      messages += n;
      per_channel[channel] += n;
    }
  };

  Reader& r_;
  mutable Window w_;
  std::uint64_t n_;
  std::uint64_t pos_ = 0;
  bool not_mcap_ = false;
  bool index_run_open_ = false;
  static constexpr std::uint64_t kMaxLooseRunBytes = std::uint64_t{4} << 20;
  bool open_run_ = false;    // the last segment is a run of Message records still growing
  Crc32 run_crc_;            // of that run's bytes so far
  Crc32 data_crc_;           // of every byte before the current record
  bool aligned_ = true;      // every record length so far was confirmed
  std::size_t trusted_ = 0;  // leading segments that survive damage
  Tally all_, trusted_counts_;
  std::vector<std::uint16_t> untrusted_schemas_, untrusted_channels_;
  std::optional<LastChunk> last_chunk_;
  std::map<std::uint64_t, ChunkInfo> chunks_;
  std::map<std::uint16_t, Schema> summary_schemas_;
  std::map<std::uint16_t, Channel> summary_channels_;
  std::uint32_t attachments_ = 0;
  std::uint32_t metadata_ = 0;
};

Result<Reader> Reader::scan(Reader r, ReadOptions options) {
  Scanner scanner(r, options);
  Status s = scanner.run();
  if (!s) {
    if (!options.recover || scanner.not_mcap()) return s.error();
    r.damage_ = s.error();
  }
  return Result<Reader>(std::move(r));
}

Result<Reader> Reader::open(const std::string& path, ReadOptions options) {
  Result<RecordingBytes> bytes = RecordingBytes::open_file(path);
  if (!bytes) return bytes.error();
  Reader r;
  r.name_ = path;
  r.bytes_ = std::move(*bytes);
  return scan(std::move(r), options);
}

Result<Reader> Reader::from_memory(std::vector<std::uint8_t> bytes, std::string name,
                                   ReadOptions options) {
  Reader r;
  r.name_ = std::move(name);
  r.bytes_ = RecordingBytes::from_memory(std::move(bytes), r.name_);
  return scan(std::move(r), options);
}

// Reads segment `index` again and decodes its Message records into *messages
// (pointing into *buffer, or into the in-memory image). The scan validated these
// bytes; what is checked here is that they are still the same.
Status Reader::load(std::size_t index, bool by_log_time, std::vector<std::uint8_t>* buffer,
                    std::vector<MessageView>* messages) const {
  const Segment& seg = segments_[index];
  auto changed = [&](const std::string& what) {
    return make_error(name_ + ": the records " + at(seg.record_pos) + " " + what +
                      " since the file was opened (it changed while being read)");
  };
  const std::uint8_t* d = bytes_.memory();
  if (d != nullptr) {
    d += seg.pos;
  } else {
    if (Status s = bytes_.read(seg.pos, seg.size, buffer); !s) return s;
    d = buffer->data();
  }
  if (crc32(d, static_cast<std::size_t>(seg.size)) != seg.crc) return changed("fail their CRC");
  messages->clear();
  messages->reserve(static_cast<std::size_t>(seg.messages));
  for (std::uint64_t p = 0; p < seg.size;) {
    if (seg.size - p < kRecordPrefixSize) return changed("no longer parse");
    const std::uint8_t opcode = d[p];
    const std::uint64_t length = load_u64(d + p + 1);
    if (length > seg.size - p - kRecordPrefixSize) return changed("no longer parse");
    if (opcode == op(Opcode::kMessage)) {
      Result<MessageView> m = decode_message(d + p + kRecordPrefixSize, length);
      if (!m) return changed("no longer parse");
      messages->push_back(*m);
    }
    p += kRecordPrefixSize + length;
  }
  if (messages->size() != seg.messages) return changed("hold a different number of messages");
  if (by_log_time)
    std::stable_sort(messages->begin(), messages->end(),
                     [](const MessageView& a, const MessageView& b) { return a.log_time < b.log_time; });
  return Status::Ok();
}

std::optional<Reader::TimeRange> Reader::log_time_range() const {
  if (segments_.empty()) return std::nullopt;
  TimeRange t{segments_.front().min_time, segments_.front().max_time};
  for (const Segment& seg : segments_) {
    t.first = std::min(t.first, seg.min_time);
    t.last = std::max(t.last, seg.max_time);
  }
  return t;
}

Status Reader::for_each(Order order, const Visitor& visit) const {
  return order == Order::kFile ? for_each_in_file_order(visit) : for_each_by_log_time(visit);
}

Status Reader::for_each_in_file_order(const Visitor& visit) const {
  std::vector<std::uint8_t> buffer;
  std::vector<MessageView> messages;
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    if (Status s = load(i, false, &buffer, &messages); !s) return s;
    for (const MessageView& m : messages)
      if (!visit(m)) return Status::Ok();
  }
  return Status::Ok();
}

struct Reader::LoadedSegment {
  std::vector<std::uint8_t> buffer;
  std::vector<MessageView> messages;  // by log time
  std::size_t next = 0;
};

// A k-way merge: segments are opened in order of their first log time when the
// merge reaches it, so only segments whose time ranges overlap are held at once.
// Ties go to the earlier segment, and within one to the earlier record, which
// makes the order the stable sort of every message by log_time.
Status Reader::for_each_by_log_time(const Visitor& visit) const {
  std::vector<std::size_t> by_start(segments_.size());
  for (std::size_t i = 0; i < by_start.size(); ++i) by_start[i] = i;
  std::stable_sort(by_start.begin(), by_start.end(), [&](std::size_t a, std::size_t b) {
    return segments_[a].min_time < segments_[b].min_time;
  });
  using Head = std::pair<std::uint64_t, std::size_t>;  // (log_time, segment index)
  std::priority_queue<Head, std::vector<Head>, std::greater<Head>> heads;
  std::map<std::size_t, LoadedSegment> open;
  std::size_t next_start = 0;
  for (;;) {
    while (next_start < by_start.size() &&
           (heads.empty() || segments_[by_start[next_start]].min_time <= heads.top().first)) {
      const std::size_t i = by_start[next_start++];
      LoadedSegment& seg = open[i];
      if (Status s = load(i, true, &seg.buffer, &seg.messages); !s) return s;
      heads.push({seg.messages.front().log_time, i});
    }
    if (heads.empty()) return Status::Ok();
    const std::size_t i = heads.top().second;
    heads.pop();
    LoadedSegment& seg = open.at(i);
    if (!visit(seg.messages[seg.next++])) return Status::Ok();
    if (seg.next < seg.messages.size())
      heads.push({seg.messages[seg.next].log_time, i});
    else
      open.erase(i);
  }
}

std::vector<Message> Recording::sorted_by_log_time() const {
  std::vector<Message> sorted = messages;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const Message& a, const Message& b) { return a.log_time < b.log_time; });
  return sorted;
}

Result<Recording> Recording::copy_of(const Reader& reader) {
  Recording rec;
  rec.header = reader.header();
  rec.schemas = reader.schemas();
  rec.channels = reader.channels();
  rec.messages.reserve(static_cast<std::size_t>(reader.message_count()));
  const Status read = reader.for_each(Reader::Order::kFile, [&](const MessageView& m) {
    rec.messages.push_back(Message::copy_of(m));
    return true;
  });
  if (!read) return read.error();
  rec.statistics = reader.statistics();
  rec.damage = reader.damage();
  return rec;
}

Result<MessageCopies> copy_messages(const Reader& reader, Reader::Order order) {
  MessageCopies out;
  out.views.reserve(static_cast<std::size_t>(reader.message_count()));
  Status s = reader.for_each(order, [&](const MessageView& m) {
    MessageView v = m;
    v.data = nullptr;  // set below, once payloads stops moving
    out.views.push_back(v);
    out.payloads.insert(out.payloads.end(), m.data, m.data + m.size);
    return true;
  });
  if (!s) return s.error();
  std::size_t at_byte = 0;
  for (MessageView& v : out.views) {
    v.data = out.payloads.data() + at_byte;
    at_byte += v.size;
  }
  return out;
}

Result<Recording> read_all(const std::string& path, ReadOptions options) {
  Result<Reader> r = Reader::open(path, options);
  if (!r) return r.error();
  return Recording::copy_of(*r);
}

Result<Recording> read_all(std::vector<std::uint8_t> bytes, std::string name, ReadOptions options) {
  Result<Reader> r = Reader::from_memory(std::move(bytes), std::move(name), options);
  if (!r) return r.error();
  return Recording::copy_of(*r);
}

}  // namespace earmag::mcap
