// `earmag status`: the diagnostics of every running host on the domain.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "dds/typed_endpoints.h"
#include "msgs/message_json.h"

#include <cstdio>
#include <iostream>
#include <map>
#include <mutex>

namespace earmag::cli {
namespace {

struct StatusOptions {
  DdsOptions dds;
  double wait_s = 2.5;
  bool json = false;
};

std::string reasons(const msg::Diagnostics& d) {
  std::string s;
  for (const auto& r : d.rejected())
    s += (s.empty() ? "" : ", ") + r.reason().to_string() + "=" + std::to_string(r.count());
  return s.empty() ? "-" : s;
}

int status(const StatusOptions& o) {
  auto ctx = dds::DdsContext::create(o.dds.participant("earmag status"));
  if (!ctx) {
    std::cerr << "earmag status: " << ctx.error().message << "\n";
    return kExitDds;
  }
  std::mutex m;
  std::map<std::pair<std::string, std::string>, msg::Diagnostics> latest;
  auto reader = dds::make_typed_reader<msg::Diagnostics>(
      **ctx, o.dds.topics().resolve("diagnostics"), [&](const msg::Diagnostics& d, int64_t) {
        std::lock_guard<std::mutex> lock(m);
        latest[{d.host_id().to_string(), d.plugin().to_string()}] = d;
      });
  if (!reader) {
    std::cerr << "earmag status: " << reader.error().message << "\n";
    return kExitDds;
  }
  const bool interrupted = wait_for_stop(o.wait_s) != 0;
  reader->reset();
  std::lock_guard<std::mutex> lock(m);
  if (o.json) {
    nlohmann::json all = nlohmann::json::array();
    for (const auto& [k, d] : latest) all.push_back(msgs::to_json(d));
    std::cout << all.dump(2) << "\n";
  } else if (!latest.empty()) {
    std::printf("%-16s %-18s %-16s %-12s %10s %10s %8s %6s  %s\n", "HOST", "PLUGIN", "LIBRARY",
                "STATE", "RECEIVED", "PUBLISHED", "DROPPED", "ERRORS", "REJECTED");
    for (const auto& [k, d] : latest) {
      std::string state = msgs::name_of(d.state());
      state = state.substr(std::string("PLUGIN_").size());
      std::printf("%-16s %-18s %-16s %-12s %10llu %10llu %8llu %6llu  %s\n", k.first.c_str(),
                  k.second.c_str(), (d.library().to_string() + " " + d.library_version().to_string()).c_str(),
                  state.c_str(), static_cast<unsigned long long>(d.received()),
                  static_cast<unsigned long long>(d.published()),
                  static_cast<unsigned long long>(d.dropped()),
                  static_cast<unsigned long long>(d.errors()), reasons(d).c_str());
      if (!d.last_error().to_string().empty())
        std::printf("%-16s   last error: %s\n", "", d.last_error().to_string().c_str());
    }
  }
  if (latest.empty()) {
    if (!o.json)
      std::cerr << "earmag status: no host published diagnostics on " << (*ctx)->description()
                << " within " << o.wait_s << " s\n";
    return interrupted ? kExitInterrupted : kExitNoData;
  }
  return kExitOk;
}

}  // namespace

void add_status_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<StatusOptions>();
  CLI::App* cmd = app.add_subcommand("status", "Show the diagnostics of running hosts");
  cmd->add_option("--wait", opts->wait_s, "listen this long, seconds (hosts publish every period)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_flag("--json", opts->json, "machine-readable output");
  add_dds_options(*cmd, opts->dds);
  cmd->callback([opts, exit_code] { *exit_code = status(*opts); });
}

}  // namespace earmag::cli
