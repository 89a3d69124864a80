// libFuzzer target: the simulator's scenario files (core/sim/scenario.h,
// parse_scenario_yaml) on arbitrary YAML text.
#include "sim/scenario.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)earmag::sim::parse_scenario_yaml(text, "fuzz.yaml");
  return 0;
}
