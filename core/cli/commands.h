// Each subcommand registers itself on the CLI11 app; its callback stores the
// exit code in *exit_code.
#pragma once

#include <CLI/CLI.hpp>

namespace earmag::cli {

void add_run_command(CLI::App& app, int* exit_code);
void add_plugins_command(CLI::App& app, int* exit_code);
void add_echo_command(CLI::App& app, int* exit_code);
void add_status_command(CLI::App& app, int* exit_code);
void add_demo_command(CLI::App& app, int* exit_code);
void add_field_command(CLI::App& app, int* exit_code);
void add_sim_command(CLI::App& app, int* exit_code);
void add_record_command(CLI::App& app, int* exit_code);
void add_replay_command(CLI::App& app, int* exit_code);
void add_eval_command(CLI::App& app, int* exit_code);
void add_import_command(CLI::App& app, int* exit_code);
void add_bench_command(CLI::App& app, int* exit_code);
void add_security_command(CLI::App& app, int* exit_code);

}  // namespace earmag::cli
