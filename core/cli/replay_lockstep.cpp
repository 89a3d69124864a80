#include "cli/replay_lockstep.h"

#include "cli/exit_codes.h"
#include "config/host_config.h"

#include <chrono>
#include <cstdio>
#include <iostream>

namespace earmag::cli {

int run_lockstep_replay(const LockstepCliOptions& o) {
  auto cfg = config::load_host_config(o.config);
  if (!cfg) {
    std::cerr << "earmag replay: " << cfg.error().message << "\n";
    return kExitConfig;
  }
  const auto wall0 = std::chrono::steady_clock::now();
  replay::LockstepProgress progress;
  if (!o.quiet)
    progress = [](double pos, double span) {
      const int bar = span > 0 ? static_cast<int>(30 * pos / span) : 30;
      std::fprintf(stderr, "\r[%-30s] %7.1f / %.1f s", std::string(static_cast<size_t>(bar), '#').c_str(), pos, span);
    };
  auto failure = host::StartFailure::kNone;
  auto r = replay::run_lockstep(*cfg, o.replay, progress, &failure);
  if (!o.quiet) std::fprintf(stderr, "\n");
  if (!r) {
    std::cerr << "earmag replay: " << r.error().message << "\n";
    switch (failure) {
      case host::StartFailure::kConfig: return kExitConfig;
      case host::StartFailure::kPlugin: return kExitPlugin;
      default: return kExitFailure;
    }
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (!r->damage.empty()) std::printf("earmag replay: input damaged, replayed the complete prefix: %s\n", r->damage.c_str());
  for (const auto& s : r->skipped_topics) std::printf("earmag replay: not replayed: %s\n", s.c_str());
  std::printf("earmag replay: lockstep %.1f s of recording in %.2f s (%.0fx): %llu inputs (%llu read by no plugin), "
              "%llu outputs, %llu deliveries, %llu timer firings\n",
              r->recording_span_s, wall_s, wall_s > 0 ? r->recording_span_s / wall_s : 0.0,
              static_cast<unsigned long long>(r->input_messages), static_cast<unsigned long long>(r->unread_messages),
              static_cast<unsigned long long>(r->outputs), static_cast<unsigned long long>(r->deliveries),
              static_cast<unsigned long long>(r->timer_firings));
  for (const auto& [topic, count] : r->outputs_per_topic)
    std::printf("  %-24s %llu\n", topic.c_str(), static_cast<unsigned long long>(count));
  bool errors = false;
  for (const auto& [name, snap] : r->instances) {
    if (snap.errors == 0 && snap.dropped == 0) continue;
    errors = errors || snap.errors > 0;
    std::printf("  plugin %s: %llu errors, %llu dropped%s%s\n", name.c_str(),
                static_cast<unsigned long long>(snap.errors), static_cast<unsigned long long>(snap.dropped),
                snap.last_error.empty() ? "" : ", last: ", snap.last_error.c_str());
  }
  std::printf("earmag replay: wrote %s (%llu messages, %llu bytes)\n", o.replay.output.c_str(),
              static_cast<unsigned long long>(r->messages_written), static_cast<unsigned long long>(r->bytes_written));
  return errors ? kExitFailure : kExitOk;
}

}  // namespace earmag::cli
