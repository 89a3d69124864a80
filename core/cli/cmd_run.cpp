// `earmag run --config FILE`: run a host until SIGINT/SIGTERM (or --duration).
#include "cli/commands.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "config/host_config.h"
#include "host/host.h"

#include <spdlog/spdlog.h>

#include <csignal>
#include <chrono>
#include <iostream>

namespace earmag::cli {
namespace {

struct RunOptions {
  std::string config;
  double duration_s = 0;
  std::string host_id;
  int domain_id = -1;
};

int run(const RunOptions& o) {
  auto cfg = config::load_host_config(o.config);
  if (!cfg) {
    std::cerr << "earmag run: " << cfg.error().message << "\n";
    return kExitConfig;
  }
  if (!o.host_id.empty()) cfg->host_id = o.host_id;
  if (o.domain_id >= 0) cfg->domain_id = static_cast<uint32_t>(o.domain_id);
  auto host = host::Host::prepare(*cfg);
  if (!host) {
    std::cerr << "earmag run: " << host.error().message << "\n";
    return kExitPlugin;
  }
  if (Status s = (*host)->start(); !s) {
    std::cerr << "earmag run: " << s.message() << "\n";
    return (*host)->failure() == host::StartFailure::kDds ? kExitDds : kExitPlugin;
  }
  spdlog::info("host '{}' running {} plugin(s) from {}; stop with Ctrl-C", cfg->host_id,
               cfg->plugins.size(), cfg->file);
  const auto start = std::chrono::steady_clock::now();
  int sig = 0;
  for (;;) {
    double wait = cfg->diagnostics_period_s;
    if (o.duration_s > 0) {
      const double left =
          o.duration_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (left <= 0) break;
      wait = std::min(wait, left);
    }
    sig = wait_for_stop(wait);
    (*host)->publish_diagnostics();
    if (sig != 0) break;
  }
  spdlog::info("host '{}' stopping ({})", cfg->host_id,
               sig != 0 ? (sig == SIGINT ? "SIGINT" : "SIGTERM") : "duration reached");
  (*host)->stop();
  spdlog::info("host '{}' stopped cleanly", cfg->host_id);
  return kExitOk;
}

}  // namespace

void add_run_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<RunOptions>();
  CLI::App* cmd = app.add_subcommand("run", "Run a host: load the configured plugins and serve DDS");
  cmd->add_option("-c,--config", opts->config, "host configuration (YAML)")->required();
  cmd->add_option("--duration", opts->duration_s, "stop after this many seconds (0: until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--host-id", opts->host_id, "override host.id from the config");
  cmd->add_option("--domain", opts->domain_id, "override host.domain_id from the config")
      ->check(CLI::Range(0, 232));
  cmd->callback([opts, exit_code] { *exit_code = run(*opts); });
}

}  // namespace earmag::cli
