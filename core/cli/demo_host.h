// The host child process both forms of `earmag demo` run against: started as
// `earmag --log-level warn run --config FILE ...`, then waited for until its
// stages are matched on DDS, so no demo data is sent before anyone listens.
#pragma once

#include "util/subprocess.h"

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace earmag::cli {

// `earmag --log-level warn run --config CONFIG EXTRA...`; empty after saying
// why on stderr.
std::optional<Subprocess> start_demo_host(const std::string& config, const std::vector<std::string>& extra = {});

// Polls until matched() holds: kExitOk, or the demo's exit code after saying
// on stderr why not (the host exited, "WHAT did not appear on DDS within
// TIMEOUT_S s", or a stop signal).
int wait_for_demo_host(Subprocess& host, const std::function<bool()>& matched, int timeout_s,
                       const std::string& what);

}  // namespace earmag::cli
