// Every earmag message type, and the traits that name them on the wire.
//
// A plugin includes this (through earmag/plugin.hpp) to get the generated C++
// classes of the IDL in idl/. MsgTraits<T>::type_name is the IDL type name the
// host uses to find the DDS type support; cdr_encode/cdr_decode turn a message
// into the CDR bytes that cross the plugin ABI.
#pragma once

#include <earmag/msg/calibration.h>
#include <earmag/msg/diagnostics.h>
#include <earmag/msg/heading.h>
#include <earmag/msg/phone.h>
#include <earmag/msg/sensors.h>
#include <earmag/msg/truth.h>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>

#include <cstdint>
#include <string>
#include <vector>

namespace earmag::sdk {

template <typename T>
struct MsgTraits;  // undefined for non-earmag types: a compile error names the type

#define EARMAG_MSG_TRAIT(T)                                          \
  template <>                                                        \
  struct MsgTraits<::earmag::msg::T> {                               \
    static constexpr const char* type_name = "earmag::msg::" #T;     \
  }
EARMAG_MSG_TRAIT(MagBatch);
EARMAG_MSG_TRAIT(ImuBatch);
EARMAG_MSG_TRAIT(PhoneState);
EARMAG_MSG_TRAIT(PhoneEvent);
EARMAG_MSG_TRAIT(AlignmentCandidate);
EARMAG_MSG_TRAIT(CalibrationReference);
EARMAG_MSG_TRAIT(Calibration);
EARMAG_MSG_TRAIT(CalibrationHealth);
EARMAG_MSG_TRAIT(InterferenceModel);
EARMAG_MSG_TRAIT(Heading);
EARMAG_MSG_TRAIT(HeadingBatch);
EARMAG_MSG_TRAIT(FusedHeading);
EARMAG_MSG_TRAIT(FusedHeadingBatch);
EARMAG_MSG_TRAIT(Orientation);
EARMAG_MSG_TRAIT(GroundTruth);
EARMAG_MSG_TRAIT(Diagnostics);
EARMAG_MSG_TRAIT(IngressDiagnostics);
#undef EARMAG_MSG_TRAIT

// Sequence bounds of the IDL, which the generated code does not enforce on
// decode (idl/sensors.idl, idl/heading.idl, idl/diagnostics.idl).
inline bool within_sequence_bounds(const msg::MagBatch& m) { return m.samples().size() <= 32; }
inline bool within_sequence_bounds(const msg::ImuBatch& m) { return m.samples().size() <= 32; }
inline bool within_sequence_bounds(const msg::HeadingBatch& m) { return m.headings().size() <= 32; }
inline bool within_sequence_bounds(const msg::FusedHeadingBatch& m) { return m.headings().size() <= 32; }
inline bool within_sequence_bounds(const msg::Diagnostics& m) { return m.rejected().size() <= 32; }
inline bool within_sequence_bounds(const msg::IngressDiagnostics& m) {
  return m.refused().size() <= 16 && m.worst().size() <= 16;
}
template <typename T>
bool within_sequence_bounds(const T&) { return true; }

// Whether every heading of a batch belongs to the batch's device and user, as
// the heading stage writes them. A reader refuses (and counts) a batch that
// mixes devices: ownership and content filters act on the batch's key only.
inline bool headings_match_batch(const msg::HeadingBatch& b) {
  for (const auto& h : b.headings())
    if (h.device_id() != b.device_id() || h.user_id() != b.user_id()) return false;
  return true;
}

// Serializes msg as XCDR1 with the encapsulation header into out (resized).
template <typename T>
void cdr_encode(const T& msg, std::vector<uint8_t>& out) {
  out.resize(T::getCdrSerializedSize(msg) + 4);
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(out.data()), out.size());
  eprosima::fastcdr::Cdr ser(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN,
                             eprosima::fastcdr::Cdr::DDS_CDR);
  ser.serialize_encapsulation();
  msg.serialize(ser);
  out.resize(ser.getSerializedDataLength());
}

template <typename T>
std::vector<uint8_t> cdr_encode(const T& msg) {
  std::vector<uint8_t> out;
  cdr_encode(msg, out);
  return out;
}

// Deserializes CDR bytes (with encapsulation header). Returns false, leaving
// msg unspecified, when the bytes are truncated or malformed, or break the
// IDL's bounds: a string longer than its bound (the generated code would cut
// it silently), a sequence longer than its bound, or trailing bytes.
template <typename T>
bool cdr_decode(const uint8_t* data, size_t size, T& msg) {
  if (data == nullptr || size < 4 || size > T::getMaxCdrSerializedSize() + 4) return false;
  // Fast CDR reads through a non-const buffer but does not write to it.
  eprosima::fastcdr::FastBuffer buffer(const_cast<char*>(reinterpret_cast<const char*>(data)), size);
  eprosima::fastcdr::Cdr deser(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN,
                               eprosima::fastcdr::Cdr::DDS_CDR);
  try {
    deser.read_encapsulation();
    msg.deserialize(deser);
  } catch (const eprosima::fastcdr::exception::Exception&) {
    return false;
  } catch (const std::exception&) {
    return false;
  }
  // Re-measuring the decoded message catches what decoding let through: a
  // truncated string or an over-long sequence changes the size. Up to 3 bytes
  // of final alignment padding are allowed (other DDS vendors add them).
  const size_t consumed = deser.getSerializedDataLength();
  const size_t expected = T::getCdrSerializedSize(msg) + 4;
  if (consumed != expected || size - consumed > 3) return false;
  return within_sequence_bounds(msg);
}

}  // namespace earmag::sdk
