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
#include "cli/demo_host.h"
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

// The Earth's field where the user is, from WMM2025 for today (clamped into
// the model's validity): the demo world's north is magnetic north.
Result<wmm::FieldElements> field_today(const DemoOptions& o) {
  const auto& wmm = wmm::Model::wmm2025();
  const std::time_t now_t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now_t, &tm);
  double year = wmm::decimal_year_from_ymd(tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
  year = std::clamp(year, wmm.valid_from(), wmm.valid_until());
  return wmm.evaluate({o.lat, o.lon, 0.0}, year);
}

// What the demo measures: written by the heading reader's DDS thread and by
// the streaming loop, hence the mutex.
struct DemoScores {
  std::mutex m;
  std::map<std::string, std::map<int64_t, double>> truth;  // device -> sample time -> heading
  std::map<std::string, ErrorStats> calibrated, uncalibrated;

  // A heading scores only when valid and at a sample time the demo sent.
  void on_heading(const msg::Heading& h) {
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
  }
  void on_mag_sent(const std::string& device, int64_t stamp_ns, double truth_deg, double uncalibrated_deg) {
    std::lock_guard<std::mutex> lock(m);
    truth[device][stamp_ns] = truth_deg;
    uncalibrated[device].abs_errors.push_back(std::abs(diff_deg(uncalibrated_deg, truth_deg)));
  }
};

// What the buds' bridge and the simulator would publish.
struct DemoWriters {
  Result<dds::TypedWriter<msg::MagBatch>> mag;
  Result<dds::TypedWriter<msg::ImuBatch>> imu;
  Result<dds::TypedWriter<msg::Calibration>> cal;
  Result<dds::TypedWriter<msg::GroundTruth>> truth;

  DemoWriters(dds::DdsContext& ctx, const dds::TopicNames& names)
      : mag(dds::TypedWriter<msg::MagBatch>::create(ctx, names.resolve("raw/mag"))),
        imu(dds::TypedWriter<msg::ImuBatch>::create(ctx, names.resolve("raw/imu"))),
        cal(dds::TypedWriter<msg::Calibration>::create(ctx, names.resolve("calibration"))),
        truth(dds::TypedWriter<msg::GroundTruth>::create(ctx, names.resolve("truth"))) {}
  bool ok() const { return mag && imu && cal && truth; }
};

// 80 Hz magnetometer in packets of 4, 100 Hz IMU in packets of 5: one
// packet of each every 50 ms, as an earbud radio would send them.
constexpr double kPacket = 0.05;

int64_t stamp_ns(int64_t t0_ns, double t_s) { return t0_ns + static_cast<int64_t>(t_s * 1e9); }

// A batch as bud b's radio sends it: its ids and the packet's sequence number.
template <typename Batch>
Batch batch_of(const demo::DemoWorld& world, int b, uint32_t seq) {
  Batch batch;
  batch.device_id(world.buds()[static_cast<size_t>(b)].device_id);
  batch.user_id(world.user());
  batch.packet_sequence(seq);
  return batch;
}

msg::ImuBatch imu_packet(demo::DemoWorld& world, int b, double t, uint32_t seq, int64_t t0_ns) {
  auto imu = batch_of<msg::ImuBatch>(world, b, seq);
  for (int k = 0; k < 5; ++k) {
    const double ts = t + k * 0.01;
    imu.samples().push_back(world.imu_sample(b, ts, stamp_ns(t0_ns, ts)));
  }
  imu.receive_time_ns(stamp_ns(t0_ns, t + kPacket));
  return imu;
}

// Each sample's truth and uncalibrated error are noted as it is drawn.
msg::MagBatch mag_packet(demo::DemoWorld& world, int b, double t, uint32_t seq, int64_t t0_ns, DemoScores& scores) {
  const auto& bud = world.buds()[static_cast<size_t>(b)];
  auto mag = batch_of<msg::MagBatch>(world, b, seq);
  for (int k = 0; k < 4; ++k) {
    const double ts = t + k * 0.0125;
    const int64_t stamp = stamp_ns(t0_ns, ts);
    const msg::MagSample s = world.mag_sample(b, ts, stamp);
    mag.samples().push_back(s);
    scores.on_mag_sent(bud.device_id, stamp, world.true_heading_deg(b, ts),
                       demo::DemoWorld::uncalibrated_heading_deg(s, world.bud_rotation(b, ts)));
  }
  mag.receive_time_ns(stamp_ns(t0_ns, t + kPacket));
  return mag;
}

msg::GroundTruth truth_packet(const demo::DemoWorld& world, int b, double t, int64_t t0_ns) {
  msg::GroundTruth gt;
  gt.entity_id(world.buds()[static_cast<size_t>(b)].device_id);
  gt.sample_time_ns(stamp_ns(t0_ns, t));
  gt.heading_deg(static_cast<float>(world.true_heading_deg(b, t)));
  return gt;
}

// The world draws its noise per bud, IMU before magnetometer: this order is
// part of what a seed reproduces.
void send_packets(demo::DemoWorld& world, DemoWriters& w, DemoScores& scores, double t, uint32_t seq,
                  int64_t t0_ns) {
  for (int b = 0; b < 2; ++b) {
    (void)w.imu->write(imu_packet(world, b, t, seq, t0_ns));
    (void)w.mag->write(mag_packet(world, b, t, seq, t0_ns, scores));
    (void)w.truth->write(truth_packet(world, b, t, t0_ns));
  }
}

void print_live_line(const demo::DemoWorld& world, DemoScores& scores, double t) {
  std::lock_guard<std::mutex> lock(scores.m);
  std::printf("t=%5.1fs", t);
  for (const auto& bud : world.buds()) {
    const auto& st = scores.calibrated[bud.device_id];
    if (std::isnan(st.last_heading))
      std::printf("   %-12s   (no valid heading yet)           ", bud.device_id.c_str());
    else
      std::printf("   %-12s %6.1f deg (truth %6.1f, error %+5.1f)", bud.device_id.c_str(),
                  st.last_heading, st.last_truth, diff_deg(st.last_heading, st.last_truth));
  }
  std::printf("\n");
  std::fflush(stdout);
}

// Streams for o.duration_s at real time, paced packet by packet; false when
// a stop signal cut it short.
bool stream_user(const DemoOptions& o, demo::DemoWorld& world, DemoWriters& w, DemoScores& scores) {
  const int64_t t0_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch()).count();
  for (int b = 0; b < 2; ++b) (void)w.cal->write(world.true_calibration(b, 1, t0_ns));
  const auto start = Clock::now();
  uint32_t seq = 0;
  double next_print = 1.0;
  for (double t = 0; t < o.duration_s; t += kPacket, ++seq) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                              std::chrono::duration<double>(t + kPacket)));
    if (poll_stop() != 0) return false;
    send_packets(world, w, scores, t, seq, t0_ns);
    if (!o.quiet && t + kPacket >= next_print) {
      next_print += 1.0;
      print_live_line(world, scores, t + kPacket);
    }
  }
  return true;
}

// The summary table; whether every bud had enough valid headings (80% of
// those sent) with a mean error under the limit.
bool print_summary(const DemoOptions& o, const demo::DemoWorld& world, DemoScores& scores) {
  std::printf("\nearmag demo: summary over %.0f s (heading error vs ground truth, degrees)\n", o.duration_s);
  std::printf("  %-12s %9s %9s %10s %9s %9s   %s\n", "device", "headings", "valid", "mean |err|",
              "p95", "max", "uncalibrated mean |err| (p95)");
  bool ok = true;
  std::lock_guard<std::mutex> lock(scores.m);
  for (const auto& bud : world.buds()) {
    const auto& c = scores.calibrated[bud.device_id];
    const auto& u = scores.uncalibrated[bud.device_id];
    std::printf("  %-12s %9llu %9llu %10.2f %9.2f %9.2f   %.1f (%.1f)\n", bud.device_id.c_str(),
                static_cast<unsigned long long>(c.received), static_cast<unsigned long long>(c.valid),
                c.mean(), c.percentile(0.95), c.percentile(1.0), u.mean(), u.percentile(0.95));
    const double expected = o.duration_s * 80.0;
    if (static_cast<double>(c.valid) < 0.8 * expected || !(c.mean() < o.max_mean_error_deg)) ok = false;
  }
  return ok;
}

int demo(const DemoOptions& o) {
  const std::string profile = o.dds.profile_file.empty() ? default_profile_file() : o.dds.profile_file;
  auto field = field_today(o);
  if (!field) {
    std::cerr << "earmag demo: " << field.error().message << "\n";
    return kExitUsage;
  }
  demo::DemoWorld world("demo", field->horizontal_nt / 1000.0, -field->down_nt / 1000.0, o.seed);

  const std::string config = write_demo_config(o, profile);
  std::printf("earmag demo: starting a host (earmag run --config %s)\n", config.c_str());
  auto host = start_demo_host(config);
  if (!host) return kExitFailure;
  auto ctx = open_dds(o.dds, "earmag demo");
  if (!ctx) return kExitDds;
  DemoWriters writers(*ctx, o.dds.topics());
  if (!writers.ok()) {
    std::cerr << "earmag demo: cannot create DDS writers\n";
    return kExitDds;
  }
  DemoScores scores;
  auto heading_r = dds::make_heading_reader(
      *ctx, o.dds.topics().resolve("heading"), [&](const msg::Heading& h, int64_t) { scores.on_heading(h); });
  if (!heading_r) {
    std::cerr << "earmag demo: " << heading_r.error().message << "\n";
    return kExitDds;
  }
  // The host's stage matched both ways before streaming.
  const auto stage_matched = [&] {
    return writers.mag->raw().matched_readers() >= 1 && writers.imu->raw().matched_readers() >= 1 &&
           (*heading_r)->matched_writers() >= 1;
  };
  if (const int rc = wait_for_demo_host(*host, stage_matched, 20, "the host"); rc != kExitOk) return rc;
  std::printf("earmag demo: host matched on %s; streaming user '%s' for %.0f s\n",
              ctx->description().c_str(), world.user().c_str(), o.duration_s);

  const bool interrupted = !stream_user(o, world, writers, scores);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last headings in flight
  heading_r->reset();

  const int host_rc = host->terminate(10.0);
  bool ok = print_summary(o, world, scores) && !interrupted;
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
    if (!opts->dds.security_dir.empty()) {
      // One process playing bridge, gateway and viewer: no one identity's role fits it.
      std::cerr << "earmag demo: --security is not for the demo (one process plays bridge and viewer); secure "
                   "`earmag run`, `earmag sim --live` and the viewers instead (docs/security.md)\n";
      *exit_code = kExitUsage;
      return;
    }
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
