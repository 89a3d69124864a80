// The host configuration file: what `earmag run --config FILE` reads.
//
// A host config is YAML and is validated completely before anything starts:
// unknown keys, wrong types, bad values, duplicate instance names and plugins
// that cannot be found are errors naming the file and line
// ("gateway.yaml:14: plugin 'headng' not found (...)"). Plugin parameters are
// checked against the plugin's own declarations once its library is loaded
// (resolve_params). docs/configuration.md describes every key.
//
//   host:
//     id: gateway-1
//     domain_id: 0
//     profile_file: profiles/udp_loopback.xml   # relative to this file
//     namespace: earmag
//     capacity: { devices: 1024, users: 512 }
//   plugins:
//     - name: heading
//       plugin: heading                         # or a path to a .so
//       params: { gravity_time_constant_s: 0.5 }
//       remap: { raw/mag: bridge/raw/mag }
#pragma once

#include "dds/capacity.h"
#include "dds/user_shard.h"
#include "earmag/plugin_abi.h"
#include "util/result.h"

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace earmag::config {

struct PluginConfig {
  std::string name;          // instance name, unique in the host
  std::string plugin;        // as written in the config
  std::string library_path;  // resolved, existing file
  YAML::Node params;         // map (possibly empty); values checked by resolve_params
  std::map<std::string, std::string> remaps;
  std::map<std::string, std::string> remap_where;  // remap key -> "file:line"
  std::string where;         // "file:line" of the entry, for messages
};

struct HostConfig {
  std::string file;            // the config file as given
  std::string host_id;         // default: the machine's host name
  uint32_t domain_id = 0;
  std::string profile_file;    // absolute
  std::string profile_name = "earmag";
  // host.security: a DDS Security identity directory (`earmag security add`,
  // security/identity_store.h), absolute; empty: the participant is not secured.
  std::string security_dir;
  std::string topic_namespace = "earmag";
  double diagnostics_period_s = 1.0;
  uint32_t queue_capacity = 4096;  // per plugin instance
  // host.workers: threads the plugin instances' strands share (host/executor.h);
  // 0 gives every instance a thread of its own.
  uint32_t workers = 2;
  // host.wake_coalesce_us: how long work may wait for a worker that has just
  // been busy and looks again, instead of waking one per sample
  // (host/executor.h); 0 wakes a worker every time.
  uint32_t wake_coalesce_us = 1000;
  // host.watchdog_s: a plugin callback running longer than this is hung: the
  // instance goes to ERROR with the callback named and its thread is given up
  // (host/plugin_instance.h, PluginInstance::watchdog). 0: never.
  double watchdog_s = 10.0;
  // host.authority: logical topic -> the plugin instance (on any host) whose
  // samples on it this host's plugins accept; e.g. calibration: offset_fit.
  std::map<std::string, std::string> authority;
  // host.capacity: the devices and users this host serves at once; sizes every
  // DDS endpoint (dds/capacity.h) and the host's admission (host/capacity_gate.h).
  dds::Capacity capacity;
  double capacity_idle_timeout_s = 600.0;  // a silent id's place goes to a newcomer after this
  // host.shard: the users this host serves when several share the domain
  // (dds/user_shard.h); default: every user.
  dds::Shard shard;
  // host.ownership_strength: the strength of this host's heading and
  // heading/fused writers (EXCLUSIVE ownership, msgs::Ownership): readers see
  // the strongest live host's. A hot standby runs below its primary.
  uint32_t ownership_strength = 100;
  // host.lease_s: how long after its last message the domain takes this host
  // for dead, and its headings pass to a standby (dds::ParticipantOptions::lease_s);
  // 0: the profile's (10 s in udp_loopback.xml).
  double lease_s = 0;
  // host.remap: logical topic -> DDS topic for every plugin of the host
  // (under each plugin's own remap); a standby's private pipeline topics.
  std::map<std::string, std::string> remaps;
  std::vector<std::string> plugin_path;  // absolute directories searched for plugins
  std::vector<PluginConfig> plugins;
  // site: and limits: (earmag/domain/host_settings.h): every declared setting
  // by dotted name ("site.latitude_deg"), the config's value or the default,
  // as text; the plugins read them through their context.
  std::map<std::string, std::string> host_settings;
  std::set<std::string> host_blocks_set;  // the blocks the config writes ("site")
};

// Where plugins are looked for when the config does not name a path: the
// config's plugin_path, $EARMAG_PLUGIN_PATH, <exe>/../lib/earmag/plugins and,
// for a binary running from the build tree's bin/ only, the build tree's
// plugin directory.
std::vector<std::string> default_plugin_search_path();

// Finds a plugin library by name ("heading" -> libearmag_heading.so) or path.
// base_dir resolves relative paths. The error lists the places searched.
Result<std::string> find_plugin_library(const std::string& plugin, const std::string& base_dir,
                                        const std::vector<std::string>& search_path);

// Bounds on what a config may hold (docs/configuration.md): a config larger
// than kMaxConfigBytes is refused unread (one is a few kB); every string and
// list has a limit. Plugin instances are capped because every local reader is
// matched with every local writer at start (quadratic in the instances).
inline constexpr size_t kMaxConfigBytes = 1 << 20;
inline constexpr size_t kMaxPluginInstances = 256;
inline constexpr size_t kMaxTopicChars = 255;       // host.namespace, a remap target
inline constexpr size_t kMaxPathChars = 4096;       // host.profile_file, host.plugin_path[i], plugins[i].plugin
inline constexpr size_t kMaxListEntries = 64;       // host.plugin_path, plugins[i].remap
inline constexpr size_t kMaxTextParamChars = 4096;  // a string parameter's value

// Parses and validates a host config file: a regular file of at most
// kMaxConfigBytes (a FIFO or a device is refused at once, not waited on).
Result<HostConfig> load_host_config(const std::string& path);
// Same, from text (path is used in messages and to resolve relative paths).
Result<HostConfig> parse_host_config(const std::string& text, const std::string& path);

// Checks that every remap key is a port the plugin declares.
Status check_remaps(const PluginConfig& plugin, const earmag_plugin_v1& table);

// Checks a plugin's params against its declarations and returns every
// declared parameter with its value (config or default), in declaration order.
Result<std::vector<std::pair<std::string, std::string>>> resolve_params(
    const PluginConfig& plugin, const std::string& config_file, const earmag_plugin_v1& table);

}  // namespace earmag::config
