// `earmag demo --config FILE`: the whole chain end to end over DDS, in three
// processes: a host running the configured pipeline, `earmag sim --live`
// playing a scenario into it, and this process watching the outcome — each
// bud's and each user's fused heading against the simulator's ground truth
// after the bud's first committed calibration, next to the uncalibrated error.
#pragma once

#include "cli/common.h"

#include <cstdint>
#include <string>

namespace earmag::cli {

struct PipelineDemoOptions {
  DdsOptions dds;
  std::string config;           // host config (deploy/gateway.yaml)
  std::string scenario = "large-angles";  // big head turns: references span enough heading to calibrate
  uint64_t seed = 1;
  double duration_s = 300;      // simulated
  double rate = 10;             // simulation speed, × real time
  double max_mean_error_deg = 3.0;
  double max_p95_error_deg = 5.0;
  bool quiet = false;
};

int run_pipeline_demo(const PipelineDemoOptions& o);

}  // namespace earmag::cli
