// libFuzzer target: the MCAP reader (core/mcap/mcap_reader.h) on arbitrary
// bytes, strict and with recover, and every message it then hands out.
#include "mcap/mcap_reader.h"

#include <cstddef>
#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  for (bool recover : {false, true}) {
    earmag::mcap::ReadOptions o;
    o.recover = recover;
    auto r = earmag::mcap::Reader::from_memory(std::vector<uint8_t>(data, data + size), "fuzz.mcap", o);
    if (!r) continue;
    uint64_t bytes = 0;
    for (const auto& m : r->messages_by_log_time()) bytes += m.size;  // every view within the buffer (ASan)
    for (const auto& m : r->messages())
      if (m.size > 0) bytes += m.data[0] + m.data[m.size - 1];
    (void)bytes;
  }
  return 0;
}
