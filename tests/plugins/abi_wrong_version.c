/* A plugin built for a future ABI: the host must refuse it with "ABI mismatch". */
#include "earmag/plugin_abi.h"

static const earmag_plugin_v1 table = {
    .abi_version = 99,
    .struct_size = sizeof(earmag_plugin_v1),
    .name = "abi_wrong_version",
    .version = "0.0.1",
};

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  (void)host_abi;
  return &table;
}
