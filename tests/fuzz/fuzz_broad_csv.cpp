// libFuzzer target: the BROAD trial CSV reader (core/broad/trial_csv.h) on
// arbitrary text.
#include "broad/trial_csv.h"

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  (void)earmag::broad::parse_trial_csv(in, "fuzz.csv");
  return 0;
}
