// `earmag plugins`: what is installed (or configured): name, version, ABI, ports, parameters.
#include "cli/commands.h"
#include "cli/exit_codes.h"
#include "config/host_config.h"
#include "earmag/domain/host_settings.h"
#include "host/plugin_library.h"
#include "earmag/number_text.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <set>

namespace earmag::cli {
namespace {

struct PluginsOptions {
  std::string config;
  std::vector<std::string> dirs;
  bool json = false;
  bool markdown = false;
  bool verbose = false;
};

const char* type_name(uint32_t t) {
  switch (t) {
    case EARMAG_PARAM_BOOL: return "bool";
    case EARMAG_PARAM_INT: return "int";
    case EARMAG_PARAM_DOUBLE: return "double";
    case EARMAG_PARAM_STRING: return "string";
  }
  return "?";
}

nlohmann::json describe_params(const earmag_param_decl* decls, uint32_t count) {
  nlohmann::json params = nlohmann::json::array();
  for (uint32_t i = 0; i < count; ++i) {
    const auto& p = decls[i];
    nlohmann::json pj = {{"name", p.name}, {"type", type_name(p.type)},
                         {"default", p.default_value ? p.default_value : ""},
                         {"unit", p.unit ? p.unit : ""},
                         {"description", p.description ? p.description : ""}};
    if (p.min_value <= p.max_value) pj["range"] = {p.min_value, p.max_value};
    params.push_back(pj);
  }
  return params;
}

nlohmann::json describe(const host::PluginLibrary& lib) {
  const auto& t = lib.table();
  nlohmann::json j = {{"name", t.name}, {"version", t.version}, {"abi", t.abi_version},
                      {"path", lib.path()}, {"description", t.description ? t.description : ""}};
  auto ports = [](const earmag_port_decl* p, uint32_t n) {
    nlohmann::json a = nlohmann::json::array();
    for (uint32_t i = 0; i < n; ++i) a.push_back({{"topic", p[i].topic}, {"type", p[i].type_name}});
    return a;
  };
  j["inputs"] = ports(t.inputs, t.input_count);
  j["outputs"] = ports(t.outputs, t.output_count);
  j["params"] = describe_params(t.params, t.param_count);
  j["host_settings"] = lib.host_settings();
  return j;
}

void print_text(const nlohmann::json& j, bool verbose) {
  std::cout << j["name"].get<std::string>() << " " << j["version"].get<std::string>() << "  (ABI "
            << j["abi"] << ")  " << j["path"].get<std::string>() << "\n";
  if (!j["description"].get<std::string>().empty())
    std::cout << "  " << j["description"].get<std::string>() << "\n";
  for (const char* dir : {"inputs", "outputs"}) {
    std::cout << "  " << dir << ":";
    for (const auto& p : j[dir])
      std::cout << " " << p["topic"].get<std::string>() << " [" << p["type"].get<std::string>() << "]";
    std::cout << "\n";
  }
  if (!j["host_settings"].empty()) {
    std::cout << "  host settings:";
    for (const auto& b : j["host_settings"]) std::cout << " " << b.get<std::string>() << ":";
    std::cout << "\n";
  }
  if (verbose) {
    for (const auto& p : j["params"]) {
      std::cout << "  param " << p["name"].get<std::string>() << " (" << p["type"].get<std::string>()
                << ", default " << p["default"].get<std::string>();
      if (p.contains("range")) std::cout << ", range " << p["range"][0] << ".." << p["range"][1];
      if (!p["unit"].get<std::string>().empty()) std::cout << ", " << p["unit"].get<std::string>();
      std::cout << "): " << p["description"].get<std::string>() << "\n";
    }
  } else {
    std::cout << "  params: " << j["params"].size() << " (--verbose lists them)\n";
  }
}

std::string cell(std::string text) {  // a Markdown table cell: no pipes, no line breaks
  for (char& c : text)
    if (c == '\n') c = ' ';
  std::string out;
  for (char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

void print_param_table(const nlohmann::json& params) {
  std::cout << "| parameter | type | default | range | unit | description |\n|---|---|---|---|---|---|\n";
  for (const auto& p : params) {
    std::string range = "–";
    if (p.contains("range"))
      range = sdk::shortest_text(p["range"][0].get<double>()) + " .. " + sdk::shortest_text(p["range"][1].get<double>());
    const std::string def = p["default"].get<std::string>();
    std::cout << "| `" << p["name"].get<std::string>() << "` | " << p["type"].get<std::string>() << " | "
              << (def.empty() ? "(empty)" : "`" + cell(def) + "`") << " | " << range << " | "
              << cell(p["unit"].get<std::string>()) << " | " << cell(p["description"].get<std::string>()) << " |\n";
  }
}

// docs/parameters.md: the host-wide settings and every plugin's parameters,
// from their own declarations.
void print_markdown(const std::vector<nlohmann::json>& plugins) {
  std::cout << "# Plugin parameters\n\n"
               "Generated from the declarations (each plugin's ParamSchema, earmag/params.hpp; the host-wide "
               "settings' earmag/domain/host_settings.h): "
               "`build/bin/earmag plugins --markdown --dir build/plugins > docs/parameters.md`. "
               "`cli_test` fails when this page and the plugins disagree.\n"
               "\n## Host-wide settings\n\n"
               "Set once in the host config's `site:` and `limits:` blocks ([configuration.md](configuration.md)) "
               "and given to every plugin through its context; a plugin lists the blocks it reads. Not plugin "
               "parameters: a plugin's `params:` cannot set them.\n\n";
  const auto& host = domain::host_setting_params();
  print_param_table(describe_params(host.decls(), host.count()));
  for (const auto& j : plugins) {
    std::cout << "\n## " << j["name"].get<std::string>() << " " << j["version"].get<std::string>() << "\n\n"
              << cell(j["description"].get<std::string>()) << "\n\n";
    if (!j["host_settings"].empty()) {
      std::string blocks;
      for (const auto& b : j["host_settings"]) blocks += (blocks.empty() ? "`" : ", `") + b.get<std::string>() + ":`";
      std::cout << "Reads the host-wide " << blocks << " (above).\n\n";
    }
    if (j["params"].empty()) {
      std::cout << "No parameters.\n";
      continue;
    }
    print_param_table(j["params"]);
  }
}

int list(const PluginsOptions& o) {
  std::vector<std::string> files;
  std::vector<std::string> errors;
  if (!o.config.empty()) {
    auto cfg = config::load_host_config(o.config);
    if (!cfg) {
      std::cerr << "earmag plugins: " << cfg.error().message << "\n";
      return kExitConfig;
    }
    for (const auto& p : cfg->plugins) files.push_back(p.library_path);
  } else {
    std::vector<std::string> dirs = o.dirs.empty() ? config::default_plugin_search_path() : o.dirs;
    std::set<std::string> seen;
    for (const auto& d : dirs) {
      std::error_code ec;
      if (!std::filesystem::is_directory(d, ec)) continue;
      std::vector<std::string> here;
      for (const auto& e : std::filesystem::directory_iterator(d, ec)) {
        const std::string name = e.path().filename().string();
        if (name.rfind("libearmag_", 0) == 0 && e.path().extension() == ".so") here.push_back(e.path().string());
      }
      std::sort(here.begin(), here.end());
      for (auto& f : here) {
        const std::string canon = std::filesystem::weakly_canonical(f, ec).string();
        if (seen.insert(canon).second) files.push_back(f);
      }
    }
  }
  nlohmann::json all = nlohmann::json::array();
  std::vector<nlohmann::json> described;
  int failed = 0;
  for (const auto& f : files) {
    auto lib = host::PluginLibrary::open(f);
    if (!lib) {
      ++failed;
      if (o.json) all.push_back({{"path", f}, {"error", lib.error().message}});
      else std::cerr << "earmag plugins: " << lib.error().message << "\n";
      continue;
    }
    const auto j = describe(**lib);
    if (o.json) all.push_back(j);
    else if (o.markdown) described.push_back(j);
    else print_text(j, o.verbose);
  }
  if (o.json) std::cout << all.dump(2) << "\n";
  if (o.markdown) {
    std::sort(described.begin(), described.end(),
              [](const auto& a, const auto& b) { return a["name"] < b["name"]; });
    print_markdown(described);
  }
  if (files.empty() && !o.json && !o.markdown) std::cout << "no plugins found\n";
  // A plugin that was asked for (a config's, or one in a directory named with
  // --dir, where a partner checks what they built) and does not load is a
  // failure; a stray broken file on the default search path is worth the message.
  const bool asked = !o.config.empty() || !o.dirs.empty();
  return (asked && failed > 0) ? kExitPlugin : kExitOk;
}

}  // namespace

void add_plugins_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<PluginsOptions>();
  CLI::App* cmd = app.add_subcommand("plugins", "List installed or configured plugins");
  cmd->add_option("-c,--config", opts->config, "list the plugins of this host config instead");
  cmd->add_option("--dir", opts->dirs, "search these directories instead of the plugin path");
  cmd->add_flag("--json", opts->json, "machine-readable output");
  cmd->add_flag("--markdown", opts->markdown, "every parameter as a Markdown reference page (docs/parameters.md)");
  cmd->add_flag("-v,--verbose", opts->verbose, "also list every parameter");
  cmd->callback([opts, exit_code] { *exit_code = list(*opts); });
}

}  // namespace earmag::cli
