/* A right-ABI plugin whose declarations are broken in every way the loader
 * checks: a port without a topic, a port of an unknown type, a parameter of
 * an unknown type, a duplicate parameter, a default outside its range. */
#include "earmag/plugin_abi.h"

static void* create(const earmag_host_api* host) { (void)host; return (void*)1; }
static void destroy(void* p) { (void)p; }
static int configure(void* p, const earmag_param* ps, uint32_t n) { (void)p; (void)ps; (void)n; return EARMAG_OK; }
static int nothing(void* p) { (void)p; return EARMAG_OK; }
static int on_data(void* p, earmag_handle h, const uint8_t* c, size_t n, const earmag_sample_info* i) {
  (void)p; (void)h; (void)c; (void)n; (void)i; return EARMAG_OK;
}
static int on_timer(void* p, earmag_handle h, int64_t t) { (void)p; (void)h; (void)t; return EARMAG_OK; }

static const earmag_param_decl params[] = {
    {"gain", 17, "1", 0, 1, "", "unknown type 17"},
    {"limit", EARMAG_PARAM_DOUBLE, "5", 0, 1, "", "default outside [0, 1]"},
    {"limit", EARMAG_PARAM_DOUBLE, "0.5", 0, 1, "", "duplicate"},
};
static const earmag_port_decl inputs[] = {{0, "earmag::msg::MagBatch", "no topic"}};
static const earmag_port_decl outputs[] = {{"out", "earmag::msg::NoSuchType", "unknown type"}};

static const earmag_plugin_v1 table = {
    .abi_version = EARMAG_PLUGIN_ABI_VERSION,
    .struct_size = sizeof(earmag_plugin_v1),
    .name = "bad_declarations",
    .version = "0.0.1",
    .params = params,
    .param_count = 3,
    .inputs = inputs,
    .input_count = 1,
    .outputs = outputs,
    .output_count = 1,
    .create = create,
    .destroy = destroy,
    .configure = configure,
    .activate = nothing,
    .deactivate = nothing,
    .cleanup = nothing,
    .on_data = on_data,
    .on_timer = on_timer,
};

__attribute__((visibility("default"))) const earmag_plugin_v1* earmag_plugin_entry(uint32_t host_abi) {
  (void)host_abi;
  return &table;
}
