// cdr_decode refuses what the IDL forbids, even where the generated code
// would let it through: over-long strings, over-long sequences, truncation,
// trailing garbage.
#include "earmag/messages.hpp"

#include <gtest/gtest.h>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>

// The largest single allocation this test binary made: a decoder that sizes a
// container from a length on the wire shows here before it fails.
namespace {
std::atomic<size_t> g_largest_allocation{0};
}  // namespace
void* operator new(size_t n) {
  size_t seen = g_largest_allocation.load();
  while (n > seen && !g_largest_allocation.compare_exchange_weak(seen, n)) {
  }
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
// Paired with the malloc above; GCC cannot see the pairing across the replacement.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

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

// Found by tests/fuzz/fuzz_cdr (regression input tests/fuzz/regressions/fuzz_cdr/):
// fastddsgen's code for a sequence of strings resized the vector to the
// length on the wire before reading a byte of it, so one 150-byte sample
// claiming millions of ids allocated hundreds of MB (2^32 of them: hundreds
// of GB). cmake/BoundGeneratedSequences.cmake bounds it first.
TEST(CdrDecode, ASequenceOfStringsLongerThanTheMessageIsRefusedBeforeAllocation) {
  msg::IngressDiagnostics d;
  d.host_id("h");
  d.topic("earmag/raw/mag");
  std::vector<uint8_t> bytes = cdr_encode(d);
  // The two last fields, both empty: refused's length, then worst's.
  ASSERT_GE(bytes.size(), 12u);
  const uint32_t claimed = 4'000'000;
  std::memcpy(bytes.data() + bytes.size() - 8, &claimed, 4);  // little-endian encapsulation (cdr_encode's)
  g_largest_allocation = 0;
  msg::IngressDiagnostics out;
  EXPECT_FALSE(cdr_decode(bytes.data(), bytes.size(), out));
  EXPECT_LT(g_largest_allocation.load(), 64u * 1024) << "the decoder allocated for the claimed length";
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
