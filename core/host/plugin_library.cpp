#include "host/plugin_library.h"

#include "msgs/message_catalog.h"

#include <dlfcn.h>

#include <algorithm>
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

// The entry point of a loaded library, or null when it exports none.
earmag_plugin_entry_fn find_entry(void* handle) {
  dlerror();
  void* sym = dlsym(handle, EARMAG_PLUGIN_ENTRY_NAME);
  if (sym == nullptr) return nullptr;
  earmag_plugin_entry_fn entry = nullptr;
  static_assert(sizeof(entry) == sizeof(sym), "function and object pointers differ in size");
  std::memcpy(&entry, &sym, sizeof(entry));  // POSIX: dlsym results convert to function pointers
  return entry;
}

// Versions asked of a plugin that refuses this host's, to name its own.
constexpr uint32_t kMaxProbedAbi = 64;

// The table's ABI version and size: "" or why this host cannot use it. A table
// from an older SDK of this ABI is shorter (it lacks the newer fields at the end).
std::string abi_problem(const earmag_plugin_v1& t, const std::string& path) {
  if (t.abi_version != EARMAG_PLUGIN_ABI_VERSION)
    return path + ": plugin ABI mismatch: built for ABI " + std::to_string(t.abi_version) +
           ", this host speaks ABI " + std::to_string(EARMAG_PLUGIN_ABI_VERSION) +
           "; rebuild the plugin against the earmag SDK of this host";
  if (t.struct_size < EARMAG_PLUGIN_V1_0_SIZE)
    return path + ": plugin table is " + std::to_string(t.struct_size) + " bytes, ABI " +
           std::to_string(EARMAG_PLUGIN_ABI_VERSION) + " needs at least " + std::to_string(EARMAG_PLUGIN_V1_0_SIZE);
  return "";
}

// The plugin's table as this host's struct: the fields a shorter (older) table
// lacks are zero (null: not declared).
earmag_plugin_v1 full_table(const earmag_plugin_v1* t) {
  earmag_plugin_v1 out{};
  std::memcpy(&out, t, std::min<size_t>(t->struct_size, sizeof(out)));
  out.struct_size = sizeof(out);
  return out;
}

struct TableFaults {
  std::vector<std::string> missing, invalid;
};

void check_functions(const earmag_plugin_v1& t, TableFaults& f) {
  auto need = [&](bool present, const char* what) {
    if (!present) f.missing.emplace_back(what);
  };
  need(t.name != nullptr && t.name[0] != '\0', "name");
  need(t.version != nullptr, "version");
  need(t.create != nullptr, "create");
  need(t.destroy != nullptr, "destroy");
  need(t.configure != nullptr, "configure");
  need(t.activate != nullptr, "activate");
  need(t.deactivate != nullptr, "deactivate");
  need(t.cleanup != nullptr, "cleanup");
  need(t.on_data != nullptr, "on_data");
  need(t.on_timer != nullptr, "on_timer");
  need(t.param_count == 0 || t.params != nullptr, "params");
  need(t.input_count == 0 || t.inputs != nullptr, "inputs");
  need(t.output_count == 0 || t.outputs != nullptr, "outputs");
}

// Every declaration the host will read later is checked now, so a broken
// table fails at load with a message instead of crashing a lookup later.
void check_params(const earmag_plugin_v1& t, TableFaults& f) {
  std::set<std::string> names;
  for (uint32_t i = 0; i < t.param_count && t.params != nullptr; ++i) {
    const earmag_param_decl& d = t.params[i];
    const std::string at = "params[" + std::to_string(i) + "]";
    if (d.name == nullptr || d.name[0] == '\0') {
      f.missing.push_back(at + ".name");
      continue;
    }
    if (!names.insert(d.name).second) f.invalid.push_back(at + ": duplicate name '" + std::string(d.name) + "'");
    if (d.type > EARMAG_PARAM_STRING) f.invalid.push_back(at + " (" + d.name + "): unknown type " + std::to_string(d.type));
    if (d.default_value == nullptr) {
      f.missing.push_back(at + " (" + d.name + ").default_value");
    } else if (const std::string why = bad_default(d); !why.empty()) {
      f.invalid.push_back(at + " (" + d.name + "): default '" + d.default_value + "' " + why);
    }
  }
}

void check_ports(const earmag_port_decl* ports, uint32_t n, const char* what, TableFaults& f) {
  for (uint32_t i = 0; i < n && ports != nullptr; ++i) {
    const std::string at = std::string(what) + "[" + std::to_string(i) + "]";
    if (ports[i].topic == nullptr || ports[i].topic[0] == '\0') f.missing.push_back(at + ".topic");
    if (ports[i].type_name == nullptr) f.missing.push_back(at + ".type_name");
    else if (msgs::find_type(ports[i].type_name) == nullptr)
      f.invalid.push_back(at + ": unknown type '" + std::string(ports[i].type_name) + "'");
  }
}

// "" for a complete table, else every fault in one message.
std::string table_problem(const earmag_plugin_v1& t, const std::string& path) {
  TableFaults f;
  check_functions(t, f);
  check_params(t, f);
  check_ports(t.inputs, t.input_count, "inputs", f);
  check_ports(t.outputs, t.output_count, "outputs", f);
  if (f.missing.empty() && f.invalid.empty()) return "";
  auto join = [](const std::vector<std::string>& v) {
    std::string out;
    for (const auto& m : v) out += (out.empty() ? "" : ", ") + m;
    return out;
  };
  std::string message = path + ": incomplete earmag plugin";
  if (!f.missing.empty()) message += ", missing: " + join(f.missing);
  if (!f.invalid.empty()) message += (f.missing.empty() ? ", invalid: " : "; invalid: ") + join(f.invalid);
  return message;
}

}  // namespace

PluginLibrary::~PluginLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

std::shared_ptr<PluginLibrary> PluginLibrary::open(const std::string& path, LoadError* error) {
  void* handle = nullptr;
  auto fail = [&](LoadFailure kind, std::string message) -> std::shared_ptr<PluginLibrary> {
    if (handle != nullptr) dlclose(handle);
    if (error != nullptr) *error = LoadError{kind, std::move(message)};
    return nullptr;
  };
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return fail(LoadFailure::kMissingFile, "plugin library not found: " + path);

  // RTLD_NOW: an unresolved symbol fails here, with its name, not at first call.
  // RTLD_LOCAL: two plugins never see each other's symbols.
  dlerror();
  handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = dlerror();
    return fail(LoadFailure::kNotLoadable, "cannot load plugin " + path + ": " + (why ? why : "unknown dlopen error"));
  }
  const earmag_plugin_entry_fn entry = find_entry(handle);
  if (entry == nullptr)
    return fail(LoadFailure::kNotAPlugin,
                path + " is not an earmag plugin: it does not export " + EARMAG_PLUGIN_ENTRY_NAME);
  const earmag_plugin_v1* table = entry(EARMAG_PLUGIN_ABI_VERSION);
  if (table == nullptr) {
    // An SDK plugin answers only its own version: asking for the others finds
    // which one it was built for, so the message can name both.
    for (uint32_t v = 1; v <= kMaxProbedAbi; ++v) {
      const earmag_plugin_v1* other = v == EARMAG_PLUGIN_ABI_VERSION ? nullptr : entry(v);
      if (other != nullptr && other->abi_version == v) return fail(LoadFailure::kAbiMismatch, abi_problem(*other, path));
    }
    return fail(LoadFailure::kAbiMismatch,
                path + ": the plugin refused plugin ABI version " + std::to_string(EARMAG_PLUGIN_ABI_VERSION));
  }
  if (const std::string why = abi_problem(*table, path); !why.empty()) return fail(LoadFailure::kAbiMismatch, why);
  const earmag_plugin_v1 full = full_table(table);
  if (const std::string why = table_problem(full, path); !why.empty()) return fail(LoadFailure::kMissingSymbols, why);
  std::shared_ptr<PluginLibrary> lib(new PluginLibrary(path, handle, full));
  handle = nullptr;  // owned by lib
  return lib;
}

std::vector<std::string> PluginLibrary::host_settings() const {
  std::vector<std::string> out;
  const std::string all = table_.host_settings != nullptr ? table_.host_settings : "";
  for (size_t a = 0; a < all.size();) {
    const size_t b = std::min(all.find(',', a), all.size());
    if (b > a) out.push_back(all.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

Result<std::shared_ptr<PluginLibrary>> PluginLibrary::open(const std::string& path) {
  LoadError error;
  auto lib = open(path, &error);
  if (!lib) return make_error(error.message);
  return lib;
}

}  // namespace earmag::host
