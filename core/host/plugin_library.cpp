#include "host/plugin_library.h"

#include "msgs/message_catalog.h"

#include <dlfcn.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <set>
#include <vector>

namespace earmag::host {

namespace {

// Why a declared default does not fit its own declaration, or "".
std::string bad_default(const earmag_param_decl& d) {
  const std::string v = d.default_value;
  if (d.type == EARMAG_PARAM_BOOL) return v == "true" || v == "false" ? "" : "is not true/false";
  if (d.type != EARMAG_PARAM_INT && d.type != EARMAG_PARAM_DOUBLE) return "";
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x)) return "is not a number";
  if (d.type == EARMAG_PARAM_INT && x != std::floor(x)) return "is not an integer";
  if (d.min_value <= d.max_value && (x < d.min_value || x > d.max_value)) return "is outside the declared range";
  return "";
}

}  // namespace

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
  std::vector<std::string> invalid;
  // Every declaration the host will read later is checked now, so a broken
  // table fails at load with a message instead of crashing a lookup later.
  std::set<std::string> names;
  for (uint32_t i = 0; i < table->param_count && table->params != nullptr; ++i) {
    const earmag_param_decl& d = table->params[i];
    const std::string at = "params[" + std::to_string(i) + "]";
    if (d.name == nullptr || d.name[0] == '\0') {
      missing.push_back(at + ".name");
      continue;
    }
    if (!names.insert(d.name).second) invalid.push_back(at + ": duplicate name '" + std::string(d.name) + "'");
    if (d.type > EARMAG_PARAM_STRING) invalid.push_back(at + " (" + d.name + "): unknown type " + std::to_string(d.type));
    if (d.default_value == nullptr) {
      missing.push_back(at + " (" + d.name + ").default_value");
    } else if (const std::string why = bad_default(d); !why.empty()) {
      invalid.push_back(at + " (" + d.name + "): default '" + d.default_value + "' " + why);
    }
  }
  auto check_ports = [&](const earmag_port_decl* ports, uint32_t n, const char* what) {
    for (uint32_t i = 0; i < n && ports != nullptr; ++i) {
      const std::string at = std::string(what) + "[" + std::to_string(i) + "]";
      if (ports[i].topic == nullptr || ports[i].topic[0] == '\0') missing.push_back(at + ".topic");
      if (ports[i].type_name == nullptr) missing.push_back(at + ".type_name");
      else if (msgs::find_type(ports[i].type_name) == nullptr)
        invalid.push_back(at + ": unknown type '" + std::string(ports[i].type_name) + "'");
    }
  };
  check_ports(table->inputs, table->input_count, "inputs");
  check_ports(table->outputs, table->output_count, "outputs");
  if (!missing.empty() || !invalid.empty()) {
    auto join = [](const std::vector<std::string>& v) {
      std::string out;
      for (const auto& m : v) out += (out.empty() ? "" : ", ") + m;
      return out;
    };
    std::string message = path + ": incomplete earmag plugin";
    if (!missing.empty()) message += ", missing: " + join(missing);
    if (!invalid.empty()) message += (missing.empty() ? ", invalid: " : "; invalid: ") + join(invalid);
    dlclose(handle);
    return fail(LoadFailure::kMissingSymbols, message);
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
