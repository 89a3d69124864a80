#include "host/plugin_library.h"

#include <dlfcn.h>

#include <cstring>
#include <filesystem>
#include <vector>

namespace earmag::host {

PluginLibrary::~PluginLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

std::shared_ptr<PluginLibrary> PluginLibrary::open(const std::string& path, LoadError* error) {
  auto fail = [&](LoadFailure kind, std::string message) -> std::shared_ptr<PluginLibrary> {
    if (error != nullptr) *error = LoadError{kind, std::move(message)};
    return nullptr;
  };
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return fail(LoadFailure::kMissingFile, "plugin library not found: " + path);

  // RTLD_NOW: an unresolved symbol fails here, with its name, not at first call.
  // RTLD_LOCAL: two plugins never see each other's symbols.
  dlerror();
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = dlerror();
    return fail(LoadFailure::kNotLoadable,
                "cannot load plugin " + path + ": " + (why ? why : "unknown dlopen error"));
  }
  dlerror();
  void* sym = dlsym(handle, EARMAG_PLUGIN_ENTRY_NAME);
  if (sym == nullptr) {
    dlclose(handle);
    return fail(LoadFailure::kNotAPlugin, path + " is not an earmag plugin: it does not export " +
                                              EARMAG_PLUGIN_ENTRY_NAME);
  }
  earmag_plugin_entry_fn entry = nullptr;
  static_assert(sizeof(entry) == sizeof(sym), "function and object pointers differ in size");
  std::memcpy(&entry, &sym, sizeof(entry));  // POSIX: dlsym results convert to function pointers
  const earmag_plugin_v1* table = entry(EARMAG_PLUGIN_ABI_VERSION);
  if (table == nullptr) {
    dlclose(handle);
    return fail(LoadFailure::kAbiMismatch, path + ": the plugin refused plugin ABI version " +
                                               std::to_string(EARMAG_PLUGIN_ABI_VERSION));
  }
  if (table->abi_version != EARMAG_PLUGIN_ABI_VERSION) {
    const uint32_t v = table->abi_version;
    dlclose(handle);
    return fail(LoadFailure::kAbiMismatch,
                path + ": plugin ABI mismatch: built for ABI " + std::to_string(v) +
                    ", this host speaks ABI " + std::to_string(EARMAG_PLUGIN_ABI_VERSION) +
                    "; rebuild the plugin against the earmag SDK of this host");
  }
  if (table->struct_size < sizeof(earmag_plugin_v1)) {
    const uint32_t s = table->struct_size;
    dlclose(handle);
    return fail(LoadFailure::kAbiMismatch,
                path + ": plugin table is " + std::to_string(s) + " bytes, ABI " +
                    std::to_string(EARMAG_PLUGIN_ABI_VERSION) + " needs " +
                    std::to_string(sizeof(earmag_plugin_v1)));
  }
  std::vector<std::string> missing;
  auto need = [&](bool present, const char* what) {
    if (!present) missing.emplace_back(what);
  };
  need(table->name != nullptr && table->name[0] != '\0', "name");
  need(table->version != nullptr, "version");
  need(table->create != nullptr, "create");
  need(table->destroy != nullptr, "destroy");
  need(table->configure != nullptr, "configure");
  need(table->activate != nullptr, "activate");
  need(table->deactivate != nullptr, "deactivate");
  need(table->cleanup != nullptr, "cleanup");
  need(table->on_data != nullptr, "on_data");
  need(table->on_timer != nullptr, "on_timer");
  need(table->param_count == 0 || table->params != nullptr, "params");
  need(table->input_count == 0 || table->inputs != nullptr, "inputs");
  need(table->output_count == 0 || table->outputs != nullptr, "outputs");
  for (uint32_t i = 0; i < table->param_count && table->params != nullptr; ++i)
    if (table->params[i].name == nullptr) missing.push_back("params[" + std::to_string(i) + "].name");
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    dlclose(handle);
    return fail(LoadFailure::kMissingSymbols,
                path + ": incomplete earmag plugin, missing: " + list);
  }
  return std::shared_ptr<PluginLibrary>(new PluginLibrary(path, handle, table));
}

Result<std::shared_ptr<PluginLibrary>> PluginLibrary::open(const std::string& path) {
  LoadError error;
  auto lib = open(path, &error);
  if (!lib) return make_error(error.message);
  return lib;
}

}  // namespace earmag::host
