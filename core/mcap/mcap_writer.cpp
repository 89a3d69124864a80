#include "mcap/mcap_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

namespace earmag::mcap {
namespace {

std::string errno_text(int err) { return std::strerror(err); }

std::string parent_dir(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Makes the rename itself durable. Failures are ignored on purpose: some file systems
// refuse fsync on directories (EINVAL), and by now the complete file already carries
// its final name, so there is nothing the caller could do differently.
void sync_directory_of(const std::string& path) {
  const int dfd = ::open(parent_dir(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return;
  (void)::fsync(dfd);
  (void)::close(dfd);
}

}  // namespace

Result<Writer> Writer::open(const std::string& path, WriterOptions options) {
  if (options.chunk_size == 0) return make_error(path + ": chunk_size must be greater than 0");
  Writer w;
  w.path_ = path;
  w.options_ = std::move(options);
  const std::string part = w.part_path();
  // O_EXCL: a leftover .part is the only copy of an interrupted recording.
  w.fd_ = ::open(part.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (w.fd_ < 0) {
    const int err = errno;
    if (err == EEXIST) {
      return make_error(part +
                        ": already exists: it holds an interrupted recording; read it with "
                        "mcap::Reader and ReadOptions::recovering(), then move or remove it");
    }
    return make_error(part + ": cannot create: " + errno_text(err));
  }

  std::vector<std::uint8_t> start;
  encode_magic(start);
  encode_header(Header{w.options_.profile, w.options_.library}, start);
  Status s = w.write_bytes(start.data(), start.size(), true);
  if (!s) {
    // Nothing worth recovering was written; leaving the .part would only make the next
    // open() refuse to start.
    (void)::unlink(part.c_str());
    return s.error();
  }
  return Result<Writer>(std::move(w));
}

Writer::Writer(Writer&& other) noexcept { *this = std::move(other); }

Writer& Writer::operator=(Writer&& other) noexcept {
  if (this == &other) return *this;
  if (is_open()) (void)close();
  path_ = std::move(other.path_);
  options_ = std::move(other.options_);
  fd_ = std::exchange(other.fd_, -1);
  offset_ = std::exchange(other.offset_, 0);
  data_crc_ = other.data_crc_;
  schemas_ = std::move(other.schemas_);
  channels_ = std::move(other.channels_);
  next_schema_id_ = other.next_schema_id_;
  next_channel_id_ = other.next_channel_id_;
  chunk_ = std::move(other.chunk_);
  chunk_index_entries_ = std::move(other.chunk_index_entries_);
  chunk_start_time_ = other.chunk_start_time_;
  chunk_end_time_ = other.chunk_end_time_;
  chunk_indexes_ = std::move(other.chunk_indexes_);
  stats_ = std::move(other.stats_);
  return *this;
}

Writer::~Writer() {
  if (is_open()) (void)close();
}

Status Writer::closed_error() const {
  return make_error((path_.empty() ? std::string("mcap writer") : path_) + ": writer is closed");
}

void Writer::release() noexcept {
  if (fd_ >= 0) (void)::close(fd_);
  fd_ = -1;
}

Status Writer::fail(const std::string& what, int err) {
  release();
  return make_error(part_path() + ": " + what + ": " + errno_text(err));
}

Status Writer::write_bytes(const void* data, std::size_t size, bool in_data_section) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  std::size_t left = size;
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail("write failed at byte " + std::to_string(offset_ + (size - left)), errno);
    }
    if (n == 0) return fail("write made no progress", EIO);
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (in_data_section) data_crc_.update(data, size);
  offset_ += size;
  return Status::Ok();
}

Result<std::uint16_t> Writer::add_schema(const std::string& name, const std::string& encoding,
                                         const std::string& data) {
  return add_schema(name, encoding, std::vector<std::uint8_t>(data.begin(), data.end()));
}

Result<std::uint16_t> Writer::add_schema(const std::string& name, const std::string& encoding,
                                         const std::vector<std::uint8_t>& data) {
  if (!is_open()) return closed_error().error();
  if (next_schema_id_ == 0) return make_error(path_ + ": too many schemas (65535 at most)");
  if (data.size() > UINT32_MAX) return make_error(path_ + ": schema '" + name + "' is too large");
  Schema s{next_schema_id_, name, encoding, data};
  std::vector<std::uint8_t> rec;
  encode_schema(s, rec);
  // Written straight to the data section (not into the open chunk) so that even a
  // recording that never completes a chunk says what its channels carry.
  Status st = write_bytes(rec.data(), rec.size(), true);
  if (!st) return st.error();
  const std::uint16_t id = next_schema_id_++;  // wraps to 0 after 65535: "full"
  schemas_.emplace(id, std::move(s));
  return id;
}

Result<std::uint16_t> Writer::add_channel(std::uint16_t schema_id, const std::string& topic,
                                          const std::string& message_encoding,
                                          const std::map<std::string, std::string>& metadata) {
  if (!is_open()) return closed_error().error();
  if (schema_id != 0 && schemas_.count(schema_id) == 0)
    return make_error(path_ + ": add_channel('" + topic + "'): unknown schema id " +
                      std::to_string(schema_id));
  if (next_channel_id_ == 0) return make_error(path_ + ": too many channels (65535 at most)");
  Channel c{next_channel_id_, schema_id, topic, message_encoding, metadata};
  std::vector<std::uint8_t> rec;
  encode_channel(c, rec);
  Status st = write_bytes(rec.data(), rec.size(), true);
  if (!st) return st.error();
  const std::uint16_t id = next_channel_id_++;
  channels_.emplace(id, std::move(c));
  return id;
}

Status Writer::write_message(std::uint16_t channel_id, std::uint32_t sequence,
                             std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                             const void* data, std::size_t size) {
  if (!is_open()) return closed_error();
  if (channels_.count(channel_id) == 0)
    return make_error(path_ + ": write_message: unknown channel id " + std::to_string(channel_id));
  if (size > 0 && data == nullptr) return make_error(path_ + ": write_message: null data");

  const bool first_in_chunk = chunk_index_entries_.empty();
  chunk_index_entries_[channel_id].push_back({log_time_ns, chunk_.size()});
  encode_message(MessageView{channel_id, sequence, log_time_ns, publish_time_ns,
                             static_cast<const std::uint8_t*>(data), size},
                 chunk_);
  if (first_in_chunk) {
    chunk_start_time_ = chunk_end_time_ = log_time_ns;
  } else {
    chunk_start_time_ = std::min(chunk_start_time_, log_time_ns);
    chunk_end_time_ = std::max(chunk_end_time_, log_time_ns);
  }
  if (stats_.message_count == 0) {
    stats_.message_start_time = stats_.message_end_time = log_time_ns;
  } else {
    stats_.message_start_time = std::min(stats_.message_start_time, log_time_ns);
    stats_.message_end_time = std::max(stats_.message_end_time, log_time_ns);
  }
  ++stats_.message_count;
  ++stats_.channel_message_counts[channel_id];

  if (chunk_.size() >= options_.chunk_size) return write_chunk(false);
  return Status::Ok();
}

Status Writer::write_chunk(bool sync) {
  if (!chunk_.empty()) {
    Chunk c;
    c.message_start_time = chunk_start_time_;
    c.message_end_time = chunk_end_time_;
    c.uncompressed_size = chunk_.size();
    c.uncompressed_crc = crc32(chunk_.data(), chunk_.size());
    c.records = chunk_.data();
    c.records_size = chunk_.size();

    ChunkIndex ci;
    ci.message_start_time = c.message_start_time;
    ci.message_end_time = c.message_end_time;
    ci.chunk_start_offset = offset_;
    ci.compressed_size = c.records_size;
    ci.uncompressed_size = c.uncompressed_size;

    std::vector<std::uint8_t> prefix;
    encode_chunk_prefix(c, prefix);
    ci.chunk_length = prefix.size() + chunk_.size();
    Status s = write_bytes(prefix.data(), prefix.size(), true);
    if (s) s = write_bytes(chunk_.data(), chunk_.size(), true);
    if (!s) return s;

    // One MessageIndex per channel, in channel order, entries sorted by log_time as
    // indexed readers expect (stable, so equal times keep file order).
    std::vector<std::uint8_t> indexes;
    for (auto& [channel_id, entries] : chunk_index_entries_) {
      std::stable_sort(entries.begin(), entries.end(),
                       [](const MessageIndexEntry& a, const MessageIndexEntry& b) {
                         return a.log_time < b.log_time;
                       });
      ci.message_index_offsets[channel_id] = offset_ + indexes.size();
      encode_message_index(MessageIndex{channel_id, std::move(entries)}, indexes);
    }
    ci.message_index_length = indexes.size();
    s = write_bytes(indexes.data(), indexes.size(), true);
    if (!s) return s;

    chunk_indexes_.push_back(std::move(ci));
    ++stats_.chunk_count;
    // The buffer keeps its capacity for the next chunk, unless one huge message
    // inflated it far beyond the target.
    chunk_.clear();
    if (chunk_.capacity() > 2 * options_.chunk_size) chunk_.shrink_to_fit();
    chunk_index_entries_.clear();
  }
  if (sync && ::fdatasync(fd_) != 0) return fail("fdatasync failed", errno);
  return Status::Ok();
}

Status Writer::flush_chunk() {
  if (!is_open()) return closed_error();
  return write_chunk(true);
}

Status Writer::close() {
  if (!is_open()) return closed_error();
  Status s = write_chunk(false);
  if (!s) return s;

  std::vector<std::uint8_t> data_end;
  encode_data_end(DataEnd{data_crc_.value()}, data_end);
  s = write_bytes(data_end.data(), data_end.size(), false);
  if (!s) return s;

  // The summary is assembled in memory (it is small: a few records per channel and one
  // per chunk) so that group offsets and the summary CRC come out of one buffer.
  const std::uint64_t summary_start = offset_;
  std::vector<std::uint8_t> summary;
  std::vector<SummaryOffset> groups;
  auto group = [&](Opcode o, auto&& encode_all) {
    const std::size_t begin = summary.size();
    encode_all();
    if (summary.size() > begin)
      groups.push_back({op(o), summary_start + begin, summary.size() - begin});
  };
  group(Opcode::kSchema, [&] {
    for (const auto& [id, schema] : schemas_) encode_schema(schema, summary);
  });
  group(Opcode::kChannel, [&] {
    for (const auto& [id, channel] : channels_) encode_channel(channel, summary);
  });
  stats_.schema_count = static_cast<std::uint16_t>(schemas_.size());
  stats_.channel_count = static_cast<std::uint32_t>(channels_.size());
  group(Opcode::kStatistics, [&] { encode_statistics(stats_, summary); });
  group(Opcode::kChunkIndex, [&] {
    for (const auto& ci : chunk_indexes_) encode_chunk_index(ci, summary);
  });

  const std::uint64_t summary_offset_start = summary_start + summary.size();
  for (const auto& g : groups) encode_summary_offset(g, summary);

  // summary_crc covers the summary, the summary offsets, and the Footer up to and
  // including summary_offset_start, i.e. everything but the CRC field itself.
  encode_footer(Footer{summary_start, summary_offset_start, 0}, summary);
  const std::uint32_t summary_crc = crc32(summary.data(), summary.size() - 4);
  Encoder(summary).patch_u32(summary.size() - 4, summary_crc);
  encode_magic(summary);
  s = write_bytes(summary.data(), summary.size(), false);
  if (!s) return s;

  // Durable before visible: after a power loss the final name must never point at a
  // file whose blocks did not reach the disk.
  if (::fsync(fd_) != 0) return fail("fsync failed", errno);
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0) return make_error(part_path() + ": close failed: " + errno_text(errno));
  if (std::rename(part_path().c_str(), path_.c_str()) != 0)
    return make_error(part_path() + ": cannot rename to " + path_ + ": " + errno_text(errno));
  sync_directory_of(path_);
  return Status::Ok();
}

}  // namespace earmag::mcap
