// The leading fields of an earmag sample, read from its CDR bytes.
//
// The host moves samples as CDR bytes and never decodes them whole; to admit
// ids at capacity and to count a bridge's packet gaps it needs only what every
// keyed type puts first (its key string) and, for MagBatch and ImuBatch, the
// packet counter that follows. Reading those few bytes costs far less than a
// decode. Layout: XCDR1 (idl/, final types), a 4-byte encapsulation header
// whose second byte says the endianness, alignment counted from after it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace earmag::dds {

// The first member of the sample when it is a string (every keyed earmag
// type: device_id, user_id, entity_id or host_id), without its terminating
// NUL; nullopt for bytes that do not hold one.
std::optional<std::string_view> cdr_leading_string(const uint8_t* cdr, size_t size);

// MagBatch and ImuBatch begin alike: device_id, user_id, receive_time_ns,
// packet_sequence (idl/sensors.idl).
struct BatchHeader {
  std::string_view device_id;
  uint32_t packet_sequence = 0;
};
std::optional<BatchHeader> cdr_batch_header(const uint8_t* cdr, size_t size);

}  // namespace earmag::dds
