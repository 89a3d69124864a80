// Lockstep replay: a recording through a host's plugins, in process, as fast
// as the CPU allows, the same way every time.
//
// Why: every accuracy figure, regression test and partner comparison must
// come from the plugins a gateway runs, fed exactly what was recorded, and
// the result must be reproducible to the byte (evaluation protocol). So the
// driver loads the configured plugins into a Host running on an in-process
// transport (lockstep_transport.h) with inline strands, a manual clock and
// sample-time timers, then walks the recording in log-time order:
//
//   for each recorded message at time t:
//     fire the timers due at or before t; set the host clock to t;
//     deliver the message to every plugin reading its topic;
//     take everything published as a result (and what that causes, in
//     publication order), record it, and deliver it in turn.
//
// Plugins see the recorded log time as the host clock and receive time, and
// the recorded publish time as the source time. Recorded topics that one of
// the plugins publishes are not replayed (a recording of a live gateway holds
// the old outputs; the replay makes new ones) and are listed in the report.
// The output recording holds the replayed inputs (unless outputs_only) and
// every output, with the host's diagnostics every diagnostics_period_s of
// sample time; two runs with the same input, plugins and config give
// byte-identical files.
//
//   LockstepOptions o; o.input = "run.mcap"; o.output = "out.mcap";
//   auto cfg = config::load_host_config("deploy/gateway.yaml");
//   auto report = run_lockstep(*cfg, o, nullptr);
#pragma once

#include "config/host_config.h"
#include "host/host.h"
#include "util/result.h"

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace earmag::replay {

struct LockstepOptions {
  std::string input;          // MCAP recording to replay
  std::string output;         // MCAP recording to write (replaced)
  bool outputs_only = false;  // leave the replayed inputs out of the output
  bool recover = false;       // replay the complete prefix of a damaged recording
  double start_offset_s = 0;  // skip this much of the recording's beginning
  double duration_s = 0;      // replay at most this much (0: all)
};

struct LockstepReport {
  uint64_t input_messages = 0;     // recorded messages replayed (delivered or not)
  uint64_t deliveries = 0;         // plugin reader deliveries, inputs and outputs
  uint64_t unread_messages = 0;    // replayed messages no plugin reads
  uint64_t outputs = 0;            // messages the plugins published
  uint64_t timer_firings = 0;
  uint64_t timer_skipped = 0;
  uint64_t messages_written = 0;
  uint64_t bytes_written = 0;
  double recording_span_s = 0;     // sample time replayed
  std::map<std::string, uint64_t> outputs_per_topic;  // logical topic -> count
  std::vector<std::string> skipped_topics;   // recorded topics not replayed, with why
  std::string damage;                        // set when a damaged input was recovered
  std::vector<std::pair<std::string, host::InstanceSnapshot>> instances;  // final counters
};

// Progress: called every few thousand messages with (position, span) in s.
using LockstepProgress = std::function<void(double position_s, double span_s)>;

// Errors: unreadable or damaged recording (with its byte offset), a plugin
// that fails to load/configure/activate (config file:line), a recorded topic
// whose type differs from what a plugin reads, the output not writable.
// failure (optional) says which kind, for exit codes.
Result<LockstepReport> run_lockstep(const config::HostConfig& config, const LockstepOptions& options,
                                    const LockstepProgress& progress,
                                    host::StartFailure* failure = nullptr);

}  // namespace earmag::replay
