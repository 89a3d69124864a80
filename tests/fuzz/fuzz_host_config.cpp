// libFuzzer target: the host config parser (core/config/host_config.h) on
// arbitrary YAML text. Any input must give a config or an error, never a
// crash, a hang or undefined behaviour (ASan, UBSan).
#include "config/host_config.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)earmag::config::parse_host_config(text, "/nonexistent/fuzz.yaml");
  return 0;
}
