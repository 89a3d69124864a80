// libFuzzer target: the WMM coefficient file parser (core/wmm/wmm.h,
// Model::from_cof_text), then one field evaluation from whatever model it
// accepts.
#include "wmm/wmm.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto m = earmag::wmm::Model::from_cof_text(text, "fuzz.COF");
  if (m) (void)m->evaluate({52.2, 0.12, 0.0}, m->epoch() + 1.0);
  return 0;
}
