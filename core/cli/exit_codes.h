// Exit codes of the earmag CLI; docs/cli.md lists them for operators and scripts.
#pragma once

namespace earmag::cli {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;      // the command ran and failed (e.g. demo accuracy check)
constexpr int kExitUsage = 2;        // bad command line
constexpr int kExitConfig = 3;       // invalid configuration file
constexpr int kExitPlugin = 4;       // a plugin failed to load, configure or activate
constexpr int kExitDds = 5;          // DDS participant/profile/endpoint failure
constexpr int kExitNoData = 6;       // nothing received in time (echo --count, status)
constexpr int kExitInterrupted = 130;  // stopped by SIGINT before completing a bounded task

}  // namespace earmag::cli
