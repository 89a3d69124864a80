/* The earmag plugin ABI: the C boundary between the host and a stage plugin.
 *
 * Why C: plugins are built out of tree, by partners, with their own compilers
 * and at their own pace. A C boundary of plain structs and function pointers
 * keeps them loadable across compiler versions and standard libraries; the C++
 * SDK (earmag/plugin.hpp) wraps it so that a plugin author writes a class and
 * one registration macro and never touches this file.
 *
 * How it works: a plugin shared object exports one symbol,
 * EARMAG_PLUGIN_ENTRY_NAME. The host calls it with its own ABI version; it
 * returns a pointer to a static earmag_plugin_v1 table (owned by the plugin,
 * valid until dlclose). The host checks abi_version first, then that every
 * function pointer is present (reporting all missing ones at once), then drives
 * the lifecycle: create -> configure -> activate -> (on_data | on_timer)* ->
 * deactivate -> cleanup -> destroy.
 *
 * Messages cross the boundary as CDR bytes (XCDR1, with the 4-byte
 * encapsulation header, exactly as on the DDS wire), so neither side depends on
 * the other's C++ object layout.
 *
 * Threading: the host never calls into one plugin instance from two threads at
 * once. All calls for an instance (lifecycle, data, timers) are serialized.
 * Host API functions may be called from inside any plugin call.
 *
 * Compatibility within one ABI version: the two tables below only ever grow at
 * their end, and each says its size (struct_size). A host serves a plugin whose
 * table is shorter (an older SDK: it lacks the newer fields); the SDK refuses a
 * host whose table is shorter than the one it was built with (an older host
 * cannot serve what it calls). Anything else changed bumps
 * EARMAG_PLUGIN_ABI_VERSION. Added in SDK 1.1: host_setting and host_settings.
 *
 * Errors: a plugin call returns EARMAG_OK or EARMAG_FAILED; before failing it
 * should call host->set_error(ctx, "message"). A failing on_data/on_timer puts
 * the instance into the error state: it is isolated, counted on diagnostics,
 * and the rest of the host keeps running.
 */
#ifndef EARMAG_PLUGIN_ABI_H
#define EARMAG_PLUGIN_ABI_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bumped on any incompatible change of the tables below or of the IDL types. */
#define EARMAG_PLUGIN_ABI_VERSION 4u
#define EARMAG_PLUGIN_ENTRY_NAME "earmag_plugin_entry"

#define EARMAG_OK 0
#define EARMAG_FAILED 1

typedef uint32_t earmag_handle; /* reader, writer or timer id, unique per instance */

typedef enum earmag_param_type {
  EARMAG_PARAM_BOOL = 0,
  EARMAG_PARAM_INT = 1,
  EARMAG_PARAM_DOUBLE = 2,
  EARMAG_PARAM_STRING = 3
} earmag_param_type;

/* One declared parameter. The host validates the config against these before
 * configure: unknown names, wrong types and values outside [min, max] are
 * configuration errors naming file and line. */
typedef struct earmag_param_decl {
  const char* name;
  uint32_t type;             /* an earmag_param_type; a fixed-size field, whatever the enum size */
  const char* default_value; /* textual: "true", "42", "0.5", "text" */
  double min_value;          /* numeric types only; ignored when min > max */
  double max_value;
  const char* unit;          /* "deg", "s", "uT", "" */
  const char* description;
} earmag_param_decl;

/* One declared input or output: a logical topic name ("raw/mag") and the IDL
 * type ("earmag::msg::MagBatch"). The host maps it through the config's
 * namespace and remaps to the DDS topic. */
typedef struct earmag_port_decl {
  const char* topic;
  const char* type_name;
  const char* description;
} earmag_port_decl;

/* A resolved parameter: every declared parameter is passed, with its default
 * when the config does not set it. Strings are owned by the host and valid for
 * the duration of the configure call. */
typedef struct earmag_param {
  const char* name;
  const char* value;
} earmag_param;

typedef struct earmag_sample_info {
  int64_t source_time_ns;  /* DDS source timestamp (or log time in replay), UNIX ns */
  int64_t receive_time_ns; /* when the host received it, host clock, UNIX ns */
} earmag_sample_info;

#define EARMAG_LOG_DEBUG 0
#define EARMAG_LOG_INFO 1
#define EARMAG_LOG_WARN 2
#define EARMAG_LOG_ERROR 3

/* What the host offers a plugin instance. Owned by the host, valid from create
 * until destroy returns. All strings passed in are copied. */
typedef struct earmag_host_api {
  uint32_t abi_version;
  uint32_t struct_size;
  void* ctx; /* pass back as the first argument of every call */

  /* Subscribe to a declared input. Data arrive through on_data with the id. */
  int (*open_reader)(void* ctx, const char* topic, const char* type_name, earmag_handle* out_id);
  /* Create a writer on a declared output. */
  int (*open_writer)(void* ctx, const char* topic, const char* type_name, earmag_handle* out_id);
  /* Publish CDR bytes on a writer. Suppressed (and counted) unless active. */
  int (*write)(void* ctx, earmag_handle writer, const uint8_t* cdr, size_t size);
  /* The only clock a plugin may read: system time live, sample time in lockstep replay. UNIX ns. */
  int64_t (*now_ns)(void* ctx);
  /* A periodic timer on the host clock; fires through on_timer. period > 0. */
  int (*add_timer)(void* ctx, int64_t period_ns, earmag_handle* out_id);
  /* Count an input the plugin rejected, by a short reason ("nan", "unknown_device"). */
  void (*count_reject)(void* ctx, const char* reason);
  void (*log)(void* ctx, int level, const char* message);
  /* Detail for the failure the current call is about to return. */
  void (*set_error)(void* ctx, const char* message);
  /* The instance name from the config. */
  const char* (*instance_name)(void* ctx);
  /* SDK 1.1. A host-wide setting by its dotted name ("site.latitude_deg",
   * "limits.max_field_ut"): the config's site: and limits: blocks, which hold
   * what every plugin of the host shares. The value as text (validated by the
   * host against the SDK's declaration of the setting), or NULL when the config
   * does not set it. Owned by the host, valid until destroy. */
  const char* (*host_setting)(void* ctx, const char* name);
} earmag_host_api;

typedef struct earmag_plugin_v1 {
  uint32_t abi_version; /* must equal the host's EARMAG_PLUGIN_ABI_VERSION */
  uint32_t struct_size; /* sizeof(earmag_plugin_v1) as the plugin saw it */
  const char* name;     /* library name, e.g. "heading" */
  const char* version;  /* semantic version of the plugin */
  const char* description;

  const earmag_param_decl* params;
  uint32_t param_count;
  const earmag_port_decl* inputs;
  uint32_t input_count;
  const earmag_port_decl* outputs;
  uint32_t output_count;

  /* Returns an instance, or NULL after host->set_error. */
  void* (*create)(const earmag_host_api* host);
  void (*destroy)(void* instance);
  int (*configure)(void* instance, const earmag_param* params, uint32_t param_count);
  int (*activate)(void* instance);
  int (*deactivate)(void* instance);
  int (*cleanup)(void* instance);
  int (*on_data)(void* instance, earmag_handle reader, const uint8_t* cdr, size_t size,
                 const earmag_sample_info* info);
  int (*on_timer)(void* instance, earmag_handle timer, int64_t now_ns);

  /* SDK 1.1. The host-wide setting blocks the plugin reads through
   * host->host_setting, comma-separated ("site,limits"), or NULL for none: what
   * `earmag plugins` lists and the host warns about when its config leaves one
   * unset. A host reads it only when struct_size covers it. */
  const char* host_settings;
} earmag_plugin_v1;

/* The size of an SDK 1.0 table: the shortest a host of this ABI accepts. */
#define EARMAG_PLUGIN_V1_0_SIZE offsetof(earmag_plugin_v1, host_settings)

/* The exported entry point: returns the table, or NULL if the plugin cannot
 * serve a host of this ABI version. */
typedef const earmag_plugin_v1* (*earmag_plugin_entry_fn)(uint32_t host_abi_version);

#ifdef __cplusplus
}
#endif

#endif /* EARMAG_PLUGIN_ABI_H */
