// CRC-32 as MCAP uses it (the zlib / IEEE 802.3 polynomial, reflected, 0xEDB88320).
//
// MCAP protects chunk contents, the data section and the summary section with this
// checksum. It is implemented here rather than taken from zlib so earmag_mcap has no
// link dependency at all; the implementation is checked against zlib's published check
// value (crc32("123456789") == 0xCBF43926) in mcap_roundtrip_test.
//
// Usage, incrementally over several buffers:
//   Crc32 crc;
//   crc.update(header, header_size);
//   crc.update(body, body_size);
//   uint32_t value = crc.value();   // may be called at any point; update() may continue
// or in one go: uint32_t value = crc32(data, size);
//
// The class holds no pointers to the data it was given; it is a 4-byte value type.
#pragma once

#include <cstddef>
#include <cstdint>

namespace earmag::mcap {

class Crc32 {
 public:
  // Folds `size` bytes at `data` into the running checksum. `data` may be null when
  // size is 0.
  void update(const void* data, std::size_t size);
  // The checksum of every byte given so far (0 for no bytes, as zlib's crc32()).
  std::uint32_t value() const { return ~state_; }

 private:
  std::uint32_t state_ = 0xFFFFFFFFu;
};

// The checksum of one buffer.
std::uint32_t crc32(const void* data, std::size_t size);

}  // namespace earmag::mcap
