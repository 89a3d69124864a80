// `earmag replay --lockstep`: the recording through the configured plugins in
// process (core/replay/lockstep_replay.h), outputs into a new recording.
#pragma once

#include "replay/lockstep_replay.h"

#include <string>

namespace earmag::cli {

struct LockstepCliOptions {
  std::string config;  // host config (plugins and their parameters)
  replay::LockstepOptions replay;
  bool quiet = false;
};

int run_lockstep_replay(const LockstepCliOptions& o);

}  // namespace earmag::cli
