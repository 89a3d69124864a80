#include "config/host_config.h"

#include "config/yaml_check.h"
#include "util/regular_file.h"
#include "earmag/domain/host_settings.h"

#include <unistd.h>

#include <algorithm>
#include <functional>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#ifndef EARMAG_BUILD_PLUGIN_DIR
#define EARMAG_BUILD_PLUGIN_DIR ""
#endif

namespace earmag::config {
namespace fs = std::filesystem;

namespace {

// A plugin instance's name: what diagnostics, remaps and host.authority name it by.
bool valid_instance_name(const std::string& name) {
  return !name.empty() && name.size() <= 64 && name.find_first_of(" \t/") == std::string::npos;
}

std::string machine_host_name() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof(buf) - 1) != 0 || buf[0] == '\0') return "earmag-host";
  return buf;
}

std::string exe_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.parent_path().string();
}

std::string absolute_from(const std::string& base_dir, const std::string& p) {
  fs::path path(p);
  if (path.is_relative()) path = fs::path(base_dir) / path;
  return path.lexically_normal().string();
}

std::vector<std::string> split_path_list(const char* s) {
  std::vector<std::string> out;
  if (s == nullptr) return out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ':'))
    if (!item.empty()) out.push_back(item);
  return out;
}

// "heading" -> "heading"; "../x/libearmag_probe.so" -> "probe".
std::string default_instance_name(const std::string& plugin) {
  std::string n = fs::path(plugin).filename().string();
  if (n.size() > 3 && n.compare(n.size() - 3, 3, ".so") == 0) n.resize(n.size() - 3);
  if (n.rfind("libearmag_", 0) == 0) n = n.substr(10);
  return n;
}

// A remap block (a plugin's, or host.remap): logical topic -> DDS topic.
Status parse_remap(const YamlChecker& y, const YAML::Node& node, const std::string& label,
                   std::map<std::string, std::string>& out, std::map<std::string, std::string>* where) {
  auto r = y.string_map(node, label);
  if (!r) return r.error();
  if (r->size() > kMaxListEntries)
    return y.error_at(node, label + " has more than " + std::to_string(kMaxListEntries) + " entries");
  for (const auto& kv : node) {
    const std::string target = kv.second.Scalar();
    const std::string bare = !target.empty() && target.front() == '/' ? target.substr(1) : target;
    if (bare.empty() || bare.back() == '/' || bare.find_first_of(" \t") != std::string::npos ||
        target.size() > kMaxTopicChars)
      return y.error_at(kv.second, "remap target '" + target + "' is not a topic name");
    if (where != nullptr) (*where)[kv.first.Scalar()] = y.where(kv.first);
  }
  out = *r;
  return Status::Ok();
}

// host.shard: { index, count } (dds/user_shard.h).
Status parse_shard(const YamlChecker& y, const YAML::Node& node, HostConfig& cfg) {
  if (!node.IsMap()) return y.error_at(node, "host.shard must be a map { index, count }");
  if (auto s = y.only_keys(node, "host.shard", {"index", "count"}); !s) return s;
  if (!node["count"] || !node["index"]) return y.error_at(node, "host.shard needs both index and count");
  auto count = y.int_value(node["count"], "host.shard.count", 1, dds::kMaxShards);
  if (!count) return count.error();
  auto index = y.int_value(node["index"], "host.shard.index", 0, *count - 1);
  if (!index) return index.error();
  cfg.shard = dds::Shard{static_cast<uint32_t>(*index), static_cast<uint32_t>(*count)};
  return Status::Ok();
}

// host.capacity: { devices, users, diagnostics, idle_timeout_s }. Users
// default to half the devices (two buds each) when only devices are given.
Status parse_capacity(const YamlChecker& y, const YAML::Node& node, HostConfig& cfg) {
  if (!node.IsMap()) return y.error_at(node, "host.capacity must be a map (devices, users, ...)");
  if (auto s = y.only_keys(node, "host.capacity", {"devices", "users", "diagnostics", "idle_timeout_s"}); !s)
    return s;
  if (node["devices"]) {
    auto v = y.int_value(node["devices"], "host.capacity.devices", 1, 100000);
    if (!v) return v.error();
    cfg.capacity.devices = static_cast<uint32_t>(*v);
    cfg.capacity.users = std::max<uint32_t>(1, (cfg.capacity.devices + 1) / 2);
  }
  if (node["users"]) {
    auto v = y.int_value(node["users"], "host.capacity.users", 1, 100000);
    if (!v) return v.error();
    cfg.capacity.users = static_cast<uint32_t>(*v);
  }
  if (node["diagnostics"]) {
    auto v = y.int_value(node["diagnostics"], "host.capacity.diagnostics", 8, 100000);
    if (!v) return v.error();
    cfg.capacity.diagnostics = static_cast<uint32_t>(*v);
  }
  if (node["idle_timeout_s"]) {
    auto v = y.double_value(node["idle_timeout_s"], "host.capacity.idle_timeout_s", 1.0, 86400.0 * 30);
    if (!v) return v.error();
    cfg.capacity_idle_timeout_s = *v;
  }
  return Status::Ok();
}

Status parse_host_section(const YamlChecker& y, const YAML::Node& host, const std::string& base,
                          HostConfig& cfg) {
  if (auto s = y.only_keys(host, "host", {"id", "domain_id", "profile_file", "profile", "namespace",
                                            "diagnostics_period_s", "queue_capacity",
                                            "workers", "wake_coalesce_us", "watchdog_s", "capacity", "plugin_path", "authority",
                                            "security", "shard", "ownership_strength", "lease_s", "remap"});
      !s)
    return s;
  if (host["id"]) {
    auto v = y.string_value(host["id"], "host.id");
    if (!v) return v.error();
    if (v->empty() || v->size() > 64) return y.error_at(host["id"], "host.id must be 1..64 characters");
    cfg.host_id = *v;
  }
  if (host["domain_id"]) {
    auto v = y.int_value(host["domain_id"], "host.domain_id", 0, 232);
    if (!v) return v.error();
    cfg.domain_id = static_cast<uint32_t>(*v);
  }
  if (host["profile_file"]) {
    auto v = y.string_value(host["profile_file"], "host.profile_file");
    if (!v) return v.error();
    if (v->size() > kMaxPathChars)
      return y.error_at(host["profile_file"], "host.profile_file is longer than " + std::to_string(kMaxPathChars));
    cfg.profile_file = absolute_from(base, *v);
    std::error_code ec;
    // A relative path is the config's, else the install's: an installed
    // /etc/earmag/gateway.yaml names profiles/udp_loopback.xml as the tree's
    // deploy/gateway.yaml does, and finds <prefix>/share/earmag/profiles/.
    const std::string exe = exe_dir();
    const std::string installed = exe.empty() ? std::string() : absolute_from(exe + "/../share/earmag", *v);
    if (!fs::is_regular_file(cfg.profile_file, ec) && fs::path(*v).is_relative() && !installed.empty() &&
        fs::is_regular_file(installed, ec))
      cfg.profile_file = installed;
    if (!fs::is_regular_file(cfg.profile_file, ec))
      return y.error_at(host["profile_file"], "DDS profile file not found: " + cfg.profile_file +
                                                  (fs::path(*v).is_relative() && !installed.empty() ? " (nor " + installed + ")" : ""));
  }
  if (host["security"]) {
    auto v = y.string_value(host["security"], "host.security");
    if (!v) return v.error();
    if (v->empty() || v->size() > kMaxPathChars)
      return y.error_at(host["security"], "host.security must be 1.." + std::to_string(kMaxPathChars) +
                                              " characters (an identity directory of `earmag security add`)");
    cfg.security_dir = absolute_from(base, *v);
    std::error_code ec;
    if (!fs::is_directory(cfg.security_dir, ec))
      return y.error_at(host["security"], "host.security: no identity directory " + cfg.security_dir +
                                              " (made by `earmag security add NAME --role gateway --dir DIR`)");
  }
  if (host["profile"]) {
    auto v = y.string_value(host["profile"], "host.profile");
    if (!v) return v.error();
    if (v->empty() || v->size() > kMaxTopicChars)
      return y.error_at(host["profile"], "host.profile must be 1.." + std::to_string(kMaxTopicChars) + " characters");
    cfg.profile_name = *v;
  }
  if (host["namespace"]) {
    auto v = y.string_value(host["namespace"], "host.namespace");
    if (!v) return v.error();
    if (!v->empty() && (v->front() == '/' || v->back() == '/'))
      return y.error_at(host["namespace"], "host.namespace must not start or end with '/'");
    if (v->size() > kMaxTopicChars || v->find_first_of(" \t") != std::string::npos)
      return y.error_at(host["namespace"], "host.namespace must be at most " + std::to_string(kMaxTopicChars) +
                                               " characters without spaces");
    cfg.topic_namespace = *v;
  }
  if (host["diagnostics_period_s"]) {
    auto v = y.double_value(host["diagnostics_period_s"], "host.diagnostics_period_s", 0.05, 60.0);
    if (!v) return v.error();
    cfg.diagnostics_period_s = *v;
  }
  if (host["queue_capacity"]) {
    auto v = y.int_value(host["queue_capacity"], "host.queue_capacity", 16, 1 << 20);
    if (!v) return v.error();
    cfg.queue_capacity = static_cast<uint32_t>(*v);
  }
  if (host["workers"]) {
    auto v = y.int_value(host["workers"], "host.workers", 0, 64);
    if (!v) return v.error();
    cfg.workers = static_cast<uint32_t>(*v);
  }
  if (host["wake_coalesce_us"]) {
    auto v = y.int_value(host["wake_coalesce_us"], "host.wake_coalesce_us", 0, 100000);
    if (!v) return v.error();
    cfg.wake_coalesce_us = static_cast<uint32_t>(*v);
  }
  if (host["authority"]) {
    auto r = y.string_map(host["authority"], "host.authority");
    if (!r) return r.error();
    if (r->size() > kMaxListEntries)
      return y.error_at(host["authority"], "host.authority has more than " + std::to_string(kMaxListEntries) + " entries");
    for (const auto& kv : host["authority"]) {
      const std::string topic = kv.first.Scalar(), instance = kv.second.Scalar();
      if (topic.empty() || topic.front() == '/' || topic.back() == '/' || topic.size() > kMaxTopicChars ||
          topic.find_first_of(" \t") != std::string::npos)
        return y.error_at(kv.first, "host.authority: '" + topic + "' is not a topic name");
      if (!valid_instance_name(instance))
        return y.error_at(kv.second, "host.authority." + topic + ": '" + instance +
                                         "' is not a plugin instance name (1..64 characters without spaces or '/')");
    }
    cfg.authority = *r;
  }
  if (host["watchdog_s"]) {
    auto v = y.double_value(host["watchdog_s"], "host.watchdog_s", 0.0, 3600.0);
    if (!v) return v.error();
    cfg.watchdog_s = *v;
  }
  if (host["capacity"]) {
    if (Status st = parse_capacity(y, host["capacity"], cfg); !st) return st;
  }
  if (host["shard"]) {
    if (Status st = parse_shard(y, host["shard"], cfg); !st) return st;
  }
  if (host["ownership_strength"]) {
    auto v = y.int_value(host["ownership_strength"], "host.ownership_strength", 1, 1000000);
    if (!v) return v.error();
    cfg.ownership_strength = static_cast<uint32_t>(*v);
  }
  if (host["lease_s"]) {
    auto v = y.double_value(host["lease_s"], "host.lease_s", 0.5, 3600.0);
    if (!v) return v.error();
    cfg.lease_s = *v;
  }
  if (host["remap"]) {
    if (Status st = parse_remap(y, host["remap"], "host.remap", cfg.remaps, nullptr); !st) return st;
  }
  if (host["plugin_path"]) {
    auto v = y.string_list(host["plugin_path"], "host.plugin_path");
    if (!v) return v.error();
    if (v->size() > kMaxListEntries)
      return y.error_at(host["plugin_path"], "host.plugin_path has more than " + std::to_string(kMaxListEntries) + " entries");
    for (const auto& d : *v)
      if (d.size() > kMaxPathChars)
        return y.error_at(host["plugin_path"], "a host.plugin_path entry is longer than " + std::to_string(kMaxPathChars));
    for (const auto& d : *v) cfg.plugin_path.push_back(absolute_from(base, d));
  }
  return Status::Ok();
}

Result<std::string> param_value(const YamlChecker& y, const earmag_param_decl& d, const YAML::Node& value,
                                const std::string& label, const std::string& where);

// The host-wide settings (site:, limits:): checked against their one
// declaration (earmag/domain/host_settings.h), every one kept with its value
// (the config's or the default), for the plugins' contexts.
Status parse_host_settings(const YamlChecker& y, const YAML::Node& root, HostConfig& cfg) {
  const auto& schema = domain::host_setting_params();
  std::map<std::string, const earmag_param_decl*> decls;
  for (uint32_t i = 0; i < schema.count(); ++i) {
    decls[schema.decls()[i].name] = &schema.decls()[i];
    cfg.host_settings[schema.decls()[i].name] = schema.decls()[i].default_value;
  }
  for (const char* block : {domain::kSiteBlock, domain::kLimitsBlock}) {
    const YAML::Node node = root[block];
    if (!node) continue;
    if (!node.IsMap()) return y.error_at(node, std::string("'") + block + "' must be a map");
    std::vector<std::string> allowed;  // in declaration order
    for (uint32_t i = 0; i < schema.count(); ++i) {
      const std::string name = schema.decls()[i].name;
      if (name.rfind(std::string(block) + ".", 0) == 0) allowed.push_back(name.substr(std::strlen(block) + 1));
    }
    if (auto s = y.only_keys(node, block, allowed); !s) return s;
    for (const auto& kv : node) {
      const std::string name = std::string(block) + "." + kv.first.Scalar();
      auto v = param_value(y, *decls.at(name), kv.second, name, y.where(node));
      if (!v) return v.error();
      cfg.host_settings[name] = *v;
    }
    cfg.host_blocks_set.insert(block);
  }
  try {
    schema.read(sdk::Params(cfg.host_settings));  // the rules across settings (a date within the model)
  } catch (const std::exception& e) {
    const YAML::Node at = root[domain::kSiteBlock] ? root[domain::kSiteBlock] : root;
    return y.error_at(at, e.what());
  }
  return Status::Ok();
}

Status parse_plugin(const YamlChecker& y, const YAML::Node& node, size_t index,
                    const std::string& base, const std::vector<std::string>& search,
                    std::set<std::string>& names, HostConfig& cfg) {
  const std::string label = "plugins[" + std::to_string(index) + "]";
  if (!node.IsMap()) return y.error_at(node, label + " must be a map with at least 'plugin'");
  if (auto s = y.only_keys(node, label, {"name", "plugin", "params", "remap"}); !s) return s;
  PluginConfig p;
  p.where = y.where(node);
  if (!node["plugin"]) return y.error_at(node, label + ": missing required key 'plugin'");
  auto plugin = y.string_value(node["plugin"], label + ".plugin");
  if (!plugin) return plugin.error();
  if (plugin->empty() || plugin->size() > kMaxPathChars)
    return y.error_at(node["plugin"], label + ".plugin must be 1.." + std::to_string(kMaxPathChars) + " characters");
  p.plugin = *plugin;
  p.name = default_instance_name(p.plugin);
  if (node["name"]) {
    auto n = y.string_value(node["name"], label + ".name");
    if (!n) return n.error();
    p.name = *n;
  }
  if (!valid_instance_name(p.name))
    return y.error_at(node["name"] ? node["name"] : node,
                      "plugin instance name '" + p.name + "' must be 1..64 characters without spaces or '/'");
  if (!names.insert(p.name).second)
    return y.error_at(node["name"] ? node["name"] : node,
                      "duplicate plugin instance name '" + p.name + "' (set a distinct 'name')");
  auto lib = find_plugin_library(p.plugin, base, search);
  if (!lib) return y.error_at(node["plugin"], lib.error().message);
  p.library_path = *lib;
  if (node["params"]) {
    if (!node["params"].IsMap() && !node["params"].IsNull())
      return y.error_at(node["params"], label + ".params must be a map of name: value");
    p.params = node["params"];
  }
  if (node["remap"]) {
    if (Status st = parse_remap(y, node["remap"], label + ".remap", p.remaps, &p.remap_where); !st) return st;
  }
  cfg.plugins.push_back(std::move(p));
  return Status::Ok();
}

}  // namespace

std::vector<std::string> default_plugin_search_path() {
  std::vector<std::string> dirs = split_path_list(std::getenv("EARMAG_PLUGIN_PATH"));
  const std::string exe = exe_dir();
  if (!exe.empty()) {
    dirs.push_back((fs::path(exe) / ".." / "lib" / "earmag" / "plugins").lexically_normal().string());
    // Only a binary that runs from the build tree looks into the build tree: an
    // installed copy of it must find the installed plugins, never stale ones.
    std::error_code ec;
    const std::string build_bin(EARMAG_BUILD_BIN_DIR);
    if (!build_bin.empty() && fs::equivalent(exe, build_bin, ec))
      dirs.push_back(EARMAG_BUILD_PLUGIN_DIR);
  }
  std::vector<std::string> unique;
  for (const auto& d : dirs) {
    const std::string norm = fs::path(d).lexically_normal().string();
    if (std::find(unique.begin(), unique.end(), norm) == unique.end()) unique.push_back(norm);
  }
  return unique;
}

Result<std::string> find_plugin_library(const std::string& plugin, const std::string& base_dir,
                                        const std::vector<std::string>& search_path) {
  std::error_code ec;
  const bool is_path = plugin.find('/') != std::string::npos ||
                       (plugin.size() > 3 && plugin.compare(plugin.size() - 3, 3, ".so") == 0);
  if (is_path) {
    const std::string p = absolute_from(base_dir, plugin);
    if (fs::is_regular_file(p, ec)) return p;
    return make_error("plugin library not found: " + p);
  }
  std::string searched;
  for (const auto& dir : search_path) {
    for (const std::string& file : {"libearmag_" + plugin + ".so", plugin + ".so"}) {
      const fs::path candidate = fs::path(dir) / file;
      if (fs::is_regular_file(candidate, ec)) return candidate.lexically_normal().string();
    }
    searched += (searched.empty() ? "" : ", ") + dir;
  }
  return make_error("plugin '" + plugin + "' not found (looked for libearmag_" + plugin +
                    ".so in: " + (searched.empty() ? "<no directories>" : searched) + ")");
}

Result<HostConfig> load_host_config(const std::string& path) {
  std::string text;
  if (const std::string why = util::read_regular_file(path, kMaxConfigBytes, &text); !why.empty())
    return make_error(path + ": cannot read config file: " + why);
  return parse_host_config(text, path);
}

Result<HostConfig> parse_host_config(const std::string& text, const std::string& path) {
  YamlChecker y(path);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return make_error(path + ":" + std::to_string(e.mark.line + 1) + ": invalid YAML: " + e.msg);
  }
  if (!root.IsMap()) return make_error(path + ":1: a host config must be a map with 'host' and 'plugins'");
  if (auto s = y.only_keys(root, "top level", {"host", "site", "limits", "plugins"}); !s) return s.error();

  HostConfig cfg;
  cfg.file = path;
  cfg.host_id = machine_host_name().substr(0, 64);
  const std::string base = fs::absolute(fs::path(path)).parent_path().string();
  if (root["host"]) {
    if (!root["host"].IsMap()) return y.error_at(root["host"], "'host' must be a map");
    if (auto s = parse_host_section(y, root["host"], base, cfg); !s) return s.error();
  }
  if (cfg.profile_file.empty())
    return y.error_at(root["host"] ? root["host"] : root,
                      "host.profile_file is required (e.g. deploy/profiles/udp_loopback.xml)");
  if (!root["plugins"]) return y.error_at(root, "missing required key 'plugins'");
  const YAML::Node plugins = root["plugins"];
  if (!plugins.IsSequence()) return y.error_at(plugins, "'plugins' must be a list");
  if (plugins.size() == 0) return y.error_at(plugins, "'plugins' is empty: nothing to run");
  if (plugins.size() > kMaxPluginInstances)
    return y.error_at(plugins, "'plugins' has " + std::to_string(plugins.size()) + " instances, more than " +
                                   std::to_string(kMaxPluginInstances) + " (a host's limit: split them over hosts)");

  if (auto s = parse_host_settings(y, root, cfg); !s) return s.error();

  std::vector<std::string> search = cfg.plugin_path;
  for (auto& d : default_plugin_search_path()) search.push_back(d);
  std::set<std::string> names;
  for (size_t i = 0; i < plugins.size(); ++i)
    if (auto s = parse_plugin(y, plugins[i], i, base, search, names, cfg); !s) return s.error();
  return cfg;
}

Status check_remaps(const PluginConfig& plugin, const earmag_plugin_v1& table) {
  for (const auto& [from, to] : plugin.remaps) {
    bool declared = false;
    std::string ports;
    for (uint32_t i = 0; i < table.input_count; ++i) {
      declared = declared || from == table.inputs[i].topic;
      ports += (ports.empty() ? "" : ", ") + std::string(table.inputs[i].topic);
    }
    for (uint32_t i = 0; i < table.output_count; ++i) {
      declared = declared || from == table.outputs[i].topic;
      ports += (ports.empty() ? "" : ", ") + std::string(table.outputs[i].topic);
    }
    if (!declared) {
      auto it = plugin.remap_where.find(from);
      return make_error((it != plugin.remap_where.end() ? it->second : plugin.where) +
                        ": plugin '" + plugin.name + "' (" + table.name + ") has no topic '" +
                        from + "' to remap (its topics: " + (ports.empty() ? "none" : ports) + ")");
    }
  }
  return Status::Ok();
}

namespace {

// One value checked against its declaration: the declared type, within
// [min, max] when min <= max; the text the plugin receives.
Result<std::string> param_value(const YamlChecker& y, const earmag_param_decl& d, const YAML::Node& value,
                                const std::string& label, const std::string& where) {
  const bool ranged = d.min_value <= d.max_value;
  switch (d.type) {
    case EARMAG_PARAM_BOOL: {
      auto v = y.bool_value(value, label);
      if (!v) return v.error();
      return std::string(*v ? "true" : "false");
    }
    case EARMAG_PARAM_INT: {
      auto v = ranged ? y.int_value(value, label, static_cast<int64_t>(d.min_value), static_cast<int64_t>(d.max_value))
                      : y.int_value(value, label, INT64_MIN, INT64_MAX);
      if (!v) return v.error();
      return std::to_string(*v);
    }
    case EARMAG_PARAM_DOUBLE: {
      auto v = ranged ? y.double_value(value, label, d.min_value, d.max_value)
                      : y.double_value(value, label, -HUGE_VAL, HUGE_VAL);
      if (!v) return v.error();
      std::ostringstream os;
      os.precision(17);
      os << *v;
      return os.str();
    }
    case EARMAG_PARAM_STRING: {
      auto v = y.string_value(value, label);
      if (!v) return v.error();
      if (v->size() > kMaxTextParamChars)
        return y.error_at(value, label + " is longer than " + std::to_string(kMaxTextParamChars) + " characters");
      return *v;
    }
    default:
      return make_error(where + ": the plugin declares parameter '" + d.name + "' with an unknown type");
  }
}

}  // namespace

namespace {

// The host block ("site") a setting of this bare name belongs to, or "".
std::string host_setting_block(const std::string& name) {
  const auto& schema = domain::host_setting_params();
  for (uint32_t i = 0; i < schema.count(); ++i) {
    const std::string full = schema.decls()[i].name;
    const size_t dot = full.find('.');
    if (full.substr(dot + 1) == name) return full.substr(0, dot);
  }
  return "";
}

}  // namespace

Result<std::vector<std::pair<std::string, std::string>>> resolve_params(
    const PluginConfig& plugin, const std::string& config_file, const earmag_plugin_v1& table) {
  YamlChecker y(config_file);
  std::map<std::string, const earmag_param_decl*> decls;
  std::string declared;
  for (uint32_t i = 0; i < table.param_count; ++i) {
    decls[table.params[i].name] = &table.params[i];
    declared += (declared.empty() ? "" : ", ") + std::string(table.params[i].name);
  }
  // A group's parameters may be written nested (filter: { tau_s: 2 }) or
  // dotted (filter.tau_s: 2): both name "filter.tau_s".
  struct Entry {
    std::string key;
    YAML::Node key_node, value;
  };
  std::vector<Entry> entries;
  std::function<Status(const YAML::Node&, const std::string&)> flatten = [&](const YAML::Node& map,
                                                                            const std::string& prefix) -> Status {
    for (const auto& kv : map) {
      auto key_value = y.string_value(kv.first, "parameter name");
      if (!key_value) return key_value.error();
      const std::string key = prefix + *key_value;
      if (kv.second.IsMap() && !decls.count(key)) {
        if (auto st = flatten(kv.second, key + "."); !st) return st;
        continue;
      }
      entries.push_back({key, kv.first, kv.second});
    }
    return Status::Ok();
  };
  std::map<std::string, std::string> given;
  if (plugin.params && plugin.params.IsMap()) {
    if (auto st = flatten(plugin.params, ""); !st) return st.error();
    for (const auto& kv : entries) {
      const std::string& key = kv.key;
      auto it = decls.find(key);
      if (it == decls.end()) {
        const std::string head = "plugin '" + plugin.name + "' (" + table.name + ") has no parameter '" + key + "'";
        if (const std::string block = host_setting_block(key); !block.empty())
          return y.error_at(kv.key_node, head + ": it is a host-wide setting, set it in the config's " + block + ": block");
        return y.error_at(kv.key_node, head + " (declared: " + (declared.empty() ? "none" : declared) + ")");
      }
      if (given.count(key)) return y.error_at(kv.key_node, "parameter '" + key + "' given twice");
      auto v = param_value(y, *it->second, kv.value, plugin.name + "." + key, plugin.where);
      if (!v) return v.error();
      given[key] = *v;
    }
  }
  std::vector<std::pair<std::string, std::string>> out;
  for (uint32_t i = 0; i < table.param_count; ++i) {
    const auto& d = table.params[i];
    auto it = given.find(d.name);
    out.emplace_back(d.name, it != given.end() ? it->second : std::string(d.default_value ? d.default_value : ""));
  }
  return out;
}

}  // namespace earmag::config
