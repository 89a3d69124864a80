// broad_filter_eval [options] TRIAL.csv...: earmag's orientation filter over
// BROAD trials, scored as ../shared/reference/anchor-broad-vqf.md scores
// (broad/filter_score.h), one line per trial.
//
// Options (any order with the files):
//   --no-latency      no magnetometer latency estimate (fixed 0)
//   --set NAME=VALUE  a numeric option or a flag (0/1) of OrientationFilterOptions by name
//                     (ablations; the defaults are the product)
//   --mag-shift N     magnetometer row i+N fed at row i's stamp (N < 0: extra latency)
//   --imu-every N     every Nth IMU row (a slower IMU); --mag-every N likewise
//
// Run: build/bin/broad_filter_eval ../shared/data/broad/*.csv
// The filter's cost per sample is benchmarked by build/bin/heading_bench.
//
// BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust
// Inertial Orientation Estimation", Data 6(7), 2021, doi:10.3390/data6070072, CC BY 4.0.
#include "broad/filter_score.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

// --set name=value (experiments; the defaults are the product).
bool set_option(earmag::domain::OrientationFilterOptions* o, const std::string& kv) {
  const size_t eq = kv.find('=');
  if (eq == std::string::npos) return false;
  const std::string k = kv.substr(0, eq);
  const double v = std::strtod(kv.c_str() + eq + 1, nullptr);
  struct { const char* name; double* p; } numbers[] = {
      {"tau_acc_s", &o->tau_acc_s}, {"accel_dynamic_mps2", &o->accel_dynamic_mps2},
      {"accel_min_trust", &o->accel_min_trust}, {"tau_mag_s", &o->tau_mag_s},
      {"mag_norm_threshold", &o->mag_norm_threshold}, {"mag_dip_threshold_deg", &o->mag_dip_threshold_deg},
      {"mag_latency_init_s", &o->mag_latency_init_s}, {"max_mag_latency_s", &o->max_mag_latency_s},
      {"mag_latency_window_s", &o->mag_latency_window_s}, {"mag_latency_highpass_s", &o->mag_latency_highpass_s},
      {"tau_mag_max_s", &o->tau_mag_max_s}, {"tau_mag_min_s", &o->tau_mag_min_s},
      {"mag_drift_window_s", &o->mag_drift_window_s}, {"bias_vertical_forgetting", &o->bias_vertical_forgetting},
      {"bias_sigma_motion_dps", &o->bias_sigma_motion_dps}, {"bias_sigma_mag_dps", &o->bias_sigma_mag_dps},
      {"mag_heading_noise_deg", &o->mag_heading_noise_deg}, {"mag_error_correlation_s", &o->mag_error_correlation_s},
  };
  for (auto& e : numbers)
    if (k == e.name) { *e.p = v; return true; }
  struct { const char* name; bool* p; } flags[] = {
      {"adaptive_tau_mag", &o->adaptive_tau_mag}, {"mag_bias_estimation", &o->mag_bias_estimation},
      {"estimate_mag_latency", &o->estimate_mag_latency}, {"mag_latency_huber", &o->mag_latency_huber},
      {"mag_first_field_at_rest", &o->mag_first_field_at_rest},
      {"mag_first_field_in_motion", &o->mag_first_field_in_motion},
  };
  for (auto& e : flags)
    if (k == e.name) { *e.p = v != 0; return true; }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  earmag::domain::OrientationFilterOptions options;
  earmag::broad::FeedOptions feed;
  std::vector<std::string> files;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    const bool has_value = a + 1 < argc;
    if (arg == "--no-latency") options.estimate_mag_latency = false;
    else if (arg == "--mag-shift" && has_value) feed.mag_shift = std::atoi(argv[++a]);
    else if (arg == "--imu-every" && has_value) feed.imu_every = std::atoi(argv[++a]);
    else if (arg == "--mag-every" && has_value) feed.mag_every = std::atoi(argv[++a]);
    else if (arg == "--set" && has_value) {
      if (!set_option(&options, argv[++a])) {
        std::fprintf(stderr, "broad_filter_eval: --set %s: unknown option\n", argv[a]);
        return 2;
      }
    } else if (arg.rfind("--", 0) == 0) {
      std::fprintf(stderr, "broad_filter_eval: unknown option %s\n", arg.c_str());
      return 2;
    } else {
      files.push_back(arg);
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: broad_filter_eval [--no-latency] [--set NAME=VALUE] [--mag-shift N] "
                         "[--imu-every N] [--mag-every N] TRIAL.csv...\n");
    return 2;
  }
  std::printf("%-48s %8s %9s %9s %9s %9s %9s\n", "trial", "scored", "rmse_deg", "mean_deg", "in_3sigma",
              "tilt_deg", "lat_ms");
  for (const std::string& path : files) {
    auto trial = earmag::broad::read_trial_csv(path);
    if (!trial) {
      std::fprintf(stderr, "broad_filter_eval: %s\n", trial.error().message.c_str());
      return 1;
    }
    const auto s = earmag::broad::score_orientation_filter(*trial, options, feed);
    std::printf("%-48s %8zu %9.3f %9.3f %8.1f%% %9.3f %9.2f\n", path.substr(path.find_last_of('/') + 1).c_str(),
                s.scored, s.rmse_deg, s.mean_deg, 100.0 * s.within_3sigma, s.tilt_rmse_deg, s.latency_ms);
  }
  return 0;
}
