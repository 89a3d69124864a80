/* A plugin linked without -Wl,--no-undefined that needs a symbol nobody
 * provides: dlopen(RTLD_NOW) must fail and the host must name the symbol. */
#include "earmag/plugin_abi.h"

extern int earmag_symbol_that_does_not_exist(void);

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  static const earmag_plugin_v1 table = {.abi_version = EARMAG_PLUGIN_ABI_VERSION};
  return earmag_symbol_that_does_not_exist() + (int)host_abi > 0 ? &table : &table;
}
