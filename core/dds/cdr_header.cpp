#include "dds/cdr_header.h"

#include <cstring>

namespace earmag::dds {
namespace {

// A cursor over the CDR body (after the 4-byte encapsulation header).
class Cursor {
 public:
  Cursor(const uint8_t* cdr, size_t size) : body_(cdr + 4), size_(size - 4), little_(cdr[1] == 1) {}

  bool u32(uint32_t& v) { return fixed(v, 4); }
  bool u64(uint64_t& v) { return fixed(v, 8); }
  bool string(std::string_view& s) {
    uint32_t len = 0;
    if (!u32(len) || len == 0 || len > size_ - pos_) return false;
    if (body_[pos_ + len - 1] != 0) return false;  // CDR strings carry their NUL
    s = std::string_view(reinterpret_cast<const char*>(body_ + pos_), len - 1);
    pos_ += len;
    return true;
  }

 private:
  template <typename T>
  bool fixed(T& v, size_t align) {
    pos_ = (pos_ + align - 1) / align * align;
    if (pos_ + sizeof(T) > size_) return false;
    uint8_t b[sizeof(T)];
    std::memcpy(b, body_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    v = 0;
    for (size_t i = 0; i < sizeof(T); ++i)
      v |= static_cast<T>(b[little_ ? i : sizeof(T) - 1 - i]) << (8 * i);
    return true;
  }

  const uint8_t* body_;
  size_t size_;
  bool little_;
  size_t pos_ = 0;
};

// Plain CDR, big (00 00) or little (00 01) endian: what Fast CDR writes for
// final types. Anything else is not read.
bool plausible(const uint8_t* cdr, size_t size) {
  return cdr != nullptr && size >= 8 && cdr[0] == 0 && cdr[1] <= 1;
}

}  // namespace

std::optional<std::string_view> cdr_leading_string(const uint8_t* cdr, size_t size) {
  if (!plausible(cdr, size)) return std::nullopt;
  Cursor c(cdr, size);
  std::string_view s;
  if (!c.string(s)) return std::nullopt;
  return s;
}

std::optional<BatchHeader> cdr_batch_header(const uint8_t* cdr, size_t size) {
  if (!plausible(cdr, size)) return std::nullopt;
  Cursor c(cdr, size);
  BatchHeader h;
  std::string_view user;
  uint64_t receive_time = 0;
  if (!c.string(h.device_id) || !c.string(user) || !c.u64(receive_time) || !c.u32(h.packet_sequence))
    return std::nullopt;
  return h;
}

}  // namespace earmag::dds
