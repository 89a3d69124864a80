// cdr_decode refuses what the IDL forbids, even where the generated code
// would let it through: over-long strings, over-long sequences, truncation,
// trailing garbage.
#include "earmag/messages.hpp"

#include <gtest/gtest.h>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

namespace earmag::sdk {
namespace {

// Hand-encodes a MagBatch whose device_id and sample count are free, as a
// faulty or hostile bridge could send it.
std::vector<uint8_t> raw_batch(const std::string& device_id, uint32_t samples) {
  std::vector<uint8_t> buf(64 + device_id.size() + samples * 24 + 64);
  eprosima::fastcdr::FastBuffer fb(reinterpret_cast<char*>(buf.data()), buf.size());
  eprosima::fastcdr::Cdr ser(fb, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  ser.serialize_encapsulation();
  ser << device_id << std::string("u") << static_cast<int64_t>(1) << static_cast<uint32_t>(2)
      << false << false << 0.0f;
  ser << samples;
  for (uint32_t i = 0; i < samples; ++i) ser << static_cast<int64_t>(i) << 1.0f << 2.0f << 3.0f;
  buf.resize(ser.getSerializedDataLength());
  return buf;
}

TEST(CdrDecode, RoundTrip) {
  msg::MagBatch b;
  b.device_id("u/left");
  b.samples().resize(32);
  const auto bytes = cdr_encode(b);
  msg::MagBatch out;
  ASSERT_TRUE(cdr_decode(bytes.data(), bytes.size(), out));
  EXPECT_EQ(out.device_id().to_string(), "u/left");
  EXPECT_EQ(out.samples().size(), 32u);
}

TEST(CdrDecode, HandEncodingMatchesGenerated) {
  const auto bytes = raw_batch("u/left", 3);
  msg::MagBatch out;
  ASSERT_TRUE(cdr_decode(bytes.data(), bytes.size(), out));
  EXPECT_EQ(out.samples().size(), 3u);
  EXPECT_EQ(out.samples()[2].z_ut(), 3.0f);
}

TEST(CdrDecode, OverlongStringRejected) {
  // 200 characters into a string<64>: the generated code would cut it.
  const auto bytes = raw_batch(std::string(200, 'x'), 1);
  msg::MagBatch out;
  EXPECT_FALSE(cdr_decode(bytes.data(), bytes.size(), out));
}

TEST(CdrDecode, OverlongSequenceRejected) {
  msg::MagBatch out;
  const auto ok = raw_batch("u/left", 32);
  EXPECT_TRUE(cdr_decode(ok.data(), ok.size(), out));
  const auto too_many = raw_batch("u/left", 33);
  EXPECT_FALSE(cdr_decode(too_many.data(), too_many.size(), out));
  const auto huge = raw_batch("u/left", 1000);
  EXPECT_FALSE(cdr_decode(huge.data(), huge.size(), out));
}

TEST(CdrDecode, TruncatedAndTrailingRejected) {
  auto bytes = raw_batch("u/left", 2);
  msg::MagBatch out;
  for (size_t cut = 0; cut < bytes.size(); ++cut)
    EXPECT_FALSE(cdr_decode(bytes.data(), cut, out)) << "cut at " << cut;
  bytes.insert(bytes.end(), 8, 0xAB);
  EXPECT_FALSE(cdr_decode(bytes.data(), bytes.size(), out));
  EXPECT_FALSE(cdr_decode<msg::MagBatch>(nullptr, 10, out));
}

}  // namespace
}  // namespace earmag::sdk
