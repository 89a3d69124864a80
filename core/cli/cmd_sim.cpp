// `earmag sim`: the physically grounded simulator (docs/simulation.md), to a
// recording (MCAP) and/or live on DDS at real time or N×.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "cli/sim_plot.h"
#include "dds/dds_context.h"
#include "msgs/message_catalog.h"
#include "recording/recording_writer.h"
#include "sim/scenario.h"
#include "sim/simulator.h"

#include <chrono>
#include <cstdio>
#include <iostream>
#include <algorithm>
#include <map>
#include <memory>
#include <optional>
#include <thread>

namespace earmag::cli {
namespace {
using Clock = std::chrono::steady_clock;

struct SimCliOptions {
  DdsOptions dds;
  std::string scenario = "small-angles";
  sim::SimOptions sim;
  std::string out;
  bool live = false;
  double rate = 1.0;  // live pacing: 1 = real time, 10 = ten times faster, 0 = as fast as possible
  int wait_for = 0;   // live: wait for this many readers of raw/mag before the first message
  bool print_scenario = false;
  bool quiet = false;
  std::string plot;           // SVG of one bud's headings and field
  std::string plot_device = "u0/left";
  double plot_seconds = 120;
};

// The DDS side of --live: a participant and a writer per topic.
class LiveOutput {
 public:
  // kExitOk once the writers exist and --wait-for readers of raw/mag are
  // matched; otherwise the exit code, having said why.
  int open(const SimCliOptions& o) {
    // The writers hold one instance per simulated device and user.
    DdsOptions sized = o.dds;
    sized.capacity.devices = std::max<uint32_t>(sized.capacity.devices, 2 * o.sim.users);
    sized.capacity.users = std::max<uint32_t>(sized.capacity.users, o.sim.users);
    ctx_ = open_dds(sized, "earmag sim");
    if (!ctx_) return kExitDds;
    // Every topic the simulator emits gets its writer up front, so discovery
    // runs while we wait for subscribers rather than while data is lost.
    for (const char* topic : {"raw/mag", "raw/imu", "phone/state", "phone/event", "truth"})
      if (!add_writer(o, topic, msgs::type_of_standard_topic(topic))) return kExitDds;
    return wait_for_readers(o);
  }
  bool is_open() const { return ctx_ != nullptr; }
  // Best effort, as a bridge; false only when a new topic's writer cannot be made.
  bool publish(const SimCliOptions& o, const sim::OutMessage& m) {
    if (writers_.count(m.topic) == 0 && !add_writer(o, m.topic, m.type_name)) return false;
    (void)writers_.at(m.topic)->write(m.cdr.data(), m.cdr.size());
    return true;
  }
  void close() {
    writers_.clear();
    ctx_.reset();
  }

 private:
  bool add_writer(const SimCliOptions& o, const std::string& topic, const std::string& type_name) {
    auto w = ctx_->create_writer(o.dds.topics().resolve(topic), type_name);
    if (!w) {
      std::cerr << "earmag sim: " << w.error().message << "\n";
      return false;
    }
    writers_.emplace(topic, std::move(*w));
    return true;
  }
  int wait_for_readers(const SimCliOptions& o) {
    const auto wait_start = Clock::now();
    while (writers_.at("raw/mag")->matched_readers() < o.wait_for) {
      if (Clock::now() - wait_start > std::chrono::seconds(60)) {
        std::cerr << "earmag sim: fewer than " << o.wait_for << " readers of raw/mag after 60 s\n";
        return kExitNoData;
      }
      if (poll_stop() != 0) return kExitInterrupted;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return kExitOk;
  }

  std::unique_ptr<dds::DdsContext> ctx_;
  std::map<std::string, std::unique_ptr<dds::DdsWriter>> writers_;
};

int64_t unix_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Live, the pacing clock is anchored at start_time_ns itself, so building
// the simulator (milliseconds for many users) does not delay every message.
Clock::time_point pacing_start(const SimCliOptions& o) {
  auto wall_start = Clock::now();
  if (o.live) wall_start -= std::chrono::nanoseconds(unix_now_ns() - o.sim.start_time_ns);
  return wall_start;
}

// Where the generated messages go, and what became of them.
struct Outputs {
  std::optional<recording::RecordingWriter> rec;
  LiveOutput live;
  std::optional<SimPlot> plot;
  uint64_t count = 0;
  bool interrupted = false;
};

// A message to the plot, the recording and (paced, at its log time) DDS;
// kExitOk, or the exit code having said why not.
int emit(const SimCliOptions& o, const sim::OutMessage& m, double sim_s, Clock::time_point wall_start,
         Outputs& out) {
  if (out.plot) out.plot->observe(m);
  if (out.rec) {
    if (Status s = out.rec->write(m.topic, m.type_name, static_cast<uint64_t>(m.log_time_ns),
                                  static_cast<uint64_t>(m.log_time_ns), m.cdr);
        !s) {
      std::cerr << "earmag sim: " << s.message() << "\n";
      return kExitFailure;
    }
  }
  if (out.live.is_open()) {
    if (o.rate > 0)
      std::this_thread::sleep_until(wall_start + std::chrono::duration_cast<Clock::duration>(
                                                     std::chrono::duration<double>(sim_s / o.rate)));
    if (!out.live.publish(o, m)) return kExitDds;
  }
  return kExitOk;
}

// Runs the simulator to its end or a stop signal, with a progress line once
// a second; kExitOk, or the exit code of a failed output.
int generate(const SimCliOptions& o, sim::Simulator& simulator, Clock::time_point wall_start, Outputs& out) {
  auto next_progress = wall_start + std::chrono::seconds(1);
  sim::OutMessage m;
  // Live, each message goes out when its log time (the bridge's receive time) comes.
  int64_t t0 = o.live ? o.sim.start_time_ns : -1;
  while (simulator.next(&m)) {
    if (t0 < 0) t0 = m.log_time_ns;
    const double sim_s = static_cast<double>(m.log_time_ns - t0) * 1e-9;
    if (const int rc = emit(o, m, sim_s, wall_start, out); rc != kExitOk) return rc;
    ++out.count;
    if ((out.count & 1023) != 0 && !out.live.is_open()) continue;
    const auto now = Clock::now();
    if (now < next_progress) continue;
    next_progress = now + std::chrono::seconds(1);
    if (!o.quiet)
      std::fprintf(stderr, "\rearmag sim: %7.1f / %.0f s simulated, %llu messages", sim_s, o.sim.duration_s,
                   static_cast<unsigned long long>(out.count));
    if (poll_stop() != 0) {
      out.interrupted = true;
      break;
    }
  }
  return kExitOk;
}

// The plot and the recording's summary (or the count); kExitOk or kExitFailure.
int finish(const SimCliOptions& o, Outputs& out, double wall) {
  if (out.plot) {
    if (Status s = out.plot->write(o.plot, "earmag sim --scenario " + o.scenario + " --seed " +
                                               std::to_string(o.sim.seed) + ": " + o.plot_device);
        !s) {
      std::cerr << "earmag sim: " << s.message() << "\n";
      return kExitFailure;
    }
    std::printf("earmag sim: plot of %s written to %s\n", o.plot_device.c_str(), o.plot.c_str());
  }
  if (!out.rec) {
    std::printf(o.live ? "earmag sim: published %llu messages in %.2f s wall\n"
                       : "earmag sim: generated %llu messages in %.2f s wall\n",
                static_cast<unsigned long long>(out.count), wall);
    return kExitOk;
  }
  const auto per_topic = out.rec->per_topic();
  if (Status s = out.rec->close(); !s) {
    std::cerr << "earmag sim: " << s.message() << "\n";
    return kExitFailure;
  }
  std::printf("earmag sim: wrote %s: %llu messages in %.2f s wall\n", o.out.c_str(),
              static_cast<unsigned long long>(out.count), wall);
  for (const auto& [topic, n] : per_topic)
    std::printf("  %-14s %10llu\n", topic.c_str(), static_cast<unsigned long long>(n));
  return kExitOk;
}

int simulate(SimCliOptions o) {
  auto scenario = sim::resolve_scenario(o.scenario);
  if (!scenario) {
    std::cerr << "earmag sim: " << scenario.error().message << "\n";
    return kExitUsage;
  }
  if (o.print_scenario) {
    std::cout << sim::scenario_to_yaml(*scenario);
    return kExitOk;
  }
  if (o.out.empty() && !o.live && o.plot.empty()) {
    std::cerr << "earmag sim: nothing to do: give --out FILE, --live and/or --plot FILE.svg\n";
    return kExitUsage;
  }
  // Checked before any file or DDS entity exists; live, the simulator is made
  // again once the readers are there (below).
  auto simulator = sim::Simulator::create(*scenario, o.sim);
  if (!simulator) {
    std::cerr << "earmag sim: " << simulator.error().message << "\n";
    return kExitUsage;
  }
  Outputs out;
  if (!o.out.empty()) {
    auto w = recording::RecordingWriter::open(o.out, "earmag sim", o.dds.topic_namespace);
    if (!w) {
      std::cerr << "earmag sim: " << w.error().message << "\n";
      return kExitFailure;
    }
    out.rec.emplace(std::move(*w));
  }
  if (o.live) {
    if (const int rc = out.live.open(o); rc != kExitOk) return rc;
    // Live data must carry live times: every stage checks sample times against
    // its clock, and latency is measured from them (earmag bench gateway). So the
    // clock starts now, after the wait for readers, not before it. Recordings
    // keep the fixed epoch, which makes them reproducible.
    o.sim.start_time_ns = unix_now_ns();
    simulator = sim::Simulator::create(*scenario, o.sim);
    if (!simulator) {
      std::cerr << "earmag sim: " << simulator.error().message << "\n";
      return kExitUsage;
    }
  }
  const auto wall_start = pacing_start(o);
  if (!o.plot.empty()) out.plot.emplace(o.plot_device, o.plot_seconds);
  if (const int rc = generate(o, *simulator, wall_start, out); rc != kExitOk) return rc;
  out.live.close();
  const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
  if (!o.quiet) std::fprintf(stderr, "\r%70s\r", "");
  if (const int rc = finish(o, out, wall); rc != kExitOk) return rc;
  return out.interrupted ? kExitInterrupted : kExitOk;
}

}  // namespace

void add_sim_command(CLI::App& app, int* exit_code) {
  auto o = std::make_shared<SimCliOptions>();
  CLI::App* cmd = app.add_subcommand("sim", "Simulate users with two earbuds and a phone (docs/simulation.md)");
  cmd->add_option("--scenario", o->scenario,
                  "preset (static, small-angles, large-angles, wild-indoor, wild-outdoor, "
                  "interference, adversarial, commute) or a scenario YAML file")
      ->capture_default_str();
  cmd->add_option("--seed", o->sim.seed, "random seed: same seed, same bytes")->capture_default_str();
  cmd->add_option("--duration", o->sim.duration_s, "simulated seconds")->check(CLI::Range(0.1, 86400.0))->capture_default_str();
  cmd->add_option("--lat", o->sim.latitude_deg, "latitude, degrees north")->check(CLI::Range(-90.0, 90.0))->capture_default_str();
  cmd->add_option("--lon", o->sim.longitude_deg, "longitude, degrees east")->check(CLI::Range(-180.0, 360.0))->capture_default_str();
  cmd->add_option("--alt-km", o->sim.altitude_km, "altitude above the ellipsoid, km");
  cmd->add_option("--date", o->sim.decimal_year, "decimal year for the field (2025.0-2030.0)")->capture_default_str();
  cmd->add_option("--users", o->sim.users, "users (ids u0, u1, ...)")->check(CLI::Range(1, 10000))->capture_default_str();
  cmd->add_option("--out", o->out, "write an MCAP recording here");
  cmd->add_flag("--live", o->live, "publish on DDS");
  cmd->add_option("--wait-for", o->wait_for, "live: wait for this many readers of raw/mag first")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--rate", o->rate, "live pacing: 1 real time, N times faster, 0 as fast as possible")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  cmd->add_option("--plot", o->plot, "write an SVG of one bud: headings, raw field, rolling error");
  cmd->add_option("--plot-device", o->plot_device, "the bud to plot")->capture_default_str();
  cmd->add_option("--plot-seconds", o->plot_seconds, "how much of the run to plot")->capture_default_str();
  cmd->add_flag("--print-scenario", o->print_scenario, "print the resolved scenario as YAML and exit");
  cmd->add_flag("-q,--quiet", o->quiet, "no progress line");
  add_dds_options(*cmd, o->dds);
  cmd->callback([o, exit_code] { *exit_code = simulate(*o); });
}

}  // namespace earmag::cli
