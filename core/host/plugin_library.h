// A loaded plugin shared object and its validated entry table.
//
// Loading distinguishes every way a file can fail to be a usable plugin, each
// with its own message, because an operator reading the log must know what to
// fix: the file is missing; it is not a loadable shared object (or has an
// unresolved symbol); it does not export earmag_plugin_entry (not an earmag
// plugin); it was built for another ABI version; its table lacks functions or
// names (all of them listed in one message).
//
// The library is unloaded (dlclose) when the last shared_ptr goes; the host
// keeps it alive until every instance is destroyed and every DDS entity deleted.
#pragma once

#include "earmag/plugin_abi.h"
#include "util/result.h"

#include <memory>
#include <string>
#include <vector>

namespace earmag::host {

enum class LoadFailure { kMissingFile, kNotLoadable, kNotAPlugin, kAbiMismatch, kMissingSymbols };

struct LoadError {
  LoadFailure kind;
  std::string message;
};

class PluginLibrary {
 public:
  ~PluginLibrary();
  PluginLibrary(const PluginLibrary&) = delete;
  PluginLibrary& operator=(const PluginLibrary&) = delete;

  // Loads and validates. On failure the error says which of the cases above.
  static std::shared_ptr<PluginLibrary> open(const std::string& path, LoadError* error);
  // Convenience: the same as a Result with the message only.
  static Result<std::shared_ptr<PluginLibrary>> open(const std::string& path);

  // The plugin's table, at this host's size: fields an older SDK's table lacks are null.
  const earmag_plugin_v1& table() const { return table_; }
  // The host-wide setting blocks the plugin reads ("site", "limits"), from its table.
  std::vector<std::string> host_settings() const;
  const std::string& path() const { return path_; }

 private:
  PluginLibrary(std::string path, void* handle, const earmag_plugin_v1& table)
      : path_(std::move(path)), handle_(handle), table_(table) {}
  std::string path_;
  void* handle_;
  earmag_plugin_v1 table_;  // a copy: the plugin's own may be shorter
};

}  // namespace earmag::host
