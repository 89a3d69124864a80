/* A right-ABI plugin whose table lacks activate, on_data and on_timer: the
 * host must list all three in one message. */
#include "earmag/plugin_abi.h"

static void* create(const earmag_host_api* host) { (void)host; return (void*)1; }
static void destroy(void* p) { (void)p; }
static int configure(void* p, const earmag_param* ps, uint32_t n) { (void)p; (void)ps; (void)n; return EARMAG_OK; }
static int nothing(void* p) { (void)p; return EARMAG_OK; }

static const earmag_plugin_v1 table = {
    .abi_version = EARMAG_PLUGIN_ABI_VERSION,
    .struct_size = sizeof(earmag_plugin_v1),
    .name = "missing_symbols",
    .version = "0.0.1",
    .create = create,
    .destroy = destroy,
    .configure = configure,
    .deactivate = nothing,
    .cleanup = nothing,
};

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  (void)host_abi;
  return &table;
}
