// libFuzzer target: the MCAP reader (core/mcap/mcap_reader.h) on arbitrary
// bytes, strict and with recover, from memory and from a file read in 7-byte
// blocks (so records straddle every block boundary), and every message it then
// hands out in both orders. The two sources must agree exactly.
#include "mcap/mcap_reader.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <tuple>
#include <vector>

namespace {

using Seen = std::vector<std::tuple<uint16_t, uint64_t, size_t, int>>;

// What a reader yields, or nothing when it refused the bytes.
bool visit(const earmag::Result<earmag::mcap::Reader>& r, Seen* seen) {
  if (!r) return false;
  for (auto order : {earmag::mcap::Reader::Order::kFile, earmag::mcap::Reader::Order::kLogTime}) {
    const earmag::Status s = r->for_each(order, [&](const earmag::mcap::MessageView& m) {
      const int ends = m.size > 0 ? m.data[0] + m.data[m.size - 1] : -1;  // every view in its buffer (ASan)
      seen->emplace_back(m.channel_id, m.log_time, m.size, ends);
      return true;
    });
    if (!s) std::abort();  // the bytes did not change between open and for_each
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const int fd = ::memfd_create("fuzz.mcap", 0);
  if (fd < 0 || ::ftruncate(fd, 0) != 0 || ::pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) std::abort();
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  for (bool recover : {false, true}) {
    earmag::mcap::ReadOptions o;
    o.recover = recover;
    Seen from_memory, from_file;
    const bool m = visit(earmag::mcap::Reader::from_memory(std::vector<uint8_t>(data, data + size), "fuzz.mcap", o),
                         &from_memory);
    o.read_block_bytes = 7;
    const bool f = visit(earmag::mcap::Reader::open(path, o), &from_file);
    if (m != f || from_memory != from_file) std::abort();
  }
  return 0;
}
