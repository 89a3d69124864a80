// A recording through deploy/gateway.yaml in lockstep, the way the
// acceptance tests run the shipped pipeline.
#pragma once

#include "config/host_config.h"
#include "replay/lockstep_replay.h"
#include "support/test_env.h"
#include "util/result.h"

#include <string>

namespace earmag::test {

// Replays `in` through the shipped gateway config into `out`.
inline Status run_gateway_lockstep(const std::string& in, const std::string& out) {
  auto cfg = config::load_host_config(source_dir() + "/deploy/gateway.yaml");
  if (!cfg) return cfg.error();
  replay::LockstepOptions lo;
  lo.input = in;
  lo.output = out;
  auto lr = replay::run_lockstep(*cfg, lo, nullptr);
  if (!lr) return lr.error();
  return Status();
}

}  // namespace earmag::test
