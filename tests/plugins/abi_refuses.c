/* A plugin that declines to serve this host's ABI version (returns NULL). */
#include "earmag/plugin_abi.h"

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  (void)host_abi;
  return 0;
}
