// libFuzzer target: CDR decoding of every earmag message type (the message
// catalogue's decoders, core/msgs/message_catalog.h, as `earmag echo` and
// the recorder use them). The first byte picks the type, the rest is the
// sample's bytes.
#include "msgs/message_catalog.h"

#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

// With EARMAG_FUZZ_WRITE_SEEDS=DIR set, writes one seed per type (its index
// byte and a default sample's CDR, through the type's own type support) and
// exits: how tests/fuzz/corpus/fuzz_cdr was made.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* dir = std::getenv("EARMAG_FUZZ_WRITE_SEEDS");
  if (dir == nullptr) return 0;
  const auto& types = earmag::msgs::all_types();
  for (size_t i = 0; i < types.size(); ++i) {
    auto ts = types[i].make_type_support();
    void* sample = ts->createData();
    eprosima::fastrtps::rtps::SerializedPayload_t payload(ts->getSerializedSizeProvider(sample)());
    if (ts->serialize(sample, &payload)) {
      const std::string path = std::string(dir) + "/" + (types[i].type_name + 13) + ".bin";  // after "earmag::msg::"
      if (FILE* f = std::fopen(path.c_str(), "wb")) {
        const unsigned char index = static_cast<unsigned char>(i);
        std::fwrite(&index, 1, 1, f);
        std::fwrite(payload.data, 1, payload.length, f);
        std::fclose(f);
      }
    }
    ts->deleteData(sample);
  }
  std::exit(0);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& types = earmag::msgs::all_types();
  if (size < 1 || types.empty()) return 0;
  const auto& type = types[data[0] % types.size()];
  (void)type.to_json(data + 1, size - 1);
  return 0;
}
