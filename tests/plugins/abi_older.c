/* A plugin as an SDK of an older ABI builds it: it serves only the host ABI it
 * was built for (3) and refuses every other. The host must name both ABIs. */
#include "earmag/plugin_abi.h"

static const earmag_plugin_v1 table = {
    .abi_version = 3,
    .struct_size = sizeof(earmag_plugin_v1),
    .name = "abi_older",
    .version = "0.0.1",
};

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  return host_abi == 3 ? &table : 0;
}
