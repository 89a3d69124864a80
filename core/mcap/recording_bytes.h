// The bytes of one recording, read in pieces: what lets the Reader validate and
// play a file of any size in bounded memory.
//
// Why: a recording may be gigabytes (hours of many users), and reading it whole
// into memory, as the Reader once did, made `earmag eval` of a 1.8 GB file take
// 4.3 GB. The Reader's checks are one forward pass over records, and playing the
// messages needs one chunk at a time, so neither needs the whole image: this class
// hands out byte ranges by file offset, from an open file (pread) or from an
// in-memory image (tests, fuzzing).
//
// - RecordingBytes owns the descriptor (or the image). It is immutable and may be
//   read from several threads: read() fills the caller's buffer.
// - Window is a read-ahead cursor over it for one pass: view(pos, len) returns a
//   pointer to those bytes that stays valid until a view() outside the bytes
//   already buffered. A pass that walks records forward therefore reads the file
//   once, in blocks of at least `read_ahead` bytes, and holds one record (a chunk,
//   at most a few MiB as earmag writes them) plus one block.
//
// The size is taken when the file is opened; a read that finds fewer bytes (the
// file was truncated meanwhile) is an Error naming the offset, never a crash.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "mcap/crc32.h"
#include "util/result.h"

namespace earmag::mcap {

class RecordingBytes {
 public:
  // Opens a regular file (FIFOs and devices are refused with the reason).
  // Errors name `path` (or `name`) first, as every Reader message does.
  static Result<RecordingBytes> open_file(const std::string& path);
  static RecordingBytes from_memory(std::vector<std::uint8_t> image, std::string name);

  RecordingBytes() = default;  // no bytes
  RecordingBytes(RecordingBytes&& o) noexcept;
  RecordingBytes& operator=(RecordingBytes&& o) noexcept;
  RecordingBytes(const RecordingBytes&) = delete;
  RecordingBytes& operator=(const RecordingBytes&) = delete;
  ~RecordingBytes();

  std::uint64_t size() const { return size_; }
  // Bytes [pos, pos + len) into *out (resized to len). `pos + len` must not pass
  // size() (a programmer error); a failed or short read is an Error.
  Status read(std::uint64_t pos, std::uint64_t len, std::vector<std::uint8_t>* out) const;
  // Folds bytes [begin, end) into *crc, read in blocks; CRC-32 of them alone.
  Status update_crc(Crc32* crc, std::uint64_t begin, std::uint64_t end) const;
  Result<std::uint32_t> crc(std::uint64_t begin, std::uint64_t end) const;
  // The in-memory image, or nullptr for a file.
  const std::uint8_t* memory() const { return fd_ < 0 ? image_.data() : nullptr; }

 private:
  Status read_into(std::uint64_t pos, std::uint64_t len, std::uint8_t* out) const;

  std::string name_;
  int fd_ = -1;
  std::vector<std::uint8_t> image_;
  std::uint64_t size_ = 0;
};

class Window {
 public:
  // Reads at least `read_ahead` bytes at a time (> 0).
  Window(const RecordingBytes& bytes, std::uint64_t read_ahead) : bytes_(bytes), read_ahead_(read_ahead) {}

  // Bytes [pos, pos + len); pos + len <= size(). Valid until the next view() that
  // is not inside what is buffered.
  Result<const std::uint8_t*> view(std::uint64_t pos, std::uint64_t len);

 private:
  const RecordingBytes& bytes_;
  std::uint64_t read_ahead_;
  std::vector<std::uint8_t> buffer_;
  std::uint64_t buffer_pos_ = 0;
};

}  // namespace earmag::mcap
