// `earmag demo`: the main job on an embedded default, end to end over DDS.
//
// Starts a real host (`earmag run`, a separate process) with the heading
// plugin, then plays one simulated user with two earbuds into it over the UDP
// loopback profile: raw magnetometer and IMU batches as a bridge would send
// them, and each bud's calibration. It prints the calibrated headings the host
// publishes next to their ground truth, and a summary of the error with the
// uncalibrated error beside it. Exit 0 only if headings arrived and are right.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/demo_pipeline.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "demo/demo_world.h"
#include "dds/typed_endpoints.h"
#include "util/subprocess.h"
#include "wmm/wmm.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <thread>

namespace earmag::cli {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct DemoOptions {
  DdsOptions dds;
  double duration_s = 20;
  uint64_t seed = 1;
  double lat = 52.2, lon = 0.12;  // Cambridge, UK: where the paper's data was taken
  double max_mean_error_deg = 3.0;
  bool quiet = false;
};

struct ErrorStats {
  std::vector<double> abs_errors;
  uint64_t received = 0;
  uint64_t valid = 0;
  double last_heading = NAN, last_truth = NAN;
  double mean() const {
    double s = 0;
    for (double e : abs_errors) s += e;
    return abs_errors.empty() ? NAN : s / static_cast<double>(abs_errors.size());
  }
  double percentile(double p) const {
    if (abs_errors.empty()) return NAN;
    std::vector<double> v = abs_errors;
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }
};

double diff_deg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

std::string write_demo_config(const DemoOptions& o, const std::string& profile) {
  const fs::path dir = fs::temp_directory_path() / ("earmag-demo-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "demo-host.yaml";
  std::ofstream out(file);
  out << "# Written by `earmag demo`: one host running the heading stage.\n"
      << "host:\n"
      << "  id: demo-gateway\n"
      << "  domain_id: " << o.dds.domain_id << "\n"
      << "  profile_file: " << profile << "\n"
      << "  profile: " << o.dds.profile_name << "\n"
      << "  namespace: " << o.dds.topic_namespace << "\n"
      << "plugins:\n"
      << "  - name: heading\n"
      << "    plugin: heading\n";
  return file.string();
}

int demo(const DemoOptions& o) {
  const std::string profile = o.dds.profile_file.empty() ? default_profile_file() : o.dds.profile_file;
  // The field where the user is, from WMM2025: the demo world's north is magnetic north.
  const auto& wmm = wmm::Model::wmm2025();
  const std::time_t now_t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now_t, &tm);
  double year = wmm::decimal_year_from_ymd(tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
  year = std::clamp(year, wmm.valid_from(), wmm.valid_until());
  auto field = wmm.evaluate({o.lat, o.lon, 0.0}, year);
  if (!field) {
    std::cerr << "earmag demo: " << field.error().message << "\n";
    return kExitUsage;
  }
  demo::DemoWorld world("demo", field->horizontal_nt / 1000.0, -field->down_nt / 1000.0, o.seed);

  const std::string config = write_demo_config(o, profile);
  std::printf("earmag demo: starting a host (earmag run --config %s)\n", config.c_str());
  auto host = Subprocess::start({{self_executable(), "--log-level", "warn", "run", "--config", config}, "", ""});
  if (!host) {
    std::cerr << "earmag demo: " << host.error().message << "\n";
    return kExitFailure;
  }

  auto ctx = dds::DdsContext::create(o.dds.participant("earmag demo"));
  if (!ctx) {
    std::cerr << "earmag demo: " << ctx.error().message << "\n";
    return kExitDds;
  }
  const auto names = o.dds.topics();
  auto mag_w = dds::TypedWriter<msg::MagBatch>::create(**ctx, names.resolve("raw/mag"));
  auto imu_w = dds::TypedWriter<msg::ImuBatch>::create(**ctx, names.resolve("raw/imu"));
  auto cal_w = dds::TypedWriter<msg::Calibration>::create(**ctx, names.resolve("calibration"));
  auto truth_w = dds::TypedWriter<msg::GroundTruth>::create(**ctx, names.resolve("truth"));
  if (!mag_w || !imu_w || !cal_w || !truth_w) {
    std::cerr << "earmag demo: cannot create DDS writers\n";
    return kExitDds;
  }

  std::mutex m;
  std::map<std::string, std::map<int64_t, double>> truth;  // device -> sample time -> heading
  std::map<std::string, ErrorStats> calibrated, uncalibrated;
  auto heading_r = dds::make_typed_reader<msg::Heading>(
      **ctx, names.resolve("heading"), [&](const msg::Heading& h, int64_t) {
        std::lock_guard<std::mutex> lock(m);
        const std::string dev = h.device_id().to_string();
        auto& st = calibrated[dev];
        ++st.received;
        auto& tmap = truth[dev];
        auto it = tmap.find(h.sample_time_ns());
        if (!h.valid() || it == tmap.end()) return;
        ++st.valid;
        st.abs_errors.push_back(std::abs(diff_deg(h.heading_deg(), it->second)));
        st.last_heading = h.heading_deg();
        st.last_truth = it->second;
      });
  if (!heading_r) {
    std::cerr << "earmag demo: " << heading_r.error().message << "\n";
    return kExitDds;
  }

  // Wait for the host's stage to be matched both ways before streaming.
  const auto wait_start = Clock::now();
  while (mag_w->raw().matched_readers() < 1 || imu_w->raw().matched_readers() < 1 ||
         (*heading_r)->matched_writers() < 1) {
    if (!host->running()) {
      std::cerr << "earmag demo: the host exited early (code " << host->wait(0) << ")\n";
      return kExitFailure;
    }
    if (Clock::now() - wait_start > std::chrono::seconds(20)) {
      std::cerr << "earmag demo: the host did not appear on DDS within 20 s\n";
      return kExitDds;
    }
    if (poll_stop() != 0) return kExitInterrupted;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::printf("earmag demo: host matched on %s; streaming user '%s' for %.0f s\n",
              (*ctx)->description().c_str(), world.user().c_str(), o.duration_s);

  const int64_t t0_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch()).count();
  for (int b = 0; b < 2; ++b) (void)cal_w->write(world.true_calibration(b, 1, t0_ns));

  // 80 Hz magnetometer in packets of 4, 100 Hz IMU in packets of 5: one
  // packet of each every 50 ms, as an earbud radio would send them.
  constexpr double kPacket = 0.05;
  const auto start = Clock::now();
  uint32_t seq = 0;
  double next_print = 1.0;
  bool interrupted = false;
  for (double t = 0; t < o.duration_s; t += kPacket, ++seq) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                              std::chrono::duration<double>(t + kPacket)));
    if (poll_stop() != 0) {
      interrupted = true;
      break;
    }
    for (int b = 0; b < 2; ++b) {
      const auto& bud = world.buds()[static_cast<size_t>(b)];
      msg::ImuBatch imu;
      imu.device_id(bud.device_id);
      imu.user_id(world.user());
      imu.packet_sequence(seq);
      for (int k = 0; k < 5; ++k) {
        const double ts = t + k * 0.01;
        imu.samples().push_back(world.imu_sample(b, ts, t0_ns + static_cast<int64_t>(ts * 1e9)));
      }
      imu.receive_time_ns(t0_ns + static_cast<int64_t>((t + kPacket) * 1e9));
      (void)imu_w->write(imu);

      msg::MagBatch mag;
      mag.device_id(bud.device_id);
      mag.user_id(world.user());
      mag.packet_sequence(seq);
      for (int k = 0; k < 4; ++k) {
        const double ts = t + k * 0.0125;
        const int64_t stamp = t0_ns + static_cast<int64_t>(ts * 1e9);
        const msg::MagSample s = world.mag_sample(b, ts, stamp);
        mag.samples().push_back(s);
        const double truth_deg = world.true_heading_deg(b, ts);
        std::lock_guard<std::mutex> lock(m);
        truth[bud.device_id][stamp] = truth_deg;
        const double raw = demo::DemoWorld::uncalibrated_heading_deg(s, world.bud_rotation(b, ts));
        uncalibrated[bud.device_id].abs_errors.push_back(std::abs(diff_deg(raw, truth_deg)));
      }
      mag.receive_time_ns(t0_ns + static_cast<int64_t>((t + kPacket) * 1e9));
      (void)mag_w->write(mag);

      msg::GroundTruth gt;
      gt.entity_id(bud.device_id);
      gt.sample_time_ns(t0_ns + static_cast<int64_t>(t * 1e9));
      gt.heading_deg(static_cast<float>(world.true_heading_deg(b, t)));
      (void)truth_w->write(gt);
    }
    if (!o.quiet && t + kPacket >= next_print) {
      next_print += 1.0;
      std::lock_guard<std::mutex> lock(m);
      std::printf("t=%5.1fs", t + kPacket);
      for (const auto& bud : world.buds()) {
        const auto& st = calibrated[bud.device_id];
        if (std::isnan(st.last_heading))
          std::printf("   %-12s   (no valid heading yet)           ", bud.device_id.c_str());
        else
          std::printf("   %-12s %6.1f deg (truth %6.1f, error %+5.1f)", bud.device_id.c_str(),
                      st.last_heading, st.last_truth, diff_deg(st.last_heading, st.last_truth));
      }
      std::printf("\n");
      std::fflush(stdout);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last headings in flight
  heading_r->reset();

  const int host_rc = host->terminate(10.0);
  std::printf("\nearmag demo: summary over %.0f s (heading error vs ground truth, degrees)\n", o.duration_s);
  std::printf("  %-12s %9s %9s %10s %9s %9s   %s\n", "device", "headings", "valid", "mean |err|",
              "p95", "max", "uncalibrated mean |err| (p95)");
  bool ok = !interrupted;
  std::lock_guard<std::mutex> lock(m);
  for (const auto& bud : world.buds()) {
    const auto& c = calibrated[bud.device_id];
    const auto& u = uncalibrated[bud.device_id];
    std::printf("  %-12s %9llu %9llu %10.2f %9.2f %9.2f   %.1f (%.1f)\n", bud.device_id.c_str(),
                static_cast<unsigned long long>(c.received), static_cast<unsigned long long>(c.valid),
                c.mean(), c.percentile(0.95), c.percentile(1.0), u.mean(), u.percentile(0.95));
    const double expected = o.duration_s * 80.0;
    if (static_cast<double>(c.valid) < 0.8 * expected || !(c.mean() < o.max_mean_error_deg)) ok = false;
  }
  std::printf("earmag demo: host exited with code %d\n", host_rc);
  fs::remove_all(fs::path(config).parent_path());
  if (host_rc != 0) ok = false;
  if (!ok && !interrupted)
    std::printf("earmag demo: FAILED (expected >= 80%% of headings valid and mean error < %.1f deg)\n",
                o.max_mean_error_deg);
  return interrupted ? kExitInterrupted : (ok ? kExitOk : kExitFailure);
}

}  // namespace

void add_demo_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<DemoOptions>();
  auto pipeline = std::make_shared<PipelineDemoOptions>();
  CLI::App* cmd = app.add_subcommand(
      "demo", "Run the main job on the embedded default: a simulated user with two earbuds, a host over DDS");
  cmd->add_option("--duration", opts->duration_s, "seconds of simulated time (real time)")
      ->check(CLI::Range(1.0, 3600.0))->capture_default_str();
  cmd->add_option("--seed", opts->seed, "noise seed")->capture_default_str();
  cmd->add_option("--lat", opts->lat, "latitude for the Earth's field (WMM2025)")->check(CLI::Range(-90.0, 90.0));
  cmd->add_option("--lon", opts->lon, "longitude for the Earth's field (WMM2025)")->check(CLI::Range(-180.0, 360.0));
  cmd->add_option("--max-mean-error", opts->max_mean_error_deg, "fail above this mean error, degrees")
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", opts->quiet, "only the summary");
  cmd->add_option("--config", pipeline->config,
                  "run this host config (e.g. deploy/gateway.yaml) against `earmag sim --live` instead");
  cmd->add_option("--scenario", pipeline->scenario, "with --config: the simulator scenario")->capture_default_str();
  cmd->add_option("--rate", pipeline->rate, "with --config: simulation speed, x real time")->capture_default_str();
  cmd->add_option("--max-p95-error", pipeline->max_p95_error_deg, "with --config: fail above this fused p95, degrees")
      ->capture_default_str();
  add_dds_options(*cmd, opts->dds);
  cmd->callback([opts, pipeline, cmd, exit_code] {
    if (pipeline->config.empty()) {
      *exit_code = demo(*opts);
      return;
    }
    pipeline->dds = opts->dds;
    pipeline->seed = opts->seed;
    pipeline->quiet = opts->quiet;
    pipeline->max_mean_error_deg = opts->max_mean_error_deg;
    if (cmd->count("--duration") > 0) pipeline->duration_s = opts->duration_s;
    *exit_code = run_pipeline_demo(*pipeline);
  });
}

}  // namespace earmag::cli
