// earmag: the single command-line entry point (docs/cli.md).
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "earmag/plugin_abi.h"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

#ifndef EARMAG_VERSION
#define EARMAG_VERSION "0.0.0"
#endif

int main(int argc, char** argv) {
  using namespace earmag::cli;
  block_stop_signals();  // before any thread: see signals.h
  spdlog::set_default_logger(spdlog::stderr_color_mt("earmag"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  route_dds_log_to_stderr();

  CLI::App app{"earmag: automatic, user-transparent earbud magnetometer calibration over DDS"};
  app.set_version_flag("--version", std::string("earmag ") + EARMAG_VERSION +
                                        " (plugin ABI " + std::to_string(EARMAG_PLUGIN_ABI_VERSION) + ")");
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "debug, info, warn or error")
      ->check(CLI::IsMember({"debug", "info", "warn", "error"}))
      ->capture_default_str();
  app.require_subcommand(1);
  app.parse_complete_callback([&] { spdlog::set_level(spdlog::level::from_str(log_level)); });

  int exit_code = kExitOk;
  add_run_command(app, &exit_code);
  add_plugins_command(app, &exit_code);
  add_echo_command(app, &exit_code);
  add_status_command(app, &exit_code);
  add_demo_command(app, &exit_code);
  add_field_command(app, &exit_code);
  add_sim_command(app, &exit_code);
  add_record_command(app, &exit_code);
  add_replay_command(app, &exit_code);
  add_eval_command(app, &exit_code);
  add_import_command(app, &exit_code);
  add_bench_command(app, &exit_code);
  add_security_command(app, &exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }
  return exit_code;
}
