// `earmag status`: the diagnostics of every running host on the domain.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "dds/typed_endpoints.h"
#include "host/ingress_report.h"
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

using PluginKey = std::pair<std::string, std::string>;  // host, plugin
using TopicKey = std::pair<std::string, std::string>;   // host, input topic

std::string reasons(const msg::Diagnostics& d) {
  std::string s;
  for (const auto& r : d.rejected())
    s += (s.empty() ? "" : ", ") + r.reason().to_string() + "=" + std::to_string(r.count());
  return s.empty() ? "-" : s;
}

// What each host received per input topic, and everything lost on the way in.
void print_ingress(const std::map<TopicKey, msg::IngressDiagnostics>& ingress) {
  if (ingress.empty()) return;
  std::printf("\n%-16s %-30s %7s %10s %10s %8s %9s %8s  %s\n", "HOST", "INPUT TOPIC", "READERS",
              "RECEIVED", "DELIVERED", "LOST", "REFUSED", "ADMITTED", "LOSS");
  for (const auto& [k, d] : ingress) {
    const unsigned long long lost = d.dds_lost() + d.dds_rejected_instances() +
                                    d.dds_rejected_samples() + d.dds_rejected_per_instance() +
                                    d.missing_packets();
    const std::string admitted =
        d.capacity() > 0 ? std::to_string(d.admitted()) + "/" + std::to_string(d.capacity()) : "-";
    const std::string what = host::describe_loss(d);
    std::printf("%-16s %-30s %7u %10llu %10llu %8llu %9llu %8s  %s\n", k.first.c_str(),
                k.second.c_str(), d.readers(), static_cast<unsigned long long>(d.received()),
                static_cast<unsigned long long>(d.delivered()), lost,
                static_cast<unsigned long long>(d.over_capacity()), admitted.c_str(),
                what.empty() ? "none" : what.c_str());
  }
}

// The latest of each, as the DDS threads hear them (hence the mutex).
struct Heard {
  std::mutex m;
  std::map<PluginKey, msg::Diagnostics> latest;
  std::map<TopicKey, msg::IngressDiagnostics> ingress;
};

void print_json(const Heard& h) {
  nlohmann::json all = nlohmann::json::array();
  for (const auto& [k, d] : h.latest) all.push_back(msgs::to_json(d));
  nlohmann::json topics = nlohmann::json::array();
  for (const auto& [k, d] : h.ingress) topics.push_back(msgs::to_json(d));
  std::cout << nlohmann::json{{"plugins", all}, {"ingress", topics}}.dump(2) << "\n";
}

void print_plugins(const std::map<PluginKey, msg::Diagnostics>& latest) {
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

int status(const StatusOptions& o) {
  auto ctx = open_dds(o.dds, "earmag status");
  if (!ctx) return kExitDds;
  Heard heard;
  auto reader = dds::make_typed_reader<msg::Diagnostics>(
      *ctx, o.dds.topics().resolve("diagnostics"), [&heard](const msg::Diagnostics& d, int64_t) {
        std::lock_guard<std::mutex> lock(heard.m);
        heard.latest[{d.host_id().to_string(), d.plugin().to_string()}] = d;
      });
  if (!reader) {
    std::cerr << "earmag status: " << reader.error().message << "\n";
    return kExitDds;
  }
  auto ingress_reader = dds::make_typed_reader<msg::IngressDiagnostics>(
      *ctx, o.dds.topics().resolve("diagnostics/ingress"),
      [&heard](const msg::IngressDiagnostics& d, int64_t) {
        std::lock_guard<std::mutex> lock(heard.m);
        heard.ingress[{d.host_id().to_string(), d.topic().to_string()}] = d;
      });
  if (!ingress_reader) {
    std::cerr << "earmag status: " << ingress_reader.error().message << "\n";
    return kExitDds;
  }
  const bool interrupted = wait_for_stop(o.wait_s) != 0;
  report_dds_loss("earmag status", **reader);
  reader->reset();
  ingress_reader->reset();
  std::lock_guard<std::mutex> lock(heard.m);
  if (o.json) {
    print_json(heard);
  } else if (!heard.latest.empty()) {
    print_plugins(heard.latest);
    print_ingress(heard.ingress);
  }
  if (heard.latest.empty()) {
    if (!o.json)
      std::cerr << "earmag status: no host published diagnostics on " << ctx->description()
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
