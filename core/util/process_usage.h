// What a process has used so far, read from /proc (Linux).
//
// Why: `earmag bench gateway` charges CPU time and memory to the processes it
// started (the host, the bare subscriber) while they run, without asking them.
#pragma once

#include "util/result.h"

#include <sys/types.h>

#include <cstdint>

namespace earmag {

struct ProcessUsage {
  double cpu_s = 0;          // user + system CPU time so far, seconds
  int64_t rss_kb = 0;        // resident set now (VmRSS)
  int64_t peak_rss_kb = 0;   // highest resident set so far (VmHWM)
};

// An error when the process is gone or /proc cannot be read.
Result<ProcessUsage> process_usage(pid_t pid);

}  // namespace earmag
